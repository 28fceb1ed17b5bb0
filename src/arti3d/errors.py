"""Exceptions raised to users. Every user-facing error subclasses :class:`Arti3dError`.

The CLI prints ``str(error)`` on one line and exits with status 2; the library never exits.
"""

from __future__ import annotations

__all__ = ["Arti3dError", "InputError", "SchemaError"]


class Arti3dError(Exception):
    """Base class of every error arti3d raises about user input, files or settings."""


class InputError(Arti3dError):
    """An input file or argument cannot be used (missing, malformed, wrong size...)."""


class SchemaError(Arti3dError):
    """A JSON document does not follow the expected schema (names the file and the field)."""
