"""Video-level benchmark of issue 12: ``arti3d.pipeline.analyze`` (default settings) on the 8 shared real videos,
scored against ``../shared/data/realvideo_dev.json``; ``--synthetic``: the synthetic held-out check instead.

    .venv/bin/python benchmarks/bench_video_real.py [--model NAME|PATH] [--stride 1] [--videos NAME ...]
        [--threads 1] [--method M] [--cache DIR [--refresh]] [--out DIR [--debug-logs]]
        [--mirror DIR [--mirrored-detections]] [--synthetic [--synthetic-dir DIR]]

Real dev set, per video (scoring: :mod:`arti3d.eval.realvideo_video`, whose docstring states every rule):

* the most confident articulation's type against the annotated ``type``;
* the best moving-window temporal IoU (inclusive frame ranges) of a right-type articulation with the annotated
  ``motion_window``; found when >= 0.5;
* that articulation's re-projected 2D axis at the positive annotated frames: rotation EA-score >= 0.5 on
  border-to-border lines at 640x480; translation: the line within 20 deg of the annotated direction, compared
  sign-free (result lines are undirected segments); a frame without a line is a miss;
* the negative annotated frames (less those inside ``unannotated_motion``) that lie inside any articulation's
  ``moving_frames`` (target: none);
* wall time, the stage times (``arti3d.pipeline.StageTimes``) and seconds per 90 analysed frames.

Totals are printed against the issue's targets (right type 8/8, window IoU >= 0.5 on 8/8, rotation EA hits
>= 60 %, translation direction hits >= 60 %, no articulation over negatives, <= 45 s per 90 frames).

``--synthetic``: the 6 clips of ``arti3d synth --seed 90210 --clips 6 --no-frames`` (generated once into
``--synthetic-dir``, default ``CACHE/synth-90210-6`` or a temporary folder), each analysed and scored by the
evaluator behind ``arti3d eval --gt DATASET`` (``arti3d.eval.evaluate_paths``): type accuracy, 3D axis
direction error, hinge position error, angle RMSE, translation direction error, negative clips with an
articulation; once with the default ``ArticulationConfig``, once with ``motion_model="linear"`` (the paper's
single-line fit), both with the default camera as ``arti3d run`` assumes it, and once more with the default fit
given each clip's own camera (its ground truth's intrinsics, as ``arti3d run --intrinsics``): the generator draws
each clip's focal length and principal point, and a wrong focal length scales every recovered depth.

``--cache DIR`` records the raw detector outputs and person masks per (model file, video, stride) and replays
them on the next run (``benchmarks/detection_cache.py``), so that only decoding and the stages after detection
run again; the times the real detector and segmenter took are kept in the cache, and "s / 90 f" adds them back
(it is "n/a" for entries converted from elsewhere, which carry no times). ``--refresh`` rebuilds the entries.
``--out DIR`` writes every number to ``DIR/bench_video_real.json`` (or ``bench_video_synthetic.json``) and each
result.json under ``DIR/results/``; each articulation listed there carries its source, its ``window_iou`` (how
well it explains its own masks over its moving window) and its hinge stillness. ``--debug-logs`` (with ``--out``)
also writes each run's ``arti3d`` debug log to ``DIR/logs/VIDEO.log`` (synthetic: ``DIR/logs/FIT/CLIP.log``):
every flow candidate with its scores, every stroke check, contradiction and merge, so that why a video came out as
it did can be read without rerunning it. ``--mirror DIR`` scores the left-right mirrored copy of the set instead
(``benchmarks/mirrored_set.py``: built once in DIR, lossless): as physical as the originals, and not the footage
the defaults were measured on; with ``--mirrored-detections`` the originals' cached detections and person masks
are replayed mirrored (``detection_cache.mirrored_entry``), so that only the stages after the detector can differ
from the originals' answers mirrored. Exits 0 without doing anything when ../shared/data is absent.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from arti3d.articulate import ArticulationConfig  # noqa: E402
from arti3d.articulate.video import window_iou  # noqa: E402
from arti3d.detect import DEFAULT_MODEL  # noqa: E402
from arti3d.detect.detector import resolve_weights  # noqa: E402
from arti3d.eval import evaluate_paths  # noqa: E402
from arti3d.eval.realvideo import RealVideoClip, read_realvideo_clips  # noqa: E402
from arti3d.eval.realvideo_video import VideoScore, score_video, summarize_video_scores  # noqa: E402
from arti3d.pipeline import PRECISIONS, RunConfig, StageTimes, analyze, load_detector  # noqa: E402
from arti3d.results import VideoResult  # noqa: E402
from detection_cache import DetectionCache, Recorder, Replay, mirrored_entry  # noqa: E402
from mirrored_set import mirrored_set  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
REALVIDEO_JSON = SHARED / "realvideo_dev.json"
SYNTH_SEED = 90210
SYNTH_CLIPS = 6
#: The issue's targets on the real dev set.
TARGET_AXIS_FRACTION = 0.6
TARGET_S_PER_90 = 45.0


# --------------------------------------------------------------------------------------------- running
@dataclasses.dataclass
class Run:
    """One analysed video: the result and how long it took."""

    result: VideoResult
    times: StageTimes
    wall_s: float
    cached: bool
    recorded_detect_s: float | None
    recorded_person_s: float | None
    recorded_frames: int | None

    @property
    def frames(self) -> int:
        return len(self.result.video.frame_indices)

    @property
    def end_to_end_s(self) -> float | None:
        """Wall time with the real detector and segmenter: measured, or the replayed stages' recorded seconds
        (per frame, times the frames analysed now) in place of the replay's own."""
        if not self.cached:
            return self.wall_s
        if self.recorded_detect_s is None or not self.recorded_frames:
            return None
        recorded = self.recorded_detect_s + (self.recorded_person_s or 0.0)
        replayed = self.times.detect_s + self.times.person_s
        # the frames detected again mirrored (flip rescue) cost what a recorded frame's detection did
        flipped = self.recorded_detect_s / self.recorded_frames * self.times.flip_frames
        return self.wall_s - replayed + recorded / self.recorded_frames * self.frames + flipped

    def to_dict(self) -> dict[str, Any]:
        e2e = self.end_to_end_s
        return {"frames": self.frames, "wall_s": self.wall_s, "stages_s": self.times.as_dict(),
                "detections_from_cache": self.cached, "recorded_detect_s": self.recorded_detect_s,
                "recorded_person_s": self.recorded_person_s, "recorded_frames": self.recorded_frames,
                "end_to_end_s": e2e, "s_per_90_frames": None if e2e is None else e2e / self.frames * 90}


