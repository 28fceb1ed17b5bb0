"""``arti3d convert-official model_final.pth OUT.pt``: the authors' checkpoint -> our ``official`` model file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arti3d.errors import InputError
from arti3d.io.output_folder import writable_location

NAME = "convert-official"
HELP = "convert the authors' detectron2 checkpoint (model_final.pth) into an arti3d detector weights file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    parser.add_argument("checkpoint", help="detectron2 checkpoint ({'model': state_dict} or a bare state dict)")
    parser.add_argument("out", nargs="?", default=None, metavar="OUT",
                        help="output weights file (.pt), loadable with Detector.load / --model (or -o OUT)")
    parser.add_argument("-o", "--out", dest="out_flag", default=None, metavar="OUT",
                        help="output weights file, as the second argument")
    parser.add_argument("--half", action="store_true", help="store the weights as float16 (415 MB instead of 830 MB)")


def _check_paths(src: Path, dst: Path) -> None:
    if dst.is_dir():
        raise InputError(f"{dst}: output is a folder; give the weights file to write (e.g. {dst / 'official.pt'})")
    if dst.resolve() == src.resolve():
        raise InputError(f"{dst}: output is the input checkpoint itself; choose another file name")
    writable_location(dst)


def run(args: argparse.Namespace) -> int:
    """Convert and report."""
    if (args.out is None) == (args.out_flag is None):
        raise InputError("give the output weights file once: as the second argument or as -o OUT")
    args.out = args.out or args.out_flag
    from arti3d.detect.official import convert_official_file  # torch: imported only when converting

    _check_paths(Path(args.checkpoint), Path(args.out))
    try:
        path = convert_official_file(args.checkpoint, args.out, half=args.half)
    except (KeyError, AttributeError, TypeError, ValueError, IndexError) as exc:
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise InputError(f"{args.checkpoint}: not an Articulation3D detectron2 checkpoint ({reason})") from None
    sys.stdout.write(f"wrote {path}\n")
    return 0
