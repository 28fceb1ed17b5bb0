"""Real-data benchmark: the detector on the 8 annotated shared videos and the DoorDetect dev photos.

    .venv/bin/python benchmarks/bench_real.py [--model NAME|PATH ...] [--threads 1] [--device cpu] [--out DIR]
        [--motion [--cache DIR]]

For each ``--model`` (default: the shipped ``arti3d.detect.DEFAULT_MODEL``; repeat the flag to compare):

1. runs the per-frame detector on the annotated frames of ``../shared/data/realvideo_dev.json`` (72 positive,
   24 negative; only those frames are decoded, in the videos' own pixels after display rotation) and on the
   209 photos of ``../shared/data/doordetect/dev.txt``;
2. writes the detections as result.json files (``OUT/<model>/realvideo/<clip>/result.json``, source = the
   video; ``OUT/<model>/doordetect/<id>/result.json``, source = the photo; masks left out, nothing scores
   them), so ``arti3d eval --pred OUT/<model>/realvideo --gt ../shared/data/realvideo_dev.json`` (and
   ``--pred OUT/<model>/doordetect --gt ../shared/data/doordetect``) print the same numbers;
3. scores them with ``arti3d.eval.evaluate_paths`` (strict protocol, default ``MatchConfig``): per frame,
   box IoU > 0.5 with the same type; +axis for rotation = EA-score > 0.5 on border-to-border lines at
   640x480; for translation (annotated as a direction only) = predicted line within 20 deg of it; VOC AP
   per type; recognition AUROC over positive vs negative frames (frame score = best detection score);
   DoorDetect: class-agnostic part-box AP50 (every detection with score >= 0.05 counted as a part).

``--motion`` adds two rows per model from ``arti3d run`` itself: ``arti3d.pipeline.analyze`` with the default
``RunConfig`` (tracking, the articulation stage, person masks when mediapipe is there) on each whole video,
written to ``OUT/<model>+run/realvideo/<clip>/result.json`` and scored twice: "run, raw score" ranks the
detections by their per-frame ``score`` (the paper's protocol: detections below the run's threshold dropped,
unexplained ones x0.6, spec 5.2) and "run, video score" by their ``video_score`` (``arti3d.motion_evidence``:
up where an accepted articulation explains a part that moves at that frame, down where it is static or
unexplained), i.e. ``arti3d eval --pred OUT/<model>+run/realvideo --gt ../shared/data/realvideo_dev.json
--score raw|video``. Their DoorDetect column is the per-frame row's (a photo has no video), and their s/image
is seconds per analysed frame of the whole videos. ``--cache DIR`` records the detector's outputs and person
masks on the first run and replays them afterwards (``benchmarks/detection_cache.py``, as
``bench_video_real.py --cache`` does; the same DIR serves both), so s/image then leaves detection out.

Prints a markdown table per model and the matched annotated parts per video ("6/9": same-type box
matches; in brackets, box matches by a detection of either type and bbox+axis matches). Skips (exit 0)
when ../shared/data is absent.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from arti3d.detect import DEFAULT_MODEL, Detector  # noqa: E402
from arti3d.eval import EvalConfig, EvalReport, evaluate_paths  # noqa: E402
from arti3d.eval.doordetect import read_doordetect_images  # noqa: E402
from arti3d.eval.realvideo import RealVideoClip, read_realvideo_clips  # noqa: E402
from arti3d.geometry.camera import Camera  # noqa: E402
from arti3d.io.images import read_image  # noqa: E402
from arti3d.io.video import open_video  # noqa: E402
from arti3d.pipeline import RunConfig  # noqa: E402
from arti3d.results import FrameDetection, VideoInfo, VideoResult  # noqa: E402
from bench_video_real import Runner  # noqa: E402
from detection_cache import DetectionCache  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
REALVIDEO_JSON = SHARED / "realvideo_dev.json"
DOORDETECT = SHARED / "doordetect"  # the folder stands for its dev split (dev.txt)


def _result(source: Path, width: int, height: int, fps: float, indices: list[int], times_s: list[float],
            dets: list[list[FrameDetection]], model: str) -> VideoResult:
    return VideoResult(
        video=VideoInfo(source=str(source), width=width, height=height, fps=fps, frame_indices=tuple(indices),
                        timestamps_s=tuple(times_s)),
        camera=Camera.default(width, height),
        detections=tuple(tuple(dataclasses.replace(d, mask=None) for d in frame) for frame in dets),
        config={"detector": model, "benchmark": "bench_real.py"})


def predict_clip(detector: Detector, clip: RealVideoClip, out_dir: Path, model: str) -> int:
    """Detect on the clip's annotated frames only; write out_dir/<clip>/result.json; return frames done."""
    wanted = set(clip.frame_indices)
    reader = open_video(clip.video_path)
    if (reader.info.width, reader.info.height) != (clip.width, clip.height):
        raise SystemExit(f"{clip.video_path}: decodes at {reader.info.width}x{reader.info.height}, "
                         f"annotated at {clip.width}x{clip.height}")
    last = max(wanted)
    decoded = {}
    for f in reader:  # decode no further than the last frame needed
        if f.index in wanted:
            decoded[f.index] = f
        if f.index >= last:
            break
    frames = [decoded[i] for i in sorted(wanted) if i in decoded]
    if len(frames) != len(wanted):
        raise SystemExit(f"{clip.video_path}: decoded {len(frames)} of the {len(wanted)} annotated frames")
    dets = detector([f.rgb for f in frames], frame_indices=[f.index for f in frames])
    _result(clip.video_path, clip.width, clip.height, reader.info.fps, [f.index for f in frames],
            [f.time_s for f in frames], dets, model).save(out_dir / clip.name / "result.json")
    return len(frames)


