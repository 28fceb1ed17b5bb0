"""Methods compared in the paper's Table 2 layout (issue 12 item 7): ``arti3d.pipeline.analyze`` with each
``RunConfig.method`` on the real dev set and on a synthetic held-out split, scored per frame.

    .venv/bin/python benchmarks/bench_methods.py [--methods detector masks flow flow-normal] [--only real|synthetic]
        [--cache DIR] [--synthetic-dir DIR] [--synthetic-clips 12] [--model NAME|PATH]
        [--threads 1] [--out DIR]
    .venv/bin/python benchmarks/bench_methods.py --fit [--fit-dir DIR]

Every method runs ``analyze`` on the whole video (the flow methods need it) with default settings but for
``method``; the per-frame detections it returns are scored with the evaluator behind ``arti3d eval``
(``arti3d.eval.evaluate_paths``, strict protocol, default ``MatchConfig``): recognition AUROC (frame score = its
best detection score), and AP per type at bbox (same type, box IoU > 0.5), bbox+axis (rotation: EA-score > 0.5 on
640x480; translation on the real set, annotated as a direction only: within 20 deg) and bbox+axis+normal (normal
error < 30 deg). The main rows rank the detections by their ``score`` (``EvalConfig(score="raw")``, the paper's
protocol): for masks and flow, the detector's score times 0.6 where no accepted track explains the detection (the
paper's re-scoring, spec 5.2). Rows "..., video score" score the same result.json files of masks and flow by their
``video_score`` (``EvalConfig(score="video")``, ``arti3d.motion_evidence``; only where ``EvalConfig`` has it).

* **Real dev set** (``../shared/data/realvideo_dev.json``, 8 videos): scored at the 96 annotated frames (72
  positive, 24 negative). The annotations have no normals: "+axis+normal" is n/a.
* **Synthetic held-out split**: the first ``--synthetic-clips`` clips of ``arti3d synth --seed 90210 --no-frames``
  (generated once into ``--synthetic-dir``, default ``CACHE/synth-90210-<n>``; seed 90210 is used by no training
  set), scored at every frame of each clip's gt.json (a frame is positive wherever the part is in view).

``--cache DIR`` (default ``/work/cache/video_real`` when it exists) records the detector's outputs and the person
masks per video once and replays them for every method (``benchmarks/detection_cache.py``), so the detector runs
once per video.

``--fit`` fits the Flow+Normal recognition weights (``arti3d.articulate.flow_normal.FITTED_WEIGHTS``): the
recognition features of every frame of ``--fit-clips`` training clips of ``arti3d synth --seed 4242 --no-frames``
(generated into ``--fit-dir``, default ``CACHE/synth-4242-<n>``; person masks from the same segmenter the pipeline
uses, flow as the pipeline computes it for that method), labelled positive inside a ground-truth articulation's
moving window, and prints the weights, the training AUROC and, for the choice of the box threshold and the type
test, the boxes' IoU with the ground truth and the type accuracy on the training clips' moving frames. Exits 0
without doing anything when ../shared/data is absent (real set) or the synthetic clips cannot be made.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from arti3d.articulate.flow_normal import (  # noqa: E402
    FlowNormalConfig,
    detect_frame,
    fit_recognition_weights,
    frame_flow_map,
    recognition_features,
    recognition_score,
)
from arti3d.detect import DEFAULT_MODEL  # noqa: E402
from arti3d.eval import EvalConfig, EvalReport, evaluate_paths  # noqa: E402
from arti3d.eval.realvideo import read_realvideo_clips  # noqa: E402
from arti3d.eval.recognition import auroc  # noqa: E402
from arti3d.flow import FlowConfig, VideoFlow  # noqa: E402
from arti3d.geometry.boxes import box_iou  # noqa: E402
from arti3d.io.video import open_video  # noqa: E402
from arti3d.pipeline import METHODS, RunConfig  # noqa: E402
from arti3d.results import VideoResult  # noqa: E402
from bench_video_real import Runner  # noqa: E402
from detection_cache import DetectionCache  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
REALVIDEO_JSON = SHARED / "realvideo_dev.json"
DEFAULT_CACHE = Path("/work/cache/video_real")
HELD_OUT_SEED = 90210
FIT_SEED = 4242
#: What each method's scores are (result.json's ``score``), for the table's notes.
SCORE_NOTES = {
    "detector": "the raw detector score",
    "masks": "the raw detector score x 0.6 where no accepted track explains the detection (the paper's re-scoring, "
             "spec 5.2)",
    "flow": "as masks, the flow fit deciding which tracks are explained",
    "flow-normal": "the baseline's own logistic-regression score (no detector score)",
    "masks (video score)": "masks' result files ranked by video_score (arti3d.motion_evidence), not the paper's",
    "flow (video score)": "flow's result files ranked by video_score",
}
LABELS = {"detector": "detector alone", "masks": "masks (paper's optimisation)", "flow": "flow (ours, default)",
          "flow-normal": "Flow+Normal baseline"}
#: Whether this checkout's evaluator can rank by ``video_score``.
HAS_VIDEO_SCORE = "score" in {f.name for f in dataclasses.fields(EvalConfig)}


# --------------------------------------------------------------------------------------------- synthetic clips
def synthetic_dataset(folder: Path, clips: int, seed: int) -> list[Path]:
    """The clip folders of ``arti3d synth --seed SEED --clips N --no-frames`` in ``folder`` (generated there once)."""
    found = sorted(p.parent for p in folder.glob("clips/*/gt.json") if (p.parent / "clip.mp4").is_file())
    if len(found) < clips:
        from arti3d.synth import SynthConfig, generate_dataset

        print(f"generating {clips} synthetic clips (seed {seed}) into {folder}", file=sys.stderr, flush=True)
        generate_dataset(SynthConfig(write_frames=False), folder, clips, seed, progress=False)
        found = sorted(p.parent for p in folder.glob("clips/*/gt.json"))
    return found[:clips]


# --------------------------------------------------------------------------------------------- the comparison
def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100.0 * value:.1f}"


def table_row(label: str, report: EvalReport, with_normal: bool) -> str:
    ap = report.ap.ap
    cells = [_pct(report.recognition.auroc)]
    for kind in ("rotation", "translation"):
        cells += [_pct(ap[kind]["bbox"]), _pct(ap[kind]["bbox+axis"]),
                  _pct(ap[kind]["bbox+axis+normal"]) if with_normal else "n/a"]
    return f"| {label} | " + " | ".join(cells) + " |"


TABLE_HEAD = ["| method | Recog. AUROC | Rot. bbox | Rot. bbox+axis | Rot. bbox+axis+normal | Tran. bbox "
              "| Tran. bbox+axis | Tran. bbox+axis+normal |", "|---|---:|---:|---:|---:|---:|---:|---:|"]


def compare(runner: Runner, videos: dict[str, Path], gt: Path, methods: list[str], pred_root: Path,
            args: argparse.Namespace) -> dict[str, Any]:
    """Run every method on every video, save the results under ``pred_root/<method>/``, score them against ``gt``
    (masks and flow also by their video score, where the evaluator has it)."""
    reports: dict[str, EvalReport] = {}
    seconds: dict[str, float] = {}
    frames = 0
    for method in methods:
        cfg = RunConfig(model=args.model, threads=args.threads, formats=(), method=method)  # type: ignore[arg-type]
        folder = pred_root / method
        t0 = time.perf_counter()
        frames = 0
        for name, video in videos.items():
            run = runner.run(video, cfg)
            run.result.save(folder / name / "result.json")
            frames += run.frames
            print(f"{method} {name}: {sum(len(f) for f in run.result.detections)} detections, "
                  f"{len(run.result.articulations)} articulation(s), {run.wall_s:.1f} s"
                  f"{' (detections replayed)' if run.cached else ''}", file=sys.stderr, flush=True)
        seconds[method] = time.perf_counter() - t0
        reports[method] = evaluate_paths(folder, gt, EvalConfig(protocol="strict"))
    for method in methods:
        if HAS_VIDEO_SCORE and method in ("masks", "flow"):
            by_video = EvalConfig(protocol="strict", score="video")
            reports[f"{method} (video score)"] = evaluate_paths(pred_root / method, gt, by_video)
            seconds[f"{method} (video score)"] = seconds[method]
    return {"reports": reports, "seconds": seconds, "frames": frames}


def print_table(title: str, out: dict[str, Any], with_normal: bool) -> None:
    reports: dict[str, EvalReport] = out["reports"]
    first = next(iter(reports.values()))
    rec = first.recognition
    print(f"\n{title}: {first.coverage.frames} frames scored ({rec.positives} positive, {rec.negatives} negative), "
          f"{out['frames']} frames analysed per method\n")
    print("\n".join(TABLE_HEAD))
    for method, report in reports.items():
        print(table_row(LABELS.get(method, method), report, with_normal))
    print("\n| method | rotation parts | translation parts | detections counted (rot / tran) | s, all videos |")
    print("|---|---:|---:|---:|---:|")
    for method, report in reports.items():
        if method.endswith("(video score)"):
            continue
        npos, det = report.ap.npos, report.ap.detections
        print(f"| {method} | {npos['rotation']} | {npos['translation']} | {det['rotation']} / {det['translation']} "
              f"| {out['seconds'][method]:.0f} |")
    print("\nScores: " + "; ".join(f"{m}: {SCORE_NOTES[m]}" for m in reports if m in SCORE_NOTES) + ".")


def _report_json(out: dict[str, Any]) -> dict[str, Any]:
    return {"frames_analysed": out["frames"], "seconds": out["seconds"],
            "reports": {m: r.to_dict() for m, r in out["reports"].items()}}


# --------------------------------------------------------------------------------------------- fit
def _person_segmenter() -> Any:
    try:
        from arti3d.occluders import PersonSegmenter

        return PersonSegmenter()
    except ImportError as exc:
        print(f"person masks skipped: {exc}", file=sys.stderr)
        return None


def clip_maps(clip: Path, segmenter: Any, cfg: FlowNormalConfig) -> tuple[list[Any], VideoResult]:
    """Every analysed frame's magnitude map of a synthetic clip, computed as ``analyze`` does for "flow-normal"
    (default RunConfig: every frame, at most 1280 px; person masks kept out of the camera homography)."""
    run = RunConfig()
    reader = open_video(clip / "clip.mp4", max_side_px=run.max_side_px)
    frames, stamps = [], []
    for f in reader:
        frames.append(f.rgb)
        stamps.append(f.time_s)
    occluders = [None if segmenter is None else segmenter(rgb) for rgb in frames]
    h, w = frames[0].shape[:2]
    flow = VideoFlow(lambda i: frames[i], stamps, FlowConfig(), exclude=lambda i: occluders[i])
    maps = [frame_flow_map(flow, i, w, h, occluders[i], cfg) for i in range(len(frames))]
    return maps, VideoResult.load(clip / "gt.json")


def _moving(gt: VideoResult, frame_index: int) -> bool:
    return any(a.moving_frames is not None and a.moving_frames[0] <= frame_index <= a.moving_frames[1]
               for a in gt.articulations)


def fit(args: argparse.Namespace, cache_root: Path | None) -> int:
    folder = args.fit_dir or (cache_root / f"synth-{FIT_SEED}-{args.fit_clips}" if cache_root else None)
    if folder is None:
        raise SystemExit("--fit needs --fit-dir or --cache")
    clips = synthetic_dataset(Path(folder), args.fit_clips, FIT_SEED)
    cfg = FlowNormalConfig()
    segmenter = _person_segmenter()
    feats, labels, samples = [], [], []
    try:
        for clip in clips:
            maps, gt = clip_maps(clip, segmenter, cfg)
            for fmap, frame_index, truth in zip(maps, gt.video.frame_indices, gt.detections, strict=True):
                if fmap is None:
                    continue
                feats.append(recognition_features(fmap, cfg.thresholds_px))
                labels.append(_moving(gt, frame_index))
                if labels[-1] and truth:
                    samples.append((fmap, frame_index, truth[0]))
            print(f"{clip.name}: {len(maps)} frames, {sum(_moving(gt, i) for i in gt.video.frame_indices)} moving",
                  file=sys.stderr, flush=True)
    finally:
        if segmenter is not None:
            segmenter.close()
    x, y = np.array(feats), np.array(labels, dtype=float)
    weights, bias = fit_recognition_weights(x, y)
    train_scores = [recognition_score(f, weights, bias) for f in x]
    print(f"\nFlow+Normal recognition fit: {len(clips)} clips of seed {FIT_SEED} in {folder}, {len(y)} frames "
          f"({int(y.sum())} moving); thresholds {cfg.thresholds_px} px (at {cfg.reference_side_px:g} px per "
          f"{cfg.gap_s:g} s)\n")
    print(f"FITTED_WEIGHTS: tuple[float, ...] = ({', '.join(f'{w:.6g}' for w in weights)})")
    print(f"FITTED_BIAS: float = {bias:.6g}")
    print(f"training AUROC {auroc(y, train_scores):.3f}")
    print("\nBoxes on the training clips' moving frames (largest component; IoU with the ground-truth box; type "
          "from the default type test):\n")
    print("| box threshold px | frames with a box | mean IoU | IoU > 0.5 | type right |")
    print("|---:|---:|---:|---:|---:|")
    for threshold in (0.75, 1.0, 1.5, 2.0, 3.0, 4.0):
        c = FlowNormalConfig(box_threshold_px=threshold)
        ious, kinds, boxed = [], [], 0
        for fmap, frame_index, part in samples:
            dets = detect_frame(fmap, frame_index, (), c)
            iou = float(box_iou(np.array([dets[0].box_xyxy_px]), np.array([part.box_xyxy_px]))[0, 0]) if dets else 0.0
            boxed += bool(dets)
            ious.append(iou)
            kinds.append(bool(dets) and dets[0].kind == part.kind)
        print(f"| {threshold:g} | {boxed}/{len(samples)} | {statistics.fmean(ious):.2f} | "
              f"{np.mean(np.array(ious) > 0.5):.0%} | {np.mean(kinds):.0%} |")
    return 0


# --------------------------------------------------------------------------------------------- main
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=["detector", "masks", "flow", "flow-normal"],
                        choices=METHODS, help="methods to compare, in table order")
    parser.add_argument("--only", choices=("real", "synthetic"), default=None, help="one of the two tables")
    parser.add_argument("--model", default=DEFAULT_MODEL, help="shipped model name or weights file")
    parser.add_argument("--threads", type=int, default=1, help="torch threads while detecting")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE if DEFAULT_CACHE.is_dir() else None,
                        help="detection cache folder (recorded, then replayed)")
    parser.add_argument("--synthetic-dir", type=Path, default=None,
                        help="held-out clips (generated there once; default CACHE/synth-90210-N)")
    parser.add_argument("--synthetic-clips", type=int, default=12, help="held-out clips")
    parser.add_argument("--annotations", type=Path, default=REALVIDEO_JSON, help="realvideo annotation JSON")
    parser.add_argument("--out", type=Path, default=None, help="keep every result.json and bench_methods.json here")
    parser.add_argument("--fit", action="store_true", help="fit the Flow+Normal recognition weights instead")
    parser.add_argument("--fit-dir", type=Path, default=None, help="training clips (default CACHE/synth-4242-N)")
    parser.add_argument("--fit-clips", type=int, default=12, help="training clips")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.fit:
        return fit(args, args.cache)
    runner = Runner(args.model, DetectionCache(args.cache) if args.cache is not None else None, refresh=False)
    report: dict[str, Any] = {"command": " ".join([Path(sys.argv[0]).name, *(argv or sys.argv[1:])]),
                              "model": args.model, "methods": args.methods, "load_average": os.getloadavg()[0]}
    print(f"model {args.model}, {args.threads} thread(s), cache {args.cache}, load average "
          f"{os.getloadavg()[0]:.1f}", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="arti3d-bench-methods-") as tmp:
        root = args.out or Path(tmp)
        if args.only in (None, "real") and args.annotations.is_file():
            clips = read_realvideo_clips(args.annotations)
            out = compare(runner, {c.name: c.video_path for c in clips}, args.annotations, args.methods,
                          root / "real", args)
            print_table(f"Real dev set ({args.annotations.name}, {len(clips)} videos)", out, with_normal=False)
            report["real"] = _report_json(out)
        elif args.only in (None, "real"):
            print(f"{args.annotations} is absent; no real table")
        if args.only in (None, "synthetic"):
            folder = args.synthetic_dir or (args.cache / f"synth-{HELD_OUT_SEED}-{args.synthetic_clips}"
                                            if args.cache is not None else root / "synth")
            clip_dirs = synthetic_dataset(Path(folder), args.synthetic_clips, HELD_OUT_SEED)
            out = compare(runner, {c.name: c / "clip.mp4" for c in clip_dirs}, Path(folder), args.methods,
                          root / "synthetic", args)
            print_table(f"Synthetic held-out split ({len(clip_dirs)} clips of seed {HELD_OUT_SEED})", out,
                        with_normal=True)
            report["synthetic"] = _report_json(out)
        if args.out is not None:
            (args.out / "bench_methods.json").write_text(json.dumps(report, indent=1, default=str) + "\n",
                                                         encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
