"""``arti3d run INPUT -o OUTDIR``: the main job (see :func:`arti3d.pipeline.analyze`)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import TextIO

import numpy as np

from arti3d.errors import InputError
from arti3d.pipeline import ALL_FORMATS, RunConfig, StageTimes, analyze
from arti3d.results import VideoResult

NAME = "run"
HELP = "find the articulating parts in a video and write result.json, overlay.mp4, glb, urdf, viewer.html"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    defaults = RunConfig()
    parser.add_argument("input", help="video file (mp4/avi/mov/mkv/webm/gif), folder of images, or one image")
    parser.add_argument("-o", "--out", required=True,
                        help="output folder: new or empty, or arti3d's own outputs with --overwrite")
    parser.add_argument("--model", default=defaults.model, help=f"model name or checkpoint path (default "
                                                                f"{defaults.model})")
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="compute device (default cpu)")
    parser.add_argument("--stride", type=_positive_int, default=1, help="analyse every K-th frame (default 1)")
    parser.add_argument("--start", type=int, default=0, help="first frame index (default 0)")
    parser.add_argument("--end", type=int, default=None, help="stop before this frame index")
    cam = parser.add_mutually_exclusive_group()
    cam.add_argument("--fov", type=_finite_float, default=None, metavar="DEG",
                     help="horizontal field of view in degrees")
    cam.add_argument("--intrinsics", type=intrinsics_arg, default=None, metavar="FX,FY,CX,CY",
                     help="pinhole intrinsics in pixels (fx, fy > 0)")
    parser.add_argument("--score-threshold", type=_finite_float, default=defaults.score_threshold,
                        help=f"drop detections below this score (default {defaults.score_threshold})")
    parser.add_argument("--no-person-mask", action="store_true", help="do not segment people as occluders")
    parser.add_argument("--formats", default=",".join(ALL_FORMATS),
                        help=f"comma-separated outputs among {','.join(ALL_FORMATS)} (default all)")
    parser.add_argument("--threads", type=_positive_int, default=None,
                        help="torch threads for the detector (default: torch's; 1 is fastest on 2 cores)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the outputs of an earlier run (a folder holding other files is refused)")
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")


def intrinsics_arg(text: str) -> tuple[float, float, float, float]:
    """argparse type of ``--intrinsics``: four finite numbers, positive focal lengths (checked before any work)."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"must be four finite numbers fx,fy,cx,cy in pixels. Got {text!r}")
    if values[0] <= 0 or values[1] <= 0:
        raise argparse.ArgumentTypeError(f"focal lengths fx and fy must be positive pixels. Got {text!r}")
    return values  # type: ignore[return-value]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number. Got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1. Got {value}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number. Got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number. Got {text!r}")
    return value


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """Fill a :class:`RunConfig` from parsed flags (ValueError -> InputError with the flag's message)."""
    formats = tuple(dict.fromkeys(f.strip() for f in args.formats.split(",") if f.strip()))
    if not formats:
        raise InputError(f"--formats must name at least one of {','.join(ALL_FORMATS)}. Got {args.formats!r}")
    try:
        return RunConfig(model=args.model, device=args.device, stride=args.stride, start=args.start, end=args.end,
                         hfov_deg=args.fov, intrinsics=args.intrinsics,
                         score_threshold=args.score_threshold, person_mask=not args.no_person_mask,
                         formats=formats, threads=args.threads)
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def write_summary(result: VideoResult, times: StageTimes | None, out: TextIO) -> None:
    """The final table: one line per articulation."""
    n = len(result.video.frame_indices)
    n_det = sum(len(f) for f in result.detections)
    out.write(f"{result.video.source}: {n} frames analysed, {n_det} detections, {len(result.tracks)} tracks, "
              f"{len(result.articulations)} articulations\n")
    if result.articulations:
        out.write(f"{'#':>2} {'type':<11} {'frames':>11} {'range':>18} {'axis direction (camera)':>26} {'conf':>5}\n")
        for i, a in enumerate(result.articulations):
            vals = np.asarray(a.values)
            rng = (f"{vals.min():.1f}..{vals.max():.1f} deg" if a.kind == "rotation"
                   else f"{vals.min():.3f}..{vals.max():.3f} m")
            d = a.axis.direction
            out.write(f"{i:>2} {a.kind:<11} {a.frames[0]:>5}-{a.frames[-1]:<5} {rng:>18} "
                      f"({d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f}){'':>6} {a.confidence:>5.2f}\n")
    if times is not None:
        parts = ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in times.as_dict().items())
        out.write(f"time: {parts}\n")


def run(args: argparse.Namespace) -> int:
    """Run the pipeline and print the summary."""
    cfg = config_from_args(args)
    times = StageTimes()
    result = analyze(args.input, args.out, cfg, overwrite=args.overwrite, progress=not args.no_progress, times=times)
    write_summary(result, times, sys.stdout)
    sys.stdout.write(f"outputs in {args.out}\n")
    return 0
