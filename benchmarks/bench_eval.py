"""Speed of the evaluation toolkit on 10,000 frames (target: well under 10 s per protocol).

Builds 1,000 synthetic clips x 10 frames in memory (60 % positive clips with one part per frame,
3 noisy detections per positive frame, 1 spurious detection on half of the negative frames), then times
each stage. The baseline is ``pair_frames`` alone (matching predictions to ground truth frames), which
every protocol must do; ratios are against it.

Run: .venv/bin/python benchmarks/bench_eval.py [--clips 1000] [--frames 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from arti3d.eval import EvalConfig, PredictionSet, evaluate, load_ground_truth
from arti3d.eval.ground_truth import ground_truth_from_results
from arti3d.eval.predictions import load_predictions, pair_frames
from arti3d.geometry.camera import Camera
from arti3d.results import FrameDetection, VideoInfo, VideoResult


def det(frame: int, box: tuple[float, float, float, float], kind: str = "rotation", score: float = 1.0,
        t: float = 0.0, offset_px: float = 0.0, normal: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> FrameDetection:
    return FrameDetection(frame_index=frame, box_xyxy_px=box, score=score, kind=kind,  # type: ignore[arg-type]
                          plane_normal=normal, plane_offset_m=2.0,
                          rotation_axis=(math.sin(t), math.cos(t), offset_px) if kind == "rotation" else None,
                          translation_axis=(math.sin(t), math.cos(t)) if kind == "translation" else None)


def random_dataset(rng: np.random.Generator, n_pos: int, n_neg: int, frames: int) -> dict[str, VideoResult]:
    """Positive clips with one random part per frame, negative clips with none (640x480)."""
    out = {}
    for i in range(n_pos + n_neg):
        per_frame: list[tuple[FrameDetection, ...]] = []
        for f in range(frames):
            if i >= n_pos:
                per_frame.append(())
                continue
            x1, y1 = rng.uniform(20, 300), rng.uniform(20, 200)
            box = (x1, y1, x1 + rng.uniform(80, 300), y1 + rng.uniform(80, 260))
            n = rng.normal(size=3)
            n[2] = abs(n[2]) + 1.0
            n /= np.linalg.norm(n)
            per_frame.append((det(f, box, "rotation" if i % 2 == 0 else "translation", 1.0,
                                  float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0, 60)),
                                  tuple(float(v) for v in n)),))  # type: ignore[arg-type]
        info = VideoInfo(source=f"/clips/c{i:05d}.mp4", width=640, height=480, fps=30.0,
                         frame_indices=tuple(range(frames)), timestamps_s=tuple(f / 30 for f in range(frames)))
        out[f"c{i:05d}"] = VideoResult(video=info, camera=Camera.default(640, 480), detections=tuple(per_frame))
    return out


def save_all(root: Path, results: dict[str, VideoResult], name: str) -> None:
    for clip, r in results.items():
        r.save(root / clip / name)


def noisy(d: FrameDetection, rng: np.random.Generator) -> list[FrameDetection]:
    out = []
    for k in range(3):
        jitter = rng.normal(scale=8.0 * (k + 1), size=4)
        x1, y1, x2, y2 = (np.asarray(d.box_xyxy_px) + jitter).tolist()
        box = (min(x1, x2), min(y1, y2), max(x1, x2), max(y1, y2))
        t = math.atan2(*(d.rotation_axis or d.translation_axis or (0.0, 1.0))[:2]) + rng.normal(scale=0.3)
        rot = None if d.rotation_axis is None else (math.sin(t), math.cos(t), d.rotation_axis[2] + rng.normal(scale=20))
        tra = None if d.translation_axis is None else (math.sin(t), math.cos(t))
        out.append(dataclasses.replace(d, box_xyxy_px=box, score=float(rng.uniform(0.3, 1.0)),
                                       rotation_axis=rot, translation_axis=tra))
    return out


def predictions(gt: dict[str, VideoResult], rng: np.random.Generator) -> dict[str, VideoResult]:
    out = {}
    for clip, r in gt.items():
        frames = []
        for i, ds in zip(r.video.frame_indices, r.detections, strict=True):
            dets = [x for d in ds for x in noisy(d, rng)]
            if not ds and rng.uniform() < 0.5:
                dets = [det(i, (50, 50, 200, 220), score=float(rng.uniform(0.0, 0.8)))]
            frames.append(tuple(dets))
        out[clip] = dataclasses.replace(r, detections=tuple(frames))
    return out


def timed(fn, repeat: int = 1):  # type: ignore[no-untyped-def]
    best, value = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--clips", type=int, default=1000)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--io-clips", type=int, default=200, help="clips written and read back for the I/O row")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n_pos = int(0.6 * args.clips)
    gt_videos = random_dataset(rng, n_pos=n_pos, n_neg=args.clips - n_pos, frames=args.frames)
    pred_videos = predictions(gt_videos, rng)
    gt = ground_truth_from_results(gt_videos)
    preds = PredictionSet(results=pred_videos, paths={c: Path(c) for c in pred_videos})
    n_frames = len(gt.frames)
    n_dets = sum(len(ds) for r in pred_videos.values() for ds in r.detections)
    base, _ = timed(lambda: pair_frames(preds, gt), repeat=3)
    rows = [("pair_frames (baseline)", base, None)]
    for protocol in ("strict", "official"):
        t, report = timed(lambda p=protocol: evaluate(preds, gt, EvalConfig(protocol=p)), repeat=3)
        rows.append((f"evaluate, {protocol}", t, report))
    with tempfile.TemporaryDirectory() as tmp:
        sub = dict(list(gt_videos.items())[: args.io_clips])
        save_all(Path(tmp) / "gt" / "clips", sub, "gt.json")
        save_all(Path(tmp) / "pred", {c: pred_videos[c] for c in sub}, "result.json")
        t_io, _ = timed(lambda: (load_ground_truth(Path(tmp) / "gt"), load_predictions(Path(tmp) / "pred")))
    print(f"{n_frames} frames, {len(gt_videos)} clips, {n_dets} detections")
    print(f"{'stage':<28} {'time s':>8} {'x baseline':>10}  AUROC  rot bbox/+axis/+normal")
    for name, t, report in rows:
        extra = ""
        if report is not None:
            ap = report.ap.ap["rotation"]
            extra = (f"  {report.recognition.auroc:.3f}  {ap['bbox']:.3f}/{ap['bbox+axis']:.3f}/"
                     f"{ap['bbox+axis+normal']:.3f}")
        print(f"{name:<28} {t:>8.3f} {t / base:>10.1f}{extra}")
    print(f"{'load JSON, ' + str(args.io_clips) + ' clips x 2':<28} {t_io:>8.3f} {t_io / base:>10.1f}"
          f"  ({t_io / (2 * args.io_clips) * 1e3:.1f} ms per result.json incl. schema validation)")


if __name__ == "__main__":
    main()