def predict_photos(detector: Detector, out_dir: Path, model: str) -> int:
    """Detect on every DoorDetect dev photo; one result.json per photo; return photos done."""
    images = read_doordetect_images(DOORDETECT)
    for im in images:
        rgb = read_image(im.image_path)
        dets = detector([rgb], frame_indices=[0])
        _result(im.image_path, rgb.shape[1], rgb.shape[0], 0.0, [0], [0.0], dets, model).save(
            out_dir / im.name / "result.json")
    return len(images)


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class ModelScores:
    """What one model scored on both sets."""

    model: str
    video: EvalReport
    photos: EvalReport
    seconds_per_image: float


def _folder(out_root: Path, model: str) -> Path:
    return out_root / re.sub(r"[^A-Za-z0-9._-]+", "_", Path(model).stem if Path(model).is_file() else model)


def score_model(model: str, out_root: Path, device: str) -> ModelScores:
    """Predict per frame with ``model`` into ``out_root`` and score both sets through arti3d.eval."""
    detector = Detector.load(model, device)
    folder = _folder(out_root, model)
    t0 = time.perf_counter()
    n = sum(predict_clip(detector, clip, folder / "realvideo", model) for clip in read_realvideo_clips(REALVIDEO_JSON))
    n += predict_photos(detector, folder / "doordetect", model)
    seconds = (time.perf_counter() - t0) / max(n, 1)
    cfg = EvalConfig(protocol="strict")
    return ModelScores(model=model, video=evaluate_paths(folder / "realvideo", REALVIDEO_JSON, cfg),
                       photos=evaluate_paths(folder / "doordetect", DOORDETECT, cfg), seconds_per_image=seconds)