class Runner:
    """Runs ``analyze`` with the real detector (loaded once) or replays the cache."""

    def __init__(self, model: str, cache: DetectionCache | None, refresh: bool,
                 mirrored_from: dict[str, Path] | None = None, flip_cache: DetectionCache | None = None,
                 flip_videos: Path | None = None) -> None:
        self.model = model
        #: the cache of the other orientation's videos (``flip_videos``/<same name>), replayed for the flip rescue
        self.flip_cache, self.flip_videos = flip_cache, flip_videos
        self.model_file = resolve_weights(model)
        self.cache = cache
        self.refresh = refresh
        #: video stem -> the video whose cached detections are replayed mirrored instead (``--mirrored-detections``)
        self.mirrored_from = mirrored_from
        self._detectors: dict[tuple[str, str], Any] = {}

    def _loaded(self, cfg: RunConfig) -> Any:
        """The real detector for ``cfg``'s device and precision (loaded once each)."""
        key = (cfg.device, cfg.precision)
        if key not in self._detectors:
            self._detectors[key] = load_detector(self.model, cfg.device, cfg.precision)
        return self._detectors[key]

    def _person_segmenter(self) -> Any:
        try:
            from arti3d.occluders import PersonSegmenter

            return PersonSegmenter()
        except ImportError as exc:
            print(f"person masks skipped: {exc}", file=sys.stderr)
            return None

    def _flip_detector(self, video: Path, cfg: RunConfig, bf16: bool, found_original: Any) -> Any:
        """What the flip rescue runs on the mirrored frames of a replayed run: the cached detections of the mirrored
        video (``--flip-cache``/``--flip-videos``; with ``--mirrored-detections`` the original's own entry), else the
        real detector live (a replay of ``video``'s own entry would answer for the unmirrored frames)."""
        if self.mirrored_from is not None and found_original is not None:
            return Replay(found_original).detector
        if self.flip_cache is not None and self.flip_videos is not None:
            other = next(iter(sorted(self.flip_videos.glob(video.stem + ".*"))), None)
            entry = None if other is None else self.flip_cache.find(self.model_file, other, cfg.stride,
                                                                     cfg.intrinsics, bf16)
            if entry is not None:
                return Replay(entry).detector
        return self._loaded(cfg)

    def run(self, video: Path, cfg: RunConfig) -> Run:
        times = StageTimes()
        found = None
        bf16 = self._loaded(cfg).uses_bf16  # the detections depend on the precision: part of the cache key
        if self.mirrored_from is not None:  # the original's detections, mirrored
            source = self.mirrored_from[video.stem]
            found = None if self.cache is None else self.cache.find(self.model_file, source, cfg.stride,
                                                                     cfg.intrinsics, bf16)
            if found is None:
                raise SystemExit(f"--mirrored-detections: no cached detections of {source}; run the originals "
                                 "with this --cache first")
            entry = mirrored_entry(found)
        else:
            entry = None if self.cache is None or self.refresh else self.cache.find(
                self.model_file, video, cfg.stride, cfg.intrinsics, bf16)
        if entry is not None:
            replay = Replay(entry)
            run_cfg = cfg if entry.occluders is not None else dataclasses.replace(cfg, person_mask=False)
            t = time.perf_counter()
            result = analyze(video, None, run_cfg, progress=False, detector=replay.detector,  # type: ignore[arg-type]
                             segmenter=replay.segmenter, times=times,
                             flip_detector=self._flip_detector(video, cfg, bf16, found_original=found))
            wall = time.perf_counter() - t
            meta = entry.meta
            return Run(result=result, times=times, wall_s=wall, cached=True, recorded_detect_s=meta.get("detect_s"),
                       recorded_person_s=meta.get("person_s"), recorded_frames=meta.get("frames"))
        detector = self._loaded(cfg)
        segmenter = self._person_segmenter() if cfg.person_mask else None
        recorder = Recorder(detector, segmenter) if self.cache is not None else None
        t = time.perf_counter()
        try:
            result = analyze(video, None, cfg if segmenter is not None else dataclasses.replace(cfg, person_mask=False),
                             progress=False, times=times,
                             detector=recorder.detector if recorder else detector,  # type: ignore[arg-type]
                             segmenter=recorder.segmenter if recorder else segmenter,
                             flip_detector=detector)  # never the recorder: a flipped frame is not the frame
        finally:
            if segmenter is not None:
                segmenter.close()
        wall = time.perf_counter() - t
        if self.cache is not None and recorder is not None:
            self.cache.store(self.model_file, video, cfg.stride, recorder, cfg.intrinsics, bf16)
        return Run(result=result, times=times, wall_s=wall, cached=False, recorded_detect_s=None,
                   recorded_person_s=None, recorded_frames=None)


