"""``arti3d`` entry point: builds the argparse tree from the subcommand modules and runs one.

Each subcommand module exposes ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.

Exit status and stderr, always one line and never a traceback:

* 0 success; 1 a run that completed but failed as a whole (``mine``: every video failed);
* 2 bad input: user errors (:class:`arti3d.Arti3dError`), bad flags (argparse), files that cannot be read or
  written (``OSError``) and running out of memory;
* 130 interrupted (SIGINT, Ctrl-C) and 143 terminated (SIGTERM): both raise :class:`Terminated` /
  ``KeyboardInterrupt`` in the main thread, so temporary files are removed and worker processes stopped
  before the exit; a second SIGTERM during that cleanup is ignored;
* 1 with "internal error" for anything else (a bug: ``-vv`` logs the traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from types import FrameType, ModuleType
from typing import NoReturn

from tqdm.contrib.logging import logging_redirect_tqdm

from arti3d import __version__
from arti3d.cli import convert_official, selfcheck
from arti3d.cli import demo as demo_cli
from arti3d.cli import eval as eval_cli
from arti3d.cli import mine as mine_cli
from arti3d.cli import run as run_cli
from arti3d.cli import synth as synth_cli
from arti3d.cli import train as train_cli
from arti3d.cli.flags import DefaultsHelpFormatter
from arti3d.errors import Arti3dError

#: The subcommands, in help order. Add a module here when its subcommand works.
SUBCOMMANDS: tuple[ModuleType, ...] = (
    run_cli, demo_cli, selfcheck, eval_cli, train_cli, convert_official, mine_cli, synth_cli,
)


_LOG = logging.getLogger("arti3d.cli")


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM, so that the cleanup of an interruption runs."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: every subcommand's flags (``command`` None), or only ``command``'s (the others, or all
    for an unknown or empty ``command``, are listed with their help line but built without their flags, so that
    ``arti3d --help`` and each command import only what they need)."""
    parser = _Parser(prog="arti3d", description="3D articulation of planar parts in videos.",
                     formatter_class=DefaultsHelpFormatter)
    parser.add_argument("--version", action="version", version=f"arti3d {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output, also after the command (-v: progress details and the messages of "
                             "mediapipe/TFLite; -vv: debug)")
    # -v is accepted after the subcommand too (`arti3d run -v ...`); the two counts add up
    common = _Parser(add_help=False)
    common.add_argument("-v", "--verbose", dest="verbose_after", action="count", default=0,
                        help="more log output (-vv for debug)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP, parents=[common],
                           formatter_class=DefaultsHelpFormatter)
        if command is None or command == module.NAME:
            module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread while the command runs (previous handler restored)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # let the cleanup finish; SIGKILL still works
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _one_line(text: str, limit: int = 600) -> str:
    message = " ".join(text.split())  # always one line, however the error was worded
    return message if len(message) <= limit else message[: limit - 3] + "..."


def _command(argv: Sequence[str]) -> str:
    """The subcommand named in ``argv``: its first argument that is not an option (the top-level options take no
    value); "" when there is none."""
    return next((a for a in argv if not a.startswith("-")), "")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (see the module docstring)."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_command(args_list))  # only the named command's flags (none for `arti3d --help`)
    try:
        args = parser.parse_args(args_list)
    except SystemExit as exc:  # --help, --version, or a bad flag (already reported on one line)
        return exc.code if isinstance(exc.code, int) else 2
    verbosity = args.verbose + getattr(args, "verbose_after", 0)
    level = logging.WARNING - 10 * min(verbosity, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    where = f"arti3d {args.command}"
    try:
        with _sigterm_raises(), logging_redirect_tqdm():  # log lines print above the progress bars, not through them
            return int(args._run(args))
    except Arti3dError as exc:
        sys.stderr.write(f"{where}: error: {_one_line(str(exc))}\n")
        return 2
    except Terminated:
        sys.stderr.write("arti3d: terminated\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write("arti3d: interrupted\n")
        return 130
    except OSError as exc:
        name = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"{where}: error: {_one_line(f'{name}{exc.strerror or exc}')}\n")
        return 2
    except MemoryError:
        sys.stderr.write(f"{where}: error: out of memory (try a smaller input or size)\n")
        return 2
    except Exception as exc:  # noqa: BLE001 - the CLI boundary: a bug is reported on one line, never a traceback
        _LOG.debug("internal error", exc_info=True)
        sys.stderr.write(f"{where}: internal error: {_one_line(f'{type(exc).__name__}: {exc}')} "
                         "(run with -vv for the traceback)\n")
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
