"""``arti3d eval``: score predictions (result.json files) against official or synthetic ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arti3d.errors import InputError
from arti3d.io.documents import load_json_document
from arti3d.io.output_folder import writable_location

NAME = "eval"
HELP = ("evaluate result.json predictions against a cached_set_<split>.json or a synthetic dataset: "
        "AUROC, articulation AP (paper Tables 1-2) and 3D errors")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's flags."""
    from arti3d.eval import PROTOCOLS, SCORES

    parser.add_argument("--pred", required=True, help="a result.json, or a folder searched recursively for them")
    parser.add_argument("--gt", required=True,
                        help="official cached_set_<split>.json, a synthetic dataset folder (clips/*/gt.json), "
                             "or one gt.json")
    parser.add_argument("--protocol", choices=PROTOCOLS, default="strict",
                        help="strict (default: every prediction counted) or official (the authors' evaluator, "
                             "quirks included, comparable with the paper)")
    parser.add_argument("--score", choices=SCORES, default="raw",
                        help="which detection score is evaluated: raw (default: each detection's per-frame score, "
                             "the paper's protocol) or video (its video_score: up where an articulation explains "
                             "the moving part, down where it is static or unexplained; result.json 1.1)")
    parser.add_argument("-o", "--out", default=None,
                        help="folder for metrics.json, tables.txt and pr_<type>.png (default: print the tables only)")
    parser.add_argument("--gt-normals", choices=("auto", "official", "camera"), default="auto",
                        help="frame of the normals in a cached_set JSON (auto: camera when the annotations "
                             "carry plane_offset_m, as in our synthetic sets; else the authors' convention)")


def _check_gt_file(path: Path) -> None:
    """A ground-truth file is parsed once with the hardened reader first, so that hostile JSON (a 5000-digit
    integer, deep nesting, binary bytes) is one error line naming it."""
    from arti3d.eval import EvalInputError

    if path.is_file() or (path.exists() and not path.is_dir()):
        try:
            load_json_document(path, "ground-truth file")
        except InputError as exc:
            raise EvalInputError(str(exc)) from None


def _check_out(path: Path) -> None:
    from arti3d.eval import EvalInputError

    if path.exists() and not path.is_dir():
        raise EvalInputError(f"{path}: --out exists and is not a folder")
    writable_location(path)


def run(args: argparse.Namespace) -> int:
    """Evaluate, print the tables, and write the files when --out is given."""
    from arti3d.eval import EvalConfig, EvalInputError, evaluate_paths, format_tables, write_report

    if args.out is not None:
        _check_out(Path(args.out))  # before the evaluation, which may take a while
    _check_gt_file(Path(args.gt))
    report = evaluate_paths(args.pred, args.gt, EvalConfig(protocol=args.protocol, score=args.score),
                            normal_frame=args.gt_normals)
    sys.stdout.write(format_tables(report))
    if args.out is not None:
        try:
            written = write_report(report, args.out)
        except OSError as exc:
            raise EvalInputError(f"{args.out}: cannot write the report ({exc.strerror or exc})") from None
        sys.stdout.write(f"wrote {', '.join(str(p) for p in written)}\n")
    return 0