@contextlib.contextmanager
def debug_log(path: Path | None) -> Iterator[None]:
    """While inside, the library's ``arti3d`` debug log goes to ``path`` (written anew; nothing when None): every
    candidate, score and decision of one run, for reading why a video came out as it did."""
    if path is None:
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    logger = logging.getLogger("arti3d")
    handler = logging.FileHandler(path, mode="w", encoding="utf-8")
    handler.setLevel(logging.DEBUG)
    handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        handler.close()


def _log_path(args: argparse.Namespace, out: Path | None, *parts: str) -> Path | None:
    """Where ``--debug-logs`` puts one run's log: ``OUT/logs/PARTS.log``; None without the flag."""
    if not args.debug_logs or out is None:
        return None
    return out.joinpath("logs", *parts[:-1], f"{parts[-1]}.log")


def run_config(args: argparse.Namespace, **overrides: Any) -> RunConfig:
    """The default RunConfig with the benchmark's flags (``method`` only when given and known to RunConfig)."""
    kwargs: dict[str, Any] = {"model": args.model, "stride": args.stride, "threads": args.threads, "formats": (),
                              "precision": args.precision}
    if args.method is not None:
        kwargs["method"] = args.method
    return RunConfig(**kwargs, **overrides)


# --------------------------------------------------------------------------------------------- real videos
def _fmt_s(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f}"


def _range(window: tuple[int, int] | None) -> str:
    return "-" if window is None else f"{window[0]}-{window[1]}"


