"""``arti3d mine``: mine videos into annotation clips; import mosaic annotations; select Charades mini-clips."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arti3d.cli.flags import flag_error, positive_int
from arti3d.errors import InputError
from arti3d.io.documents import read_text_document
from arti3d.io.output_folder import writable_location
from arti3d.mine.annotations import ImportConfig
from arti3d.mine.category import CategoryConfig
from arti3d.mine.clips import ClipConfig
from arti3d.mine.hands import HandConfig
from arti3d.mine.runner import MineConfig
from arti3d.mine.shots import ShotConfig

NAME = "mine"
HELP = ("mine videos into 3 s clips worth annotating (shots, hand filter, keyframes, mosaics, manifest); "
        "or import mosaic annotations (--annotations) or cut Charades mini-clips (--charades)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    parser.add_argument("videos", nargs="*", metavar="VIDEOS",
                        help="video files, image folders or images (with --charades: folders holding <id>.mp4)")
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="OUTDIR", help="output folder")
    run = parser.add_mutually_exclusive_group()
    run.add_argument("--workers", type=positive_int, default=None,
                     help="parallel processes (default: CPU count; 1: serial)")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="run on a dask distributed cluster (e.g. tcp://10.0.0.5:8786); workers must see OUTDIR")
    shots = parser.add_argument_group("shots")
    shot, hand, category, clip, imports = ShotConfig(), HandConfig(), CategoryConfig(), ClipConfig(), ImportConfig()
    shots.add_argument("--stride", type=int, default=shot.stride, help="analyse every N-th frame")
    shots.add_argument("--analysis-size", type=int, default=shot.max_side_px, help="longer side in px for analysis")
    shots.add_argument("--max-speed", type=float, default=shot.max_speed_per_s,
                       help="largest camera motion, image diagonals per second")
    shots.add_argument("--max-drift", type=float, default=shot.max_drift,
                       help="largest motion from a shot's first frame, image diagonals")
    shots.add_argument("--min-shot-s", type=float, default=shot.min_shot_s, help="shorter shots are dropped (s)")
    filters = parser.add_argument_group("filters")
    filters.add_argument("--no-hands", action="store_true", help="keep shots without hands (no mediapipe needed)")
    filters.add_argument("--hand-interval-s", type=float, default=hand.interval_s, help="hand sampling interval (s)")
    filters.add_argument("--category-model", default=None, metavar="PATH",
                         help="articulation detector weights (or shipped name) scoring each clip's keyframes")
    filters.add_argument("--category-min-score", type=float, default=category.min_score,
                         help="keep clips scoring >= this")
    clips = parser.add_argument_group("clips")
    clips.add_argument("--clip-size", type=int, default=clip.max_side_px, help="longer side of written frames in px")
    clips.add_argument("--no-clip-video", action="store_true", help="write keyframes and mosaics only")
    parser.add_argument("--shots", action="store_true", help="also list every shot found, with its decision")
    clips.add_argument("--source", choices=("video", "folder"), default=MineConfig().source,
                       help="a video's source (uploader) for splits: itself, or its folder's name")
    imp = parser.add_argument_group("annotation import (--annotations)")
    imp.add_argument("--annotations", type=Path, default=None, metavar="FILE",
                     help="mosaic annotations (JSON/JSON lines) -> OUTDIR/cached_set_<split>.json")
    imp.add_argument("--split-seed", type=int, default=imports.seed, help="seed of the source split and negatives")
    imp.add_argument("--negatives-per-shot", type=int, default=imports.negatives_per_shot,
                     help="negative clips per positive shot")
    imp.add_argument("--val-sources", type=Path, default=None, help="text file: one validation source a line")
    imp.add_argument("--test-sources", type=Path, default=None, help="text file: one test source a line")
    parser.add_argument("--charades", type=Path, default=None, metavar="CSV",
                        help="Charades annotation CSV: cut the 3 s mini-clips of the 8 opening/closing actions")


#: Config fields whose flag is not ``--field-name``.
_FLAGS = {"ShotConfig.max_side_px": "--analysis-size", "max_speed_per_s": "--max-speed",
          "interval_s": "--hand-interval-s", "CategoryConfig.min_score": "--category-min-score",
          "ClipConfig.max_side_px": "--clip-size", "ImportConfig.seed": "--split-seed",
          "CategoryConfig.model": "--category-model"}


def _read_list(path: Path | None) -> list[str]:
    if path is None:
        return []
    text = read_text_document(path, "source list")
    return [line.strip() for line in text.splitlines() if line.strip()]


def _import(args: argparse.Namespace) -> int:
    from arti3d.mine.annotations import ImportConfig, import_annotations

    try:
        config = ImportConfig(seed=args.split_seed, negatives_per_shot=args.negatives_per_shot,
                              split_sources={"val": _read_list(args.val_sources),
                                             "test": _read_list(args.test_sources)})
    except ValueError as exc:
        raise flag_error(exc, _FLAGS) from None
    report = import_annotations(args.out, args.annotations, config)
    out = sys.stdout
    out.write(f"{'split':<6} {'positive frames':>15} {'negative frames':>15} {'boxes':>6}  file\n")
    for split, counts in report.counts.items():
        out.write(f"{split:<6} {counts['positive_frames']:>15} {counts['negative_frames']:>15} "
                  f"{counts['boxes']:>6}  {report.files[split]}\n")
    for line in report.skipped:
        out.write(f"skipped: {line}\n")
    return 0


def _charades(args: argparse.Namespace) -> int:
    from arti3d.mine.charades import mine_charades
    from arti3d.mine.clips import ClipConfig

    try:
        config = ClipConfig(max_side_px=args.clip_size, write_video=not args.no_clip_video)
    except ValueError as exc:
        raise flag_error(exc, _FLAGS) from None
    records = mine_charades(args.charades, [Path(v) for v in args.videos], args.out, config)
    written = sum(1 for r in records if r["decision"] == "written")
    sys.stdout.write(f"charades: {written} mini-clips written, {len(records) - written} dropped, into {args.out}\n")
    return 0


def _print_shots(outdir: Path, video_ids: set[str]) -> None:
    from arti3d.mine.manifest import Manifest

    out = sys.stdout
    out.write(f"{'video':<32} {'shot':>4} {'frames':>11} {'seconds':>13} {'ended by':<8} decision\n")
    for s in Manifest.in_folder(outdir).current("shot"):
        if s["video_id"] in video_ids:
            out.write(f"{s['video_id'][:32]:<32} {s['shot_id']:>4} {s['start_frame']:>5}-{s['end_frame']:<5} "
                      f"{s['start_s']:>6.2f}-{s['end_s']:<6.2f} {s['ended_by']:<8} {s['decision']}: {s['reason']}\n")


def _mine(args: argparse.Namespace) -> int:
    from arti3d.mine.category import CategoryConfig
    from arti3d.mine.clips import ClipConfig
    from arti3d.mine.hands import HandConfig
    from arti3d.mine.runner import MineConfig, VideoSummary, run_mining
    from arti3d.mine.shots import ShotConfig

    if not args.videos:
        raise InputError("no VIDEOS given (or use --annotations / --charades)")
    try:
        config = MineConfig(
            shots=ShotConfig(stride=args.stride, max_side_px=args.analysis_size, max_speed_per_s=args.max_speed,
                             max_drift=args.max_drift, min_shot_s=args.min_shot_s),
            hands=HandConfig(enabled=not args.no_hands, interval_s=args.hand_interval_s),
            category=CategoryConfig(model=args.category_model, min_score=args.category_min_score),
            clips=ClipConfig(max_side_px=args.clip_size, write_video=not args.no_clip_video), source=args.source)
    except ValueError as exc:
        raise flag_error(exc, _FLAGS) from None
    out = sys.stdout
    out.write(f"{'video':<32} {'status':<8} {'shots':>5} {'kept':>5} {'clips':>5}  error\n")

    def show(v: VideoSummary) -> None:
        out.write(f"{v.video_id[:32]:<32} {v.status:<8} {v.shots_found:>5} {v.shots_kept:>5} "
                  f"{v.clips_written:>5}  {v.error or ''}\n")
        out.flush()

    try:
        summary = run_mining(args.videos, args.out, config, workers=args.workers, scheduler=args.scheduler,
                             on_video=show, progress=False)
    except ImportError as exc:
        raise InputError(f"{exc} (or pass --no-hands)") from None
    if args.shots:
        _print_shots(args.out, {v.video_id for v in summary.videos})
    out.write(f"manifest: {Path(args.out) / 'manifest.jsonl'}\n")
    return 1 if summary.videos and len(summary.failed) == len(summary.videos) else 0


def run(args: argparse.Namespace) -> int:
    """Dispatch to mining, annotation import or Charades selection; exit 1 when every video failed."""
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"{args.out}: output path exists and is not a folder")
    writable_location(args.out)  # before any input is read: OUTDIR under a file or in a read-only place
    if args.annotations is not None:
        return _import(args)
    if args.charades is not None:
        return _charades(args)
    return _mine(args)
