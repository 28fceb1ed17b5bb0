"""``arti3d convert-official model_final.pth OUT.pt``: the authors' checkpoint -> our ``official`` model file."""

from __future__ import annotations

import argparse
import sys

from arti3d.detect.official import convert_official_file

NAME = "convert-official"
HELP = "convert the authors' detectron2 checkpoint (model_final.pth) into an arti3d detector weights file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    parser.add_argument("checkpoint", help="detectron2 checkpoint ({'model': state_dict} or a bare state dict)")
    parser.add_argument("out", help="output weights file (.pt), loadable with Detector.load / --model")
    parser.add_argument("--half", action="store_true", help="store the weights as float16 (415 MB instead of 830 MB)")


def run(args: argparse.Namespace) -> int:
    """Convert and report."""
    path = convert_official_file(args.checkpoint, args.out, half=args.half)
    sys.stdout.write(f"wrote {path}\n")
    return 0
