"""``arti3d demo``: the embedded default (``make demo``) — the shipped model on a generated clip and on a real
one, each described from its ground truth and graded with a pass/fail verdict per measure."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from arti3d.cli import flags
from arti3d.cli.run import write_outputs_line, write_summary

NAME = "demo"
HELP = ("run the shipped model on a generated clip (exact 3D ground truth) and on 3 s of real footage (our "
        "annotation), and print a pass/fail verdict per measure")

#: Longest demo clip (frames): 30 s at 30 fps; the demo is a quick check, not a benchmark.
MAX_DEMO_FRAMES = 900


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    from arti3d.demo.synthetic import DEMO_SEED
    from arti3d.pipeline import PRECISIONS, RunConfig

    parser.add_argument("-o", "--out", default="demo_out",
                        help="output folder: the generated clip's outputs, the real clip's in OUT/real/ (an "
                             "earlier demo's or run's outputs are replaced, a folder holding other files is refused)")
    parser.add_argument("--only", choices=("synthetic", "real"), default=None,
                        help="run one of the two clips (default: both)")
    parser.add_argument("--seed", type=flags.bounded_int(0, 2**32 - 1), default=DEMO_SEED,
                        help="seed of the generated clip (the default is the first seed whose clip meets the demo "
                             "criterion, chosen from the ground truth only)")
    parser.add_argument("--model", default=None, metavar="NAME|PATH",
                        help="shipped model name or checkpoint path (default: the shipped model)")
    parser.add_argument("--device", type=flags.device, default="cpu", help=flags.DEVICE_HELP)
    parser.add_argument("--precision", choices=PRECISIONS, default=RunConfig().precision,
                        help="as arti3d run: auto = bf16 where the CPU runs it natively, fp32 = the same verdict on "
                             "every CPU")
    parser.add_argument("--frames", type=flags.bounded_int(2, MAX_DEMO_FRAMES), default=90,
                        help=f"generated clip length in frames (at most {MAX_DEMO_FRAMES})")
    parser.add_argument("--check", action="store_true", help="exit with status 1 when a verdict fails")
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")


def _verdict(checks: tuple, out: TextIO) -> bool:
    out.write(f"  {'measure':<42} {'value':>12}  {'tolerance':<12} result\n")
    for c in checks:
        out.write(f"  {c.measure:<42} {c.value:>12}  {c.tolerance:<12} {'pass' if c.passed else 'FAIL'}\n")
    failed = sum(not c.passed for c in checks)
    passed = bool(checks) and failed == 0
    out.write(f"  verdict: {'PASS' if passed else f'FAIL ({failed} of {len(checks)} checks)'}\n")
    return passed


def run(args: argparse.Namespace) -> int:
    """Run the demos; print for each what the clip shows, the summary, the verdict and where the files are."""
    from arti3d.demo import run_demo, run_real_demo
    from arti3d.pipeline import RunConfig, load_detector, prepare_outdir

    out = sys.stdout
    cfg = RunConfig(model=args.model, device=args.device, precision=args.precision)
    prepare_outdir(args.out, True)  # a folder that cannot take the demo is refused before anything is loaded
    detector = load_detector(cfg.model, cfg.device, cfg.precision)  # once for both clips; a bad --model fails first
    verdicts = []
    if args.only in (None, "synthetic"):
        rep = run_demo(args.out, seed=args.seed, model=args.model, device=args.device, num_frames=args.frames,
                       progress=not args.no_progress, detector=detector)
        out.write(f"\n== generated clip (seed {args.seed}) ==\n{rep.description}\n")
        write_summary(rep.result, rep.times, out)
        out.write("comparison with the clip's exact ground truth (tolerances: arti3d.demo.checks)\n")
        verdicts.append(_verdict(rep.checks, out))
        write_outputs_line(rep.result, args.out, cfg.formats, out)
        out.write(f"input clip and ground truth: {Path(args.out) / 'input'}/\n")
    if args.only in (None, "real"):
        real_out = Path(args.out) / "real" if args.only is None else Path(args.out)
        rep_r = run_real_demo(real_out, model=args.model, device=args.device, progress=not args.no_progress,
                              detector=detector)
        out.write(f"\n== real clip ==\n{rep_r.description}\n")
        write_summary(rep_r.result, rep_r.times, out)
        out.write("comparison with our annotation of the clip (tolerances: arti3d.demo.checks)\n")
        verdicts.append(_verdict(rep_r.checks, out))
        write_outputs_line(rep_r.result, real_out, cfg.formats, out)
        out.write(f"input clip, annotation and attribution: {real_out / 'input'}/\n")
    return 1 if args.check and not all(verdicts) else 0
