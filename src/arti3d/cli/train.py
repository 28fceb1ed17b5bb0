"""``arti3d train --config CONFIG.toml|json``: train the detector (staged or joint), resumable."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from arti3d.cli import flags
from arti3d.errors import InputError
from arti3d.io.documents import load_json_document, load_toml_document

NAME = "train"
HELP = "train the articulation detector on a cached_set JSON (official or synthetic); resumes from out_dir"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    parser.add_argument("--config", required=True, help="TrainConfig as TOML or JSON (see arti3d.train.config)")
    parser.add_argument("--no-resume", action="store_true", help="ignore out_dir/checkpoint.pt and start over")
    parser.add_argument("-o", "--out", default=None, metavar="DIR",
                        help="output folder of checkpoints and weights (default: the config's out_dir)")
    parser.add_argument("--device", type=flags.device, default=None,
                        help=f"{flags.DEVICE_HELP} (default: the config's device)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _check_config_file(path: Path) -> None:
    """Parse the config once with the hardened readers (binary files, 5000-digit integers, deep nesting, a
    top level that is not a table), so that :func:`load_train_config` only sees a well-formed document."""
    if path.suffix.lower() == ".toml":
        load_toml_document(path, "training config")
        return
    doc = load_json_document(path, "training config")
    if not isinstance(doc, dict):
        raise InputError(f"{path}: a training config must be a JSON object of TrainConfig fields. "
                         f"Got a {type(doc).__name__}")


def run(args: argparse.Namespace) -> int:
    """Train and print where the weights went."""
    from arti3d.train import load_train_config, train  # torch: imported only when training

    _check_config_file(Path(args.config))
    try:
        cfg = load_train_config(args.config)
    except (TypeError, ValueError, KeyError, AttributeError, IndexError) as exc:  # a field of the wrong type
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise InputError(f"{args.config}: not a valid training config ({reason})") from None
    if args.device is not None:
        cfg = dataclasses.replace(cfg, device=args.device)
    if args.out is not None:
        cfg = dataclasses.replace(cfg, out_dir=args.out)
    result = train(cfg, resume=not args.no_resume, progress=not args.no_progress)
    sys.stdout.write(f"trained {result.steps} steps in {result.wall_s:.0f} s; weights: {result.weights_path}\n")
    return 0