def real_table(clips: list[RealVideoClip], scores: list[VideoScore], runs: list[Run]) -> list[str]:
    lines = ["| video | annotated | top articulation | arts | moving (found / annotated) | window IoU | axis hits "
             "| box hits (model / detector) | negatives in motion | frames | wall s | s / 90 f |",
             "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for clip, s, r in zip(clips, scores, runs, strict=True):
        top = "none" if s.top_kind is None else f"{s.top_kind} ({s.top_confidence:.2f})"
        ok = "" if s.type_ok else " ✗"
        e2e = r.end_to_end_s
        lines.append(
            f"| {clip.name} | {clip.kind} | {top}{ok} | {s.articulations} | {_range(s.scored_moving_frames)} / "
            f"{_range(clip.motion_window)} | {s.window_iou:.2f}{'' if s.window_ok else ' ✗'} | "
            f"{s.axis_hits}/{len(s.axis_frames)} | {s.box_hits} / {s.detection_box_hits} of {len(s.box_frames)} | "
            f"{len(s.negatives_covered)}/{len(s.negative_frames)} | "
            f"{r.frames} | {r.wall_s:.1f} | {_fmt_s(None if e2e is None else e2e / r.frames * 90)} |")
    return lines


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def real_totals(summary: dict[str, Any], runs: list[Run]) -> list[str]:
    n = summary["videos"]
    rot, tra = summary["axis"]["rotation"], summary["axis"]["translation"]
    per90 = [r.end_to_end_s / r.frames * 90 for r in runs if r.end_to_end_s is not None]

    def frac(a: dict[str, Any]) -> str:
        if a["fraction"] is None:
            return "n/a (no such video)"
        return (f"{a['hits']}/{a['frames']} = {a['fraction']:.0%} (target >= {TARGET_AXIS_FRACTION:.0%}): "
                f"{_met(a['fraction'] >= TARGET_AXIS_FRACTION)}")

    return [
        f"right type (most confident articulation): {summary['type_ok']}/{n} (target {n}/{n}): "
        f"{_met(summary['type_ok'] == n)}",
        f"right-type articulation with moving-window IoU >= 0.5: {summary['window_ok']}/{n} (target {n}/{n}): "
        f"{_met(summary['window_ok'] == n)}; mean IoU {summary['window_iou_mean']:.2f}",
        f"rotation axis EA >= 0.5 at annotated frames: {frac(rot)}",
        f"translation direction within 20 deg at annotated frames: {frac(tra)}",
        f"part box IoU >= 0.5 at annotated frames (no target; the scored articulation): its model's box "
        f"{summary['boxes']['hits']}/{summary['boxes']['frames']}, its track's detection box "
        f"{summary['boxes']['detection_hits']}/{summary['boxes']['frames']}",
        f"negative frames inside an articulation's moving window: {summary['negatives_covered']}/"
        f"{summary['negatives']} (target 0): {_met(summary['negatives_covered'] == 0)}",
        "seconds per 90 frames end to end: " + (
            f"median {statistics.median(per90):.1f}, max {max(per90):.1f} (target <= {TARGET_S_PER_90:g}): "
            f"{_met(max(per90) <= TARGET_S_PER_90)}" if per90 else "n/a (detections replayed without their times)"),
    ]


def stage_table(names: list[str], runs: list[Run]) -> list[str]:
    keys = list(StageTimes().as_dict())
    lines = ["| video | " + " | ".join(k[:-2] for k in keys) + " | detect (recorded) | person (recorded) | wall |",
             "|---|" + "---:|" * (len(keys) + 3)]
    for name, r in zip(names, runs, strict=True):
        st = r.times.as_dict()
        lines.append(f"| {name} | " + " | ".join(f"{st[k]:.1f}" for k in keys)
                     + f" | {_fmt_s(r.recorded_detect_s)} | {_fmt_s(r.recorded_person_s)} | {r.wall_s:.1f} |")
    return lines


def bench_real(args: argparse.Namespace, runner: Runner, out: Path | None) -> dict[str, Any]:
    clips = read_realvideo_clips(args.annotations)
    if args.videos:
        unknown = sorted(set(args.videos) - {c.name for c in clips})
        if unknown:
            raise SystemExit(f"--videos: unknown {unknown}; known: {[c.name for c in clips]}")
        clips = [c for c in clips if c.name in args.videos]
    cfg = run_config(args)
    scores, runs = [], []
    for clip in clips:
        with debug_log(_log_path(args, out, clip.name)):
            run = runner.run(clip.video_path, cfg)
        score = score_video(clip, run.result)
        scores.append(score)
        runs.append(run)
        print(f"{clip.name}: {score.articulations} articulation(s), top {score.top_kind}, window IoU "
              f"{score.window_iou:.2f}, axis {score.axis_hits}/{len(score.axis_frames)}, {run.wall_s:.1f} s"
              f"{' (detections replayed)' if run.cached else ''}", file=sys.stderr, flush=True)
        if out is not None:
            run.result.save(out / "results" / clip.name / "result.json")
    summary = summarize_video_scores(scores)
    print(f"\nVideo-level results on the real dev set: {len(clips)} videos, model {args.model}, stride "
          f"{args.stride}, threads {args.threads}{'' if args.method is None else f', method {args.method}'}, "
          f"load average {os.getloadavg()[0]:.1f}\n")
    print("\n".join(real_table(clips, scores, runs)))
    print()
    print("\n".join(f"- {line}" for line in real_totals(summary, runs)))
    print("\nStage times (s):\n")
    print("\n".join(stage_table([c.name for c in clips], runs)))
    return {
        "videos": [{**s.to_dict(), "motion_window": list(c.motion_window), "timing": r.to_dict(),
                    "articulation_list": _articulations(r.result)}
                   for c, s, r in zip(clips, scores, runs, strict=True)],
        "summary": summary,
        "targets": {"type_ok": len(clips), "window_ok": len(clips), "axis_fraction_min": TARGET_AXIS_FRACTION,
                    "negatives_covered": 0, "s_per_90_frames_max": TARGET_S_PER_90},
    }


def _articulations(result: VideoResult) -> list[dict[str, Any]]:
    return [{"track_id": a.track_id, "kind": a.kind, "source": a.source, "frames": [a.frames[0], a.frames[-1]],
             "moving_frames": None if a.moving_frames is None else list(a.moving_frames),
             "confidence": a.confidence, "window_iou": window_iou(a), "hinge_stillness": a.fit.hinge_stillness,
             "axis_direction": list(map(float, a.axis.direction)),
             "range": [min(a.values_deg_or_m), max(a.values_deg_or_m)]} for a in result.articulations]


# --------------------------------------------------------------------------------------------- synthetic
def synthetic_clips(folder: Path) -> list[Path]:
    """The clip folders of the held-out set, generated into ``folder`` unless already there."""
    clips = sorted(p.parent for p in folder.glob("clips/*/gt.json") if (p.parent / "clip.mp4").is_file())
    if len(clips) < SYNTH_CLIPS:
        from arti3d.synth import SynthConfig, generate_dataset

        print(f"generating {SYNTH_CLIPS} synthetic clips (seed {SYNTH_SEED}) into {folder}", file=sys.stderr)
        generate_dataset(SynthConfig(write_frames=False), folder, SYNTH_CLIPS, SYNTH_SEED, progress=False)
        clips = sorted(p.parent for p in folder.glob("clips/*/gt.json"))
    return clips


def _median(stats: Any) -> float | None:
    return None if not isinstance(stats, dict) else stats.get("median")


def synthetic_summary(metrics: dict[str, Any]) -> dict[str, Any]:
    s = metrics["summary"]
    rot, tra = s["rotation"], s["translation"]
    directions = [e["axis_direction_deg"] for e in metrics["per_articulation"] if e["axis_direction_deg"] is not None]
    windows = [e["moving_iou"] for e in metrics["per_articulation"] if e.get("moving_iou") is not None]
    return {
        "type_accuracy": s["type_accuracy"], "gt_articulations": s["n_gt"], "matched": s["n_matched"],
        "axis_direction_deg_median": statistics.median(directions) if directions else None,
        "rotation_axis_direction_deg_median": _median(rot["axis_direction_deg"]),
        "axis_position_m_median": _median(rot["axis_position_m"]),
        "angle_rmse_deg_median": _median(rot["angle_rmse_deg"]),
        "angle_rmse_deg_mean": rot["angle_rmse_deg"]["mean"],
        "translation_direction_deg_median": _median(tra["axis_direction_deg"]),
        "displacement_rmse_m_median": _median(tra["displacement_rmse_m"]),
        "negative_clips": s["negative_clips"],
        "negative_clips_with_articulation": s["negative_clips_with_articulation"],
        "false_articulations": s["false_articulations"],
        "moving_iou_median": statistics.median(windows) if windows else None,
    }


def _num(value: float | None, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def _clip_intrinsics(clip: Path) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of a generated clip's camera, from its ground truth."""
    camera = json.loads((clip / "gt.json").read_text())["camera"]
    return float(camera["fx"]), float(camera["fy"]), float(camera["cx"]), float(camera["cy"])


def bench_synthetic(args: argparse.Namespace, runner: Runner, out: Path | None) -> dict[str, Any]:
    folder = args.synthetic_dir or (runner.cache.root / f"synth-{SYNTH_SEED}-{SYNTH_CLIPS}" if runner.cache else None)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(folder) if folder is not None else Path(tmp) / "synth"
        clips = synthetic_clips(data)
        pred_root = out / "results" if out is not None else Path(tmp) / "pred"
        default = ArticulationConfig()
        # (label, fit, given the clip's own camera): the default camera is what `arti3d run` assumes of a video;
        # the generator draws each clip's focal length (0.8-1.25x the default) and principal point, so the row
        # with the clip's own intrinsics (as `arti3d run --intrinsics` passes a calibrated camera, and as the
        # demo does) measures the method apart from the focal guess, which scales every depth
        variants: list[tuple[str, ArticulationConfig, bool]] = [
            (f"{default.motion_model} (default)", default, False),
            ("linear (paper)", dataclasses.replace(default, motion_model="linear"), False),
            (f"{default.motion_model}, the clip's own camera", default, True)]
        rows: dict[str, Any] = {}
        for label, art_cfg, own_camera in variants:
            pred = pred_root / (art_cfg.motion_model + ("-own-camera" if own_camera else ""))
            runs = {}
            for clip in clips:
                cfg = run_config(args, articulation=art_cfg, intrinsics=_clip_intrinsics(clip) if own_camera else None)
                with debug_log(_log_path(args, out, pred.name, clip.name)):
                    run = runner.run(clip / "clip.mp4", cfg)
                run.result.save(pred / clip.name / "result.json")
                runs[clip.name] = run
                print(f"{label} {clip.name}: {len(run.result.articulations)} articulation(s), {run.wall_s:.1f} s",
                      file=sys.stderr, flush=True)
            report = evaluate_paths(pred, data)
            metrics = report.metrics3d.to_dict() if report.metrics3d is not None else None
            rows[label] = {"summary": None if metrics is None else synthetic_summary(metrics), "metrics3d": metrics,
                           "timing": {c: r.to_dict() for c, r in runs.items()}}
    print(f"\nSynthetic held-out check: {len(clips)} clips of seed {SYNTH_SEED} (arti3d synth), model {args.model}, "
          f"scored by arti3d.eval.evaluate_paths\n")
    print("| fit | type acc. | axis dir. median deg (rot / tra) | hinge pos. median m | angle RMSE median / mean deg "
          "| displacement RMSE median m | moving-window IoU median | negatives with articulation | false articulations "
          "| s / 90 f median |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for label, row in rows.items():
        s = row["summary"]
        if s is None:
            print(f"| {label} | no 3D ground truth | | | | | | | | |")
            continue
        per90 = [t["s_per_90_frames"] for t in row["timing"].values() if t["s_per_90_frames"] is not None]
        print(f"| {label} | {_num(s['type_accuracy'], '.0%')} of {s['gt_articulations']} | "
              f"{_num(s['axis_direction_deg_median'], '.1f')} "
              f"({_num(s['rotation_axis_direction_deg_median'], '.1f')} / "
              f"{_num(s['translation_direction_deg_median'], '.1f')}) | {_num(s['axis_position_m_median'], '.3f')} | "
              f"{_num(s['angle_rmse_deg_median'], '.1f')} / {_num(s['angle_rmse_deg_mean'], '.1f')} | "
              f"{_num(s['displacement_rmse_m_median'], '.3f')} | {_num(s['moving_iou_median'], '.2f')} | "
              f"{s['negative_clips_with_articulation']}/"
              f"{s['negative_clips']} | {s['false_articulations']} | "
              f"{_num(statistics.median(per90) if per90 else None, '.1f')} |")
    print("\ntargets: median 3D axis error <= 5 deg, angle RMSE <= 5 deg, type accuracy >= 95 %")
    return {"clips": [c.name for c in clips], "seed": SYNTH_SEED, "dataset": str(data), "fits": rows}


# --------------------------------------------------------------------------------------------- main
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--model", default=DEFAULT_MODEL, help="shipped model name or weights file")
    parser.add_argument("--stride", type=int, default=1, help="analyse every k-th frame")
    parser.add_argument("--videos", nargs="+", default=None, help="only these clips (names = file stems)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads while detecting")
    parser.add_argument("--method", default=None, help="RunConfig.method, passed only when given (needs the field)")
    parser.add_argument("--precision", choices=PRECISIONS, default="auto",
                        help="RunConfig.precision: auto = bf16 where the CPU runs it natively (the default), fp32")
    parser.add_argument("--cache", type=Path, default=None, help="detection cache folder (recorded, then replayed)")
    parser.add_argument("--refresh", action="store_true", help="re-run the detector and rewrite the cache entries")
    parser.add_argument("--out", type=Path, default=None, help="folder for the JSON of every number and result.json")
    parser.add_argument("--debug-logs", action="store_true",
                        help="with --out: each run's arti3d debug log in OUT/logs/ (every candidate and decision)")
    parser.add_argument("--annotations", type=Path, default=REALVIDEO_JSON, help="realvideo annotation JSON")
    parser.add_argument("--mirror", type=Path, default=None,
                        help="score the left-right mirrored copy of the set (videos and annotations; built once here)")
    parser.add_argument("--mirrored-detections", action="store_true",
                        help="with --mirror and --cache: replay the originals' cached detections and person masks "
                             "mirrored (are the later stages mirror-equivariant?)")
    parser.add_argument("--flip-cache", type=Path, default=None,
                        help="with --cache: the detection cache of the mirrored videos, replayed where the flip rescue "
                             "(RunConfig.flip_rescue) detects frames again mirrored (else the real detector runs live)")
    parser.add_argument("--flip-videos", type=Path, default=None,
                        help="the folder of those mirrored videos (same file stems: MDIR/video for the originals, "
                             "the shared videos for a --mirror run)")
    parser.add_argument("--synthetic", action="store_true", help="run the synthetic held-out check instead")
    parser.add_argument("--synthetic-dir", type=Path, default=None,
                        help="where the synthetic clips are (generated there once; default CACHE/synth-90210-6)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.method is not None and "method" not in {f.name for f in dataclasses.fields(RunConfig)}:
        parser.error("--method: this RunConfig has no 'method' field yet")
    if args.debug_logs and args.out is None:
        parser.error("--debug-logs needs --out (the logs go to OUT/logs/)")
    if not args.synthetic and not args.annotations.is_file():
        print(f"{args.annotations} is absent; nothing to benchmark")
        return 0
    if args.mirror is not None and args.synthetic:
        parser.error("--mirror mirrors the real dev set; not with --synthetic")
    if args.mirrored_detections and (args.mirror is None or args.cache is None):
        parser.error("--mirrored-detections needs --mirror DIR and --cache DIR")
    mirrored_from = None
    if args.mirror is not None:
        if args.mirrored_detections:
            mirrored_from = {c.name: c.video_path for c in read_realvideo_clips(args.annotations)}
        args.annotations = mirrored_set(args.annotations, args.mirror)
    if (args.flip_cache is None) != (args.flip_videos is None):
        parser.error("--flip-cache and --flip-videos go together")
    runner = Runner(args.model, DetectionCache(args.cache) if args.cache is not None else None, args.refresh,
                    mirrored_from, DetectionCache(args.flip_cache) if args.flip_cache is not None else None,
                    args.flip_videos)
    out: Path | None = args.out
    report: dict[str, Any] = {"command": " ".join([Path(sys.argv[0]).name, *(argv or sys.argv[1:])]),
                              "model": args.model, "model_file": str(runner.model_file), "stride": args.stride,
                              "threads": args.threads, "method": args.method, "load_average": os.getloadavg()[0]}
    bench: Callable[[argparse.Namespace, Runner, Path | None], dict[str, Any]] = (
        bench_synthetic if args.synthetic else bench_real)
    report.update(bench(args, runner, out))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        name = "bench_video_synthetic.json" if args.synthetic else "bench_video_real.json"
        (out / name).write_text(json.dumps(report, indent=1, default=str) + "\n", encoding="utf-8")
        print(f"\nwrote {out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
