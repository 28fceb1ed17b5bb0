"""``arti3d synth``: generate synthetic articulation clips with full 3D ground truth (and a contact sheet)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from arti3d.cli.flags import flag_error
from arti3d.errors import InputError
from arti3d.io.output_folder import writable_location

NAME = "synth"
HELP = "generate synthetic videos of people opening/closing doors, drawers, laptops... with exact 3D ground truth"

_LOG = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    from arti3d.synth import SynthConfig

    parser.add_argument("-o", "--out", required=True, type=Path,
                        help="output folder (clips/, keyframes/, cached_set_*.json)")
    parser.add_argument("--clips", type=int, default=10, help="number of clips to generate (default 10; 0 with "
                                                               "--preview only draws the contact sheet)")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (default 0); same seed, same ground truth")
    defaults = SynthConfig()
    parser.add_argument("--frames", type=int, default=defaults.num_frames, help="frames per clip")
    parser.add_argument("--fps", type=float, default=defaults.fps, help="frame rate in frames per second")
    parser.add_argument("--size", default=f"{defaults.width}x{defaults.height}", help="frame size WxH in pixels")
    parser.add_argument("--textures", default=None, help="folder of extra texture photos (jpg/png)")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--negatives", type=float, default=defaults.negative_fraction,
                        help="fraction of clips without articulation")
    parser.add_argument("--no-video", action="store_true", help="do not write clip.mp4")
    parser.add_argument("--no-frames", action="store_true", help="write only the key frames, not frames/*.jpg")
    parser.add_argument("--keyframes-only", action="store_true",
                        help="render only the key frames (5, 15, ..., 85): ~5x faster detector training data, "
                             "no video")
    parser.add_argument("--depth", choices=("keyframes", "all"), default=defaults.depth_frames,
                        help="which frames' depth maps extra.npz holds")
    parser.add_argument("--shake", type=float, default=defaults.shake,
                        help="hand-held camera motion scale (0 = tripod)")
    parser.add_argument("--preview", action="store_true", help="also write OUT/preview.png (a contact sheet)")


#: Most clips one command generates, and most worker processes.
MAX_CLIPS = 1_000_000
MAX_WORKERS = 256


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError as exc:
        raise InputError(f"--size must look like 640x480. Got {text[:40]!r}") from exc
    return w, h


#: SynthConfig fields (and phrases of its messages) whose flag is not ``--field-name``.
_FLAGS = {"SynthConfig width/height": "--size", "SynthConfig:": "--size/--frames:", "num_frames": "--frames",
          "negative_fraction": "--negatives", "textures_dir": "--textures", "depth_frames": "--depth"}


def _check_flags(args: argparse.Namespace) -> None:
    from arti3d.synth.textures import user_photo_paths

    if not 0 <= args.clips <= MAX_CLIPS:
        raise InputError(f"--clips must be in [0, {MAX_CLIPS}]. Got {args.clips}")
    if not 1 <= args.workers <= MAX_WORKERS:
        raise InputError(f"--workers must be in [1, {MAX_WORKERS}]. Got {args.workers}")
    if not 0 <= args.seed < 2**32:
        raise InputError(f"--seed must be in [0, 2**32). Got {args.seed}")
    user_photo_paths(args.textures)  # a bad --textures folder is refused before anything is rendered
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"{args.out}: output path exists and is not a folder")
    writable_location(args.out)


def run(args: argparse.Namespace) -> int:
    """Generate the clips, then the contact sheet if asked."""
    from arti3d.synth import SynthConfig, generate_dataset, write_preview

    width, height = _size(args.size)
    try:
        config = SynthConfig(width=width, height=height, num_frames=args.frames, fps=args.fps,
                             negative_fraction=args.negatives, textures_dir=args.textures,
                             depth_frames=args.depth, write_video=not args.no_video,
                             write_frames=not args.no_frames, shake=args.shake,
                             render_frames="keyframes" if args.keyframes_only else "all")
    except ValueError as exc:
        raise flag_error(exc, _FLAGS) from None
    _check_flags(args)
    if args.clips:
        summaries = generate_dataset(config, args.out, args.clips, args.seed, workers=args.workers)
        positives = sum(s.positive for s in summaries)
        sys.stdout.write(f"wrote {len(summaries)} clips ({positives} positive) to {args.out}\n")
    if args.preview:
        path = write_preview(args.out)
        sys.stdout.write(f"contact sheet: {path}\n")
    return 0
