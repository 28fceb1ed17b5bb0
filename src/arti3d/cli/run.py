"""``arti3d run INPUT... -o OUTDIR``: the main job on one video (:func:`arti3d.pipeline.analyze`) or on a batch
(several inputs, a folder of videos, a mining manifest: :mod:`arti3d.batch`)."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TextIO, cast

from arti3d.cli import flags
from arti3d.errors import InputError

if TYPE_CHECKING:  # the library is imported when this command's parser is built, not by `arti3d --help`
    from arti3d.pipeline import RunConfig, StageTimes
    from arti3d.results import VideoResult

_LOG = logging.getLogger(__name__)

NAME = "run"
HELP = ("find the articulating parts in a video, or in each of many, and write result.json, overlay.mp4, motion.png, "
        "glb, urdf, viewer.html")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    from arti3d.pipeline import ALL_FORMATS, METHODS, PRECISIONS, RunConfig

    defaults = RunConfig()
    parser.add_argument("inputs", nargs="+", metavar="INPUT",
                        help="video file (mp4/avi/mov/mkv/webm/gif), folder of images, or one image; several "
                             "inputs, a folder of videos or a manifest.jsonl of `arti3d mine` run a batch: one "
                             "folder per video in OUTDIR, plus OUTDIR/summary.csv and summary.jsonl")
    parser.add_argument("-o", "--out", required=True,
                        help="output folder: new or empty, or arti3d's own outputs with --overwrite (a batch "
                             "folder is resumed: finished videos are skipped)")
    parser.add_argument("--model", default=defaults.model, metavar="NAME|PATH",
                        help="shipped model name or checkpoint path (default: the shipped model, "
                             "arti3d.detect.DEFAULT_MODEL, named in the summary)")
    parser.add_argument("--device", type=flags.device, default=defaults.device, help=flags.DEVICE_HELP)
    parser.add_argument("--stride", type=flags.positive_int, default=defaults.stride, metavar="K",
                        help="analyse every K-th frame (faster but less exact: at 2 the motion windows and types "
                             "found on real footage get much worse)")
    parser.add_argument("--start", type=flags.bounded_int(0), default=defaults.start, metavar="S",
                        help="first frame index")
    parser.add_argument("--end", type=flags.positive_int, default=defaults.end, metavar="E",
                        help="stop before this frame index (default: the last frame)")
    cam = parser.add_mutually_exclusive_group()
    cam.add_argument("--fov", type=flags.bounded_float(0.0, 180.0, low_open=True), default=None, metavar="DEG",
                     help="horizontal field of view in degrees (default: the ScanNet camera's, about 58.5 deg)")
    cam.add_argument("--intrinsics", type=intrinsics_arg, default=None, metavar="FX,FY,CX,CY",
                     help="pinhole intrinsics in pixels, fx, fy > 0 (default: from --fov)")
    parser.add_argument("--fps", type=flags.bounded_float(0.0, 1000.0, low_open=True), default=defaults.image_fps,
                        help="frame rate of a folder of images, which has no clock: timestamps index / FPS "
                             "(default: 30, the paper's clip rate; videos keep their own timestamps)")
    parser.add_argument("--score-threshold", type=flags.bounded_float(0.0, 1.0), default=defaults.score_threshold,
                        metavar="T", help="drop detections scoring below T (default: the threshold the model was "
                                          "calibrated for, 0.3 for lite-real-v2, else 0.5)")
    parser.add_argument("--no-person-mask", action="store_true", help="do not segment people as occluders")
    parser.add_argument("--hand-every", type=flags.bounded_int(0), default=defaults.hand_every, metavar="K",
                        help="look for hands (mediapipe) on every K-th analysed frame: the flow method reports a "
                             "hinge far from the hands that move its part; 0: no hands")
    parser.add_argument("--no-flip-rescue", action="store_true",
                        help="do not detect again, mirrored left-right, the frames where something moves outside "
                             "every detection (the flow method's second look; 0.2-0.3 s a frame looked at on 2 cores)")
    parser.add_argument("--method", choices=METHODS, default=defaults.method,
                        help="how articulations are found: flow (tracks of detections explained by the optical "
                             "flow of their pixels), masks (the paper's optimisation against the detected masks); "
                             "two of the paper's baselines, which find no articulation: detector (the per-frame "
                             "detector alone), flow-normal (the paper's Flow+Normal: boxes, axes and scores from "
                             "the optical flow, normals from the detector)")
    parser.add_argument("--formats", default=",".join(defaults.formats), metavar="LIST",
                        help=f"comma-separated outputs among {','.join(ALL_FORMATS)}")
    parser.add_argument("--threads", type=flags.positive_int, default=defaults.threads, metavar="N",
                        help="torch threads per process while detecting (default: half the usable cores shared "
                             "by the workers, 1 to 8; 1 on 2 cores, where it was 4-7x faster than 2 under load)")
    parser.add_argument("--precision", choices=PRECISIONS, default=defaults.precision,
                        help="auto: the detector runs in bf16 where the CPU runs it natively (about 2x faster), "
                             "else fp32; fp32: everywhere, for the same result on every CPU")
    batch = parser.add_mutually_exclusive_group()
    batch.add_argument("--workers", type=flags.positive_int, default=1, metavar="N",
                       help="batch: videos analysed in parallel processes, each loading the detector once")
    batch.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="batch: run on a dask distributed cluster (e.g. tcp://10.0.0.5:8786) instead of local "
                            "processes; its workers must see the inputs and OUTDIR")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the outputs of an earlier run, in a batch redo finished videos (a folder "
                             "holding other files is refused)")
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
    return cast(tuple[float, float, float, float], values)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """Fill a :class:`RunConfig` from parsed flags (ValueError -> InputError with the flag's message)."""
    from arti3d.pipeline import ALL_FORMATS, RunConfig

    formats = tuple(dict.fromkeys(f.strip() for f in args.formats.split(",") if f.strip()))
    if not formats:
        raise InputError(f"--formats must name at least one of {','.join(ALL_FORMATS)}. Got {args.formats!r}")
    try:
        return RunConfig(model=args.model, device=args.device, stride=args.stride, start=args.start, end=args.end,
                         hfov_deg=args.fov, intrinsics=args.intrinsics, image_fps=args.fps,
                         score_threshold=args.score_threshold, person_mask=not args.no_person_mask,
                         hand_every=args.hand_every, flip_rescue=not args.no_flip_rescue, formats=formats,
                         threads=args.threads, method=args.method, precision=args.precision)
    except ValueError as exc:
        raise flags.flag_error(exc, _FLAGS) from None


#: RunConfig fields whose flag is not ``--field-name``.
_FLAGS = {"RunConfig.start/end": "--start/--end", "hfov_deg": "--fov", "person_mask": "--no-person-mask",
          "image_fps": "--fps", "flip_rescue": "--no-flip-rescue"}


def _signed(x: float) -> str:
    return f"{round(float(x), 2) + 0.0:+.2f}"  # + 0.0: never "-0.00"


def write_summary(result: VideoResult, times: StageTimes | None, out: TextIO) -> None:
    """The final table: one line per articulation (type, frames, first -> last value, axis in numbers and words)."""
    from arti3d.export.descriptions import describe_axis, format_range

    n = len(result.video.frame_indices)
    n_det = sum(len(f) for f in result.detections)
    model = result.config.get("model") if isinstance(result.config, dict) else None
    n_art = len(result.articulations)
    out.write(f"{result.video.source}: {n} frames analysed{f' with {model}' if model else ''}, {n_det} detections, "
              f"{len(result.tracks)} track{'' if len(result.tracks) == 1 else 's'}, "
              f"{n_art} articulation{'' if n_art == 1 else 's'}\n")
    if result.articulations:
        out.write(f"{'#':>2} {'type':<11} {'frames':<11} {'motion':<38} {'axis (camera: x right, y down, z fwd)':<52} "
                  f"{'conf':>4}\n")
        for i, a in enumerate(result.articulations):
            d = a.axis.direction
            axis = f"({_signed(d[0])}, {_signed(d[1])}, {_signed(d[2])}) {describe_axis(a.kind, d, a.up_direction)}"
            out.write(f"{i:>2} {a.kind:<11} {f'{a.frames[0]}-{a.frames[-1]}':<11} {format_range(a):<38} "
                      f"{axis:<52} {a.confidence:>4.2f}\n")
    if times is not None:
        parts = ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in times.as_dict().items())
        out.write(f"time: {parts}\n")


