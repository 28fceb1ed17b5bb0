"""``arti3d demo``: the embedded default (``make demo``) — generate a clip, run the shipped model, grade it."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from arti3d.cli.run import write_summary
from arti3d.demo import DEMO_SEED, run_demo

NAME = "demo"
HELP = "generate a synthetic clip, run the shipped model on it, and compare with its ground truth"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    parser.add_argument("-o", "--out", default="demo_out",
                        help="output folder (default demo_out; an earlier demo's or run's outputs are replaced, "
                             "a folder holding other files is refused)")
    parser.add_argument("--seed", type=_bounded_int(0, 2**32 - 1), default=DEMO_SEED,
                        help=f"clip seed (default {DEMO_SEED})")
    parser.add_argument("--model", default=None, help="model name or checkpoint (default: the shipped model)")
    parser.add_argument("--frames", type=_bounded_int(2, MAX_DEMO_FRAMES), default=90,
                        help=f"clip length in frames (default 90, at most {MAX_DEMO_FRAMES})")
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")


#: Longest demo clip (frames): 30 s at 30 fps; the demo is a quick check, not a benchmark.
MAX_DEMO_FRAMES = 900


def _bounded_int(low: int, high: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number. Got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high}]. Got {value}")
        return value

    return parse


def _fmt(value: float | None, unit: str, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f} {unit}"


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the summary and the report card."""
    rep = run_demo(args.out, seed=args.seed, model=args.model, num_frames=args.frames,
                   progress=not args.no_progress)
    out = sys.stdout
    write_summary(rep.result, rep.times, out)
    out.write("\ncomparison with the clip's ground truth\n")
    out.write(f"{'gt type':<12} {'found':<12} {'axis dir err':>13} {'axis pos err':>13} {'angle/disp RMSE':>16} "
              f"{'moving IoU':>10}\n")
    for e in rep.errors:
        rmse = (_fmt(e.angle_rmse_deg, "deg", 1) if e.kind == "rotation" else _fmt(e.displacement_rmse_m, "m", 3))
        out.write(f"{e.kind:<12} {e.pred_kind or 'missed':<12} {_fmt(e.axis_direction_deg, 'deg', 1):>13} "
                  f"{_fmt(e.axis_position_m, 'm', 3):>13} {rmse:>16} {_fmt(e.moving_iou, '', 2):>10}\n")
    out.write(f"false articulations: {rep.false_articulations}\n")
    out.write(f"outputs in {args.out}/ (input clip and ground truth in {args.out}/input/)\n")
    return 0