def score_runs(model: str, out_root: Path, device: str, threads: int, photos: EvalReport,
               cache: DetectionCache | None) -> list[ModelScores]:
    """``analyze`` (default RunConfig) on each whole real video; the results scored by their raw and their video
    scores (``EvalConfig.score``); ``photos`` stands in for the DoorDetect column."""
    runner = Runner(model, cache, refresh=False)
    folder = _folder(out_root, model).with_name(_folder(out_root, model).name + "+run") / "realvideo"
    cfg = RunConfig(model=model, device=device, threads=threads, formats=())
    frames, seconds = 0, 0.0
    for clip in read_realvideo_clips(REALVIDEO_JSON):
        run = runner.run(clip.video_path, cfg)
        run.result.save(folder / clip.name / "result.json")
        frames += run.frames
        seconds += run.wall_s
        print(f"{clip.name}: {run.frames} frames, {len(run.result.articulations)} articulation(s), "
              f"{run.wall_s:.1f} s{' (detections replayed)' if run.cached else ''}", file=sys.stderr, flush=True)
    return [ModelScores(model=f"{model} + run, {score} score", photos=photos,
                        video=evaluate_paths(folder, REALVIDEO_JSON, EvalConfig(protocol="strict", score=score)),
                        seconds_per_image=seconds / max(frames, 1)) for score in ("raw", "video")]


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.1f}"


def format_markdown(scores: list[ModelScores]) -> str:
    """The two markdown tables: headline metrics per model, matched parts per video per model."""
    lines = ["| model | rotation AP50 | rotation +axis | translation AP50 | translation +axis | AUROC | "
             "DoorDetect part AP50 | s/image |", "|---|---|---|---|---|---|---|---|"]
    for s in scores:
        ap = s.video.ap.ap
        lines.append(f"| {s.model} | {_pct(ap['rotation']['bbox'])} | {_pct(ap['rotation']['bbox+axis'])} | "
                     f"{_pct(ap['translation']['bbox'])} | {_pct(ap['translation']['bbox+axis'])} | "
                     f"{_pct(s.video.recognition.auroc)} | {_pct(s.photos.ap.part_ap)} | {s.seconds_per_image:.2f} |")
    clips = list(scores[0].video.per_clip)
    lines += ["", "| model | " + " | ".join(clips) + " |", "|---|" + "---|" * len(clips)]
    for s in scores:
        cells = [f"{m.bbox}/{m.parts} (any {m.any_type}, axis {m.axis})" for m in (s.video.per_clip[c] for c in clips)]
        lines.append(f"| {s.model} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", action="append", default=None,
                        help=f"shipped model name or weights path (repeatable; default {DEFAULT_MODEL})")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default=None, help="keep the result.json files here (default: a temporary folder)")
    parser.add_argument("--motion", action="store_true",
                        help="also run arti3d run (analyze, defaults) on each whole video and score its result.json "
                             "by the raw and by the video score (arti3d eval --score raw|video)")
    parser.add_argument("--cache", type=Path, default=None,
                        help="with --motion: detection cache folder (recorded, then replayed; benchmarks/"
                             "detection_cache.py)")
    args = parser.parse_args()
    if not (REALVIDEO_JSON.is_file() and (DOORDETECT / "dev.txt").is_file()):
        print(f"{SHARED}: realvideo_dev.json or doordetect/dev.txt is absent; nothing to benchmark")
        return 0
    torch.set_num_threads(args.threads)
    models = args.model or [DEFAULT_MODEL]
    with tempfile.TemporaryDirectory(prefix="arti3d-bench-real-") as tmp:
        out_root = Path(args.out) if args.out else Path(tmp)
        scores = []
        for m in models:
            scores.append(score_model(m, out_root, args.device))
            if args.motion:
                cache = DetectionCache(args.cache) if args.cache is not None else None
                scores += score_runs(m, out_root, args.device, args.threads, scores[-1].photos, cache)
    n_clips = len(scores[0].video.per_clip)
    print(f"realvideo_dev.json: {scores[0].video.coverage.frames} frames of {n_clips} videos "
          f"({scores[0].video.recognition.positives} positive, {scores[0].video.recognition.negatives} negative); "
          f"DoorDetect dev: {scores[0].photos.coverage.frames} photos, {scores[0].photos.ap.part_npos} part boxes; "
          f"{args.threads} thread(s), {args.device}\n")
    print(format_markdown(scores), end="")
    print("\n(per video: annotated parts matched by a same-type detection, box IoU > 0.5; in brackets: matched "
          "by a detection of either type, and matched at bbox+axis)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
