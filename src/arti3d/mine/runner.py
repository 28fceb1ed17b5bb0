"""The mining run: videos -> shots -> hand filter -> clips (-> optional category filter) -> files + manifest.

One video is one task. Tasks run in parallel processes by default, or on a dask distributed cluster when a
scheduler address is given (the workers must see the output folder). Each task writes its clips itself
(atomically) and returns its manifest records; only the coordinating process appends them to
``OUTDIR/manifest.jsonl``. A video that fails (cannot be decoded, or anything else goes wrong) is recorded with
its error and the run goes on. Rerunning skips the videos whose manifest entry is complete.

Per video, two decoding passes: (1) strided frames at the analysis size for shots and hands (``ShotConfig``),
(2) every frame of the kept shots at the clip size, resampled to 30 fps (``ClipConfig``).
Frames, times and units follow ``arti3d.io.video``.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import multiprocessing
import os
import re
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import CancelledError, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from tqdm import tqdm

from arti3d.errors import InputError
from arti3d.io.video import open_video
from arti3d.io.worker_pool import dask_results, worker_pool
from arti3d.mine.category import CategoryConfig, CategoryScorer, category_decision, detector_scorer
from arti3d.mine.clips import ClipAssembler, ClipConfig, ClipFrames, ClipPlan, plan_clips, write_clip
from arti3d.mine.hands import HandConfig, HandCounter, HandSampler, MediapipeHands, shot_hand_decision
from arti3d.mine.manifest import Manifest
from arti3d.mine.shots import Shot, ShotConfig, ShotDetector
from arti3d.occluders import import_mediapipe_solutions

__all__ = ["MineConfig", "MiningSummary", "VideoSummary", "assign_video_ids", "mine_video", "run_mining"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True)
class MineConfig:
    """Everything a mining run needs.

    Attributes:
        shots: shot detection.
        hands: hand-interaction filter.
        category: optional object-category filter.
        clips: clip cutting and writing.
        source: what counts as a video's source (uploader) for the dataset splits: ``"video"`` (each video is its
            own source) or ``"folder"`` (the name of the folder holding the video).
    """

    shots: ShotConfig = field(default_factory=ShotConfig)
    hands: HandConfig = field(default_factory=HandConfig)
    category: CategoryConfig = field(default_factory=CategoryConfig)
    clips: ClipConfig = field(default_factory=ClipConfig)
    source: Literal["video", "folder"] = "video"

    def __post_init__(self) -> None:
        if self.source not in ("video", "folder"):
            raise ValueError(f"MineConfig.source must be 'video' or 'folder'. Got {self.source!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoSummary:
    """What happened to one video in a run."""

    video_id: str
    path: str
    status: Literal["done", "failed", "skipped"]
    shots_found: int = 0
    shots_kept: int = 0
    clips_written: int = 0
    error: str | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class MiningSummary:
    """The per-video summaries of a run, in input order."""

    outdir: str
    videos: tuple[VideoSummary, ...]

    @property
    def failed(self) -> tuple[VideoSummary, ...]:
        """The videos that failed."""
        return tuple(v for v in self.videos if v.status == "failed")


def _safe_id(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-") or "video"


def _stem_id(path: Path) -> str:
    return _safe_id(path.name if path.is_dir() else path.stem)


def _path_key(path: str | os.PathLike[str]) -> str:
    return str(Path(path).resolve())


def assign_video_ids(paths: Sequence[Path], taken: Mapping[str, str] | None = None,
                     names: Mapping[Path, str] | None = None) -> dict[Path, str]:
    """A unique, filesystem-safe id per input: its stem, plus a short hash of its path when stems collide.

    ``taken`` maps ids already used in the output folder to the resolved path of their video: a video found
    there keeps its id, and a stem used there by another video gets the hash too, so that a different video
    of the same file name is never taken for one already mined. ``names`` gives some paths another name than
    their stem (e.g. a mined clip's id for ``clips/<id>/clip.mp4``); it is made filesystem-safe the same way.
    """
    known = dict(taken or {})
    known_ids = {path: vid for vid, path in known.items()}
    given = dict(names or {})
    stems = {p: _safe_id(given[p]) if p in given else _stem_id(p) for p in paths}
    counts: dict[str, int] = {}
    for stem in stems.values():
        counts[stem] = counts.get(stem, 0) + 1
    out = {}
    for p, stem in stems.items():
        key = _path_key(p)
        if key in known_ids:
            out[p] = known_ids[key]
            continue
        digest = hashlib.sha1(key.encode("utf-8")).hexdigest()[:8]
        clash = counts[stem] > 1 or (stem in known and known[stem] != key)
        out[p] = f"{stem}-{digest}" if clash else stem
    return out


def _unique_paths(videos: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """The inputs in order, each video once (the same file named twice, or by two spellings, is mined once)."""
    seen: set[str] = set()
    paths = []
    for v in videos:
        key = _path_key(v)
        if key in seen:
            _log.warning("%s is given more than once; it is mined once", v)
            continue
        seen.add(key)
        paths.append(Path(v))
    return paths


def _manifest_paths(done: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """video id -> resolved path of its video, for the completed videos of a manifest."""
    return {vid: str(r.get("resolved_path") or _path_key(str(r.get("path", "")))) for vid, r in done.items()}


def _prepare_outdir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: output path exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the output folder ({exc.strerror or exc})") from None


@functools.lru_cache(maxsize=2)
def _cached_scorer(model: str, device: str) -> CategoryScorer:
    return detector_scorer(model, device)


def _analyse(path: Path, config: MineConfig, hand_counter: HandCounter | None) -> tuple[Any, list[Shot], Any]:
    """Pass 1: shots and hand samples from strided, downscaled frames."""
    reader = open_video(path, stride=config.shots.stride, max_side_px=config.shots.max_side_px)
    detector = ShotDetector(config.shots)
    owned = None
    if config.hands.enabled and hand_counter is None:
        owned = hand_counter = MediapipeHands(config.hands)
    sampler = HandSampler(hand_counter, config.hands.interval_s) if hand_counter is not None else None
    try:
        for frame in reader:
            detector.update(frame.index, frame.time_s, frame.rgb)
            if sampler is not None:
                sampler.update(frame.index, frame.time_s, frame.rgb)
    finally:
        if owned is not None:
            owned.close()
    return reader.info, detector.finish(), (sampler.samples if sampler is not None else [])


def _shot_records(video_id: str, shots: Sequence[Shot], samples: Sequence[Any], config: MineConfig,
                  fps: float) -> tuple[list[dict[str, Any]], list[ClipPlan]]:
    records, plans = [], []
    for shot in shots:
        shot_plans = plan_clips(video_id, shot, config.clips, fps)
        if not shot.usable:
            keep, reason = False, f"shorter than {config.shots.min_shot_s:g} s ({shot.duration_s:.2f} s)"
        elif not shot_plans:
            keep, reason = False, f"shorter than one {config.clips.clip_s:g} s clip ({shot.duration_s:.2f} s)"
        else:
            keep, reason = shot_hand_decision(shot, samples, config.hands)
        if keep:
            plans.extend(shot_plans)
        records.append({"type": "shot", "video_id": video_id, **shot.to_dict(),
                        "decision": "kept" if keep else "dropped", "reason": reason,
                        "planned_clips": len(shot_plans) if keep else 0})
    return records, plans


def _clip_record(video_id: str, clip: ClipFrames | ClipPlan, decision: str, reason: str,
                 extra: dict[str, Any] | None = None) -> dict[str, Any]:
    plan = clip.plan if isinstance(clip, ClipFrames) else clip
    record = {"type": "clip", "video_id": video_id, "shot_id": plan.shot.shot_id, "start_s": plan.start_s,
              "decision": decision, "reason": reason}
    if isinstance(clip, ClipFrames):
        record |= {"clip_id": clip.clip_id, "start_frame": clip.source_indices[0],
                   "end_frame": clip.source_indices[-1]}
    return record | (extra or {})


def _cut_clips(path: Path, outdir: Path, video_id: str, plans: Sequence[ClipPlan], config: MineConfig,
               scorer: CategoryScorer | None) -> list[dict[str, Any]]:
    """Pass 2: decode the kept shots at clip size, resample, filter by category, write."""
    if not plans:
        return []
    first = min(p.shot.start_frame for p in plans)
    last = max(p.shot.end_frame for p in plans)
    reader = open_video(path, start=first, end=last + 1, max_side_px=config.clips.max_side_px)
    assembler = ClipAssembler(plans)
    records = []

    def handle(clip: ClipFrames) -> None:
        keyframes = [clip.frames[o] for o in config.clips.keyframe_offsets]
        keep, reason, score = category_decision(keyframes, scorer, config.category.min_score)
        if not keep:
            records.append(_clip_record(video_id, clip, "dropped", reason, {"category_score": score}))
            return
        files = write_clip(outdir, clip, config.clips)
        records.append(_clip_record(video_id, clip, "written", reason, {
            "category_score": score, "width": files.width, "height": files.height, "video": files.video,
            "mosaic": files.mosaic, "keyframes": list(files.keyframes), "meta": files.meta}))

    for frame in reader:
        for clip in assembler.update(frame.index, frame.time_s, frame.rgb):
            handle(clip)
    for clip in assembler.finish():
        handle(clip)
    for plan in assembler.incomplete:
        records.append(_clip_record(video_id, plan, "dropped", "the video ended before the clip's last frame"))
    return records


def mine_video(path: str | os.PathLike[str], outdir: str | os.PathLike[str], config: MineConfig | None = None, *,
               video_id: str | None = None, hand_counter: HandCounter | None = None,
               category_scorer: CategoryScorer | None = None) -> list[dict[str, Any]]:
    """Process one video; returns its manifest records (the last one is the ``video`` record, status ``done``).

    Raises whatever decoding raises (:class:`arti3d.errors.InputError` for a bad video); :func:`run_mining`
    turns that into a ``failed`` record.
    """
    cfg = config or MineConfig()
    src, out = Path(path), Path(outdir)
    vid = video_id or assign_video_ids([src])[src]
    attempt = uuid.uuid4().hex
    started = time.perf_counter()
    if category_scorer is None and cfg.category.model is not None:
        category_scorer = _cached_scorer(cfg.category.model, cfg.category.device)
    info, shots, samples = _analyse(src, cfg, hand_counter)
    analysed_s = time.perf_counter() - started
    records, plans = _shot_records(vid, shots, samples, cfg, info.fps)
    records += _cut_clips(src, out, vid, plans, cfg, category_scorer)
    written = sum(1 for r in records if r["type"] == "clip" and r["decision"] == "written")
    source = src.resolve().parent.name if cfg.source == "folder" else vid
    records.append({"type": "video", "video_id": vid, "status": "done", "path": str(src),
                    "resolved_path": _path_key(src), "source": source,
                    "info": asdict(info), "shots_found": len(shots),
                    "shots_kept": sum(1 for r in records if r["type"] == "shot" and r["decision"] == "kept"),
                    "clips_written": written, "hand_samples": len(samples),
                    "shot_seconds": round(analysed_s, 3), "total_seconds": round(time.perf_counter() - started, 3)})
    for r in records:
        r["attempt"] = attempt
    return records


def _task(path: str, outdir: str, config: MineConfig, video_id: str, hand_counter: HandCounter | None,
          category_scorer: CategoryScorer | None) -> list[dict[str, Any]]:
    """One video, never raising: a failure becomes a ``failed`` record (the run must go on)."""
    try:
        return mine_video(path, outdir, config, video_id=video_id, hand_counter=hand_counter,
                          category_scorer=category_scorer)
    except Exception as exc:  # noqa: BLE001 - the worker boundary: any failure of one video is recorded, not raised
        _log.debug("mining %s failed:\n%s", path, traceback.format_exc())
        return [_failed_record(path, video_id, f"{type(exc).__name__}: {' '.join(str(exc).split())}")]


def _summary(video_id: str, path: str, records: Sequence[dict[str, Any]], skipped: bool = False) -> VideoSummary:
    last = records[-1] if records else {}
    if skipped:
        return VideoSummary(video_id=video_id, path=path, status="skipped", shots_found=last.get("shots_found", 0),
                            shots_kept=last.get("shots_kept", 0), clips_written=last.get("clips_written", 0))
    if last.get("status") != "done":
        return VideoSummary(video_id=video_id, path=path, status="failed", error=str(last.get("error")))
    return VideoSummary(video_id=video_id, path=path, status="done", shots_found=last["shots_found"],
                        shots_kept=last["shots_kept"], clips_written=last["clips_written"])


def _failed_record(path: str, video_id: str, error: str) -> dict[str, Any]:
    return {"type": "video", "video_id": video_id, "status": "failed", "path": path, "error": error,
            "attempt": uuid.uuid4().hex}


def _run_pool(tasks: Sequence[tuple[Any, ...]], workers: int) -> Iterator[list[dict[str, Any]]]:
    """Tasks in worker processes that end with this one (:func:`arti3d.io.worker_pool.worker_pool`); a worker
    that dies (killed, out of memory) fails its video, not the run."""
    context = multiprocessing.get_context("spawn")  # no fork: mediapipe and torch hold threads
    with worker_pool(workers, context) as pool:
        futures = {pool.submit(_task, *t): t for t in tasks}
        for future in as_completed(futures):
            try:
                records = future.result()
            except (BrokenProcessPool, CancelledError) as exc:
                task = futures[future]
                records = [_failed_record(task[0], task[3], f"{type(exc).__name__}: the worker process died "
                                                            "(killed or out of memory)")]
            yield records


def _run_dask(tasks: Sequence[tuple[Any, ...]], scheduler: str) -> Iterable[list[dict[str, Any]]]:
    return dask_results(_task, tasks, scheduler)


def run_mining(videos: Sequence[str | os.PathLike[str]], outdir: str | os.PathLike[str],
               config: MineConfig | None = None, *, workers: int | None = None, scheduler: str | None = None,
               hand_counter: HandCounter | None = None, category_scorer: CategoryScorer | None = None,
               progress: bool = True, on_video: Callable[[VideoSummary], None] | None = None) -> MiningSummary:
    """Mine ``videos`` into ``outdir`` (see the module docstring).

    Args:
        videos: video files, image folders or images (anything :func:`arti3d.io.open_video` reads).
        outdir: output folder (created).
        config: settings (defaults: the paper's).
        workers: parallel processes (default: CPU count; 0 or 1 runs in this process).
        scheduler: a dask distributed scheduler address (``tcp://host:8786``); replaces ``workers``.
        hand_counter, category_scorer: replacements for mediapipe Hands and the detector hook (must be
            picklable when run in processes or on dask).
        progress: show a tqdm bar.
        on_video: called with each video's summary as it finishes.
    """
    cfg = config or MineConfig()
    if cfg.hands.enabled and hand_counter is None:
        import_mediapipe_solutions()  # fail now, not once per video, when the hand filter cannot run
    out = Path(outdir)
    _prepare_outdir(out)
    paths = _unique_paths(videos)
    manifest = Manifest.in_folder(out)
    done = manifest.completed()
    ids = assign_video_ids(paths, _manifest_paths(done))
    summaries: dict[str, VideoSummary] = {}
    tasks = []
    for p in paths:
        if ids[p] in done:
            summaries[ids[p]] = _summary(ids[p], str(p), [done[ids[p]]], skipped=True)
        else:
            tasks.append((str(p), str(out), cfg, ids[p], hand_counter, category_scorer))
    for s in summaries.values():
        if on_video is not None:
            on_video(s)
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    if scheduler is not None:
        results: Iterable[list[dict[str, Any]]] = _run_dask(tasks, scheduler)
    elif n_workers <= 1 or len(tasks) <= 1:
        results = (_task(*t) for t in tasks)
    else:
        results = _run_pool(tasks, min(n_workers, len(tasks)))
    try:
        for records in tqdm(results, total=len(tasks), desc="mining", unit="video", disable=not progress):
            manifest.append(records)
            video_id = str(records[-1]["video_id"])
            summaries[video_id] = _summary(video_id, str(records[-1].get("path")), records)
            if on_video is not None:
                on_video(summaries[video_id])
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()  # an interruption stops the workers now, not when the generator is collected
    return MiningSummary(outdir=str(out), videos=tuple(summaries[ids[p]] for p in paths))
