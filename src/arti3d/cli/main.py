"""``arti3d`` entry point: builds the argparse tree from the subcommand modules and runs one.

Each subcommand module exposes ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
User errors (:class:`arti3d.Arti3dError`) are printed as one line on stderr with exit status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from types import ModuleType

from arti3d import __version__
from arti3d.cli import convert_official, selfcheck
from arti3d.cli import demo as demo_cli
from arti3d.cli import eval as eval_cli
from arti3d.cli import mine as mine_cli
from arti3d.cli import run as run_cli
from arti3d.cli import synth as synth_cli
from arti3d.cli import train as train_cli
from arti3d.errors import Arti3dError

#: The subcommands, in help order. Add a module here when its subcommand works.
SUBCOMMANDS: tuple[ModuleType, ...] = (
    run_cli, demo_cli, selfcheck, eval_cli, train_cli, convert_official, mine_cli, synth_cli,
)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser."""
    parser = argparse.ArgumentParser(prog="arti3d", description="3D articulation of planar parts in videos.")
    parser.add_argument("--version", action="version", version=f"arti3d {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args._run(args))
    except Arti3dError as exc:
        message = " ".join(str(exc).split())  # always one line, however the error was worded
        if len(message) > 600:
            message = message[:597] + "..."
        sys.stderr.write(f"arti3d {args.command}: error: {message}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("arti3d: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
