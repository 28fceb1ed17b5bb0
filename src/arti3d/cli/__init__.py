"""Command-line interface: ``arti3d SUBCOMMAND ...``; each subcommand is one thin module."""