def write_outputs_line(result: VideoResult, outdir: str | Path, formats: Sequence[str], out: TextIO) -> None:
    """``outputs in DIR: files`` and, when some format did not apply, ``skipped: names (reason)``."""
    from arti3d.export import skip_reasons
    from arti3d.io.output_folder import owned_files

    folder = Path(outdir)
    names = sorted({Path(f).parts[0] + ("/" if len(Path(f).parts) > 1 else "") for f in owned_files(folder)})
    out.write(f"outputs in {folder}: {', '.join(names) if names else 'none'}\n")
    skipped = skip_reasons(result, formats)
    for reason in dict.fromkeys(skipped.values()):
        out.write(f"skipped {', '.join(k for k, v in skipped.items() if v == reason)}: {reason}\n")


def _run_batch(args: argparse.Namespace, cfg: RunConfig) -> int:
    from arti3d.batch import SUMMARY_CSV, SUMMARY_JSONL, VideoRow, expand_inputs, run_batch

    items = expand_inputs(args.inputs)
    out = sys.stdout
    out.write(f"batch of {len(items)} video{'' if len(items) == 1 else 's'} into {args.out} "
              f"({f'dask cluster {args.scheduler}' if args.scheduler else f'{args.workers} process(es)'})\n")
    out.write(f"{'video':<28} {'status':<8} {'type':<11} {'frames':<9} {'motion':<28} {'conf':>4} {'s':>6}  "
              "axis / error\n")

    def show(row: VideoRow) -> None:
        conf = "" if row.confidence is None else f"{row.confidence:.2f}"
        secs = "" if row.seconds is None else f"{row.seconds:.0f}"
        out.write(f"{row.video_id[:28]:<28} {row.status:<8} {row.type:<11} {row.frames:<9} {row.range[:28]:<28} "
                  f"{conf:>4} {secs:>6}  {row.error or row.axis}\n")
        out.flush()

    try:
        summary = run_batch(items, args.out, cfg, workers=args.workers, scheduler=args.scheduler,
                            overwrite=args.overwrite, on_video=show)
    except ImportError as exc:
        raise InputError(f"--scheduler: {exc}") from None
    counts = {s: sum(r.status == s for r in summary.rows) for s in ("done", "skipped", "failed")}
    out.write(f"{counts['done']} done, {counts['skipped']} skipped (finished before), {counts['failed']} failed; "
              f"summary: {Path(summary.outdir) / SUMMARY_CSV} and {SUMMARY_JSONL}\n")
    return 1 if summary.rows and len(summary.failed) == len(summary.rows) else 0


def run(args: argparse.Namespace) -> int:
    """Run the pipeline on one video and print its summary, or a batch and print one line per video."""
    from arti3d.batch import is_batch

    cfg = config_from_args(args)
    if is_batch(args.inputs):
        return _run_batch(args, cfg)
    if args.workers != 1 or args.scheduler is not None:
        _LOG.warning("--workers and --scheduler apply to batches (several inputs, a folder of videos, a manifest); "
                     "one video runs in this process")
    from arti3d.pipeline import StageTimes, analyze

    times = StageTimes()
    result = analyze(args.inputs[0], args.out, cfg, overwrite=args.overwrite, progress=not args.no_progress,
                     times=times)
    write_summary(result, times, sys.stdout)
    write_outputs_line(result, args.out, cfg.formats, sys.stdout)
    return 0
