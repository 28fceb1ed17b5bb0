"""Detection cache for the video benchmarks: record the detector's and the person segmenter's raw outputs once,
replay them on later runs, so that the stages after detection (tracking, the 3D fit) can be iterated on in
seconds instead of minutes.

One entry per (model, video, stride, camera, precision), in ``ROOT/<model stem>-<weights sha256[:12]>/<video
stem>-<video sha256[:12]>-s<stride>[-k<intrinsics hash>][-bf16]/`` (:meth:`DetectionCache.folder`):

* ``detections.json.gz``: ``{"version": 1, "meta": {...}, "frames": [{"index": i, "detections": [...]}]}``,
  one item per analysed frame, the detections as ``FrameDetection.to_dict()`` (result.json's form), at the
  working size the detector saw (``meta["shape"]`` = (H, W));
* ``occluders.npz``: one ``np.packbits`` bool person mask per frame that has one (key ``f<index>``), absent
  when no segmenter ran (``meta["person_masks"]`` false).

``meta`` also holds ``score_floor`` (the lowest score kept while recording: the floor handed to
``Detector.keeping_scores_from``, or the model's own ``score_threshold`` where that is lower; the entry replays
runs whose floor is at least this), ``run_score_threshold`` (the model's
calibrated threshold, which ``analyze`` reads from the detector) and the seconds the real detector and
segmenter took (``detect_s``, ``person_s``; None in entries converted from elsewhere), so a benchmark can still
report end-to-end times. Keys hash file contents, so a changed video or model file never replays stale
outputs. A stride-1 entry holds every frame and also serves any larger stride.

Use::

    cache = DetectionCache(root)
    entry = cache.find(model_file, video, stride)
    if entry is None:
        rec = Recorder(real_detector, real_segmenter)
        result = analyze(video, config=cfg, detector=rec.detector, segmenter=rec.segmenter)
        cache.store(model_file, video, stride, rec)
    else:
        replay = Replay(entry)
        result = analyze(video, config=cfg, detector=replay.detector, segmenter=replay.segmenter)

Both wrappers keep ``analyze``'s calling order: the detector is called on a batch, then the segmenter once
per frame of that batch; the segmenter learns each frame's index from the detector call before it.
No pickle: JSON and npz only.
"""

from __future__ import annotations

import contextlib
import gzip
import hashlib
import json
import os
import shutil
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arti3d.detect.mirror import mirrored_detection
from arti3d.results import FrameDetection

__all__ = ["CacheMismatch", "CachedDetections", "DetectionCache", "Recorder", "Replay", "file_sha256",
           "mirrored_entry"]

ENTRY_VERSION = 1
DETECTIONS_FILE = "detections.json.gz"
OCCLUDERS_FILE = "occluders.npz"


class CacheMismatch(RuntimeError):
    """A cache entry cannot replay this run (another frame size, a lower threshold, a frame it lacks)."""


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


@dataclass(frozen=True, slots=True)
class CachedDetections:
    """One entry: ``detections[frame index]``, ``occluders[frame index]`` (None when no segmenter ran) and
    ``meta`` (see the module docstring)."""

    meta: dict[str, Any]
    detections: dict[int, list[FrameDetection]]
    occluders: dict[int, NDArray[np.bool_] | None] | None


class _RecordingDetector:
    """The real detector, recording what it returns; other attributes are the real detector's."""

    def __init__(self, det: Any, rec: Recorder) -> None:
        self._det = det
        self._rec = rec

    def __call__(self, frames: Sequence[NDArray[np.uint8]], frame_indices: Sequence[int] | None = None,
                 **kwargs: Any) -> list[list[FrameDetection]]:
        indices = list(range(len(frames))) if frame_indices is None else [int(i) for i in frame_indices]
        t = time.perf_counter()
        out = self._det(frames, frame_indices=indices, **kwargs)
        self._rec.detect_s += time.perf_counter() - t
        for i, frame, dets in zip(indices, frames, out, strict=True):
            self._rec.detections[i] = list(dets)
            self._rec.shape = (int(frame.shape[0]), int(frame.shape[1]))
        self._rec.pending.extend(indices)
        return out

    @contextlib.contextmanager
    def keeping_scores_from(self, score_threshold: float) -> Iterator[None]:
        # the scores kept: from the run's floor, or from the model's own threshold where that is lower
        own = getattr(getattr(self._det, "config", None), "score_threshold", None)
        self._rec.score_floor = float(score_threshold) if own is None else min(float(score_threshold), float(own))
        keep = getattr(self._det, "keeping_scores_from", None)
        with keep(score_threshold) if keep is not None else contextlib.nullcontext():
            yield

    def __getattr__(self, name: str) -> Any:
        return getattr(self._det, name)


class Recorder:
    """Wraps a real detector and person segmenter (or None) and records their outputs for
    :meth:`DetectionCache.store`. Pass ``recorder.detector`` and ``recorder.segmenter`` to ``analyze``."""

    def __init__(self, detector: Any, segmenter: Callable[[NDArray[np.uint8]], NDArray[np.bool_] | None] | None
                 ) -> None:
        self.detections: dict[int, list[FrameDetection]] = {}
        self.occluders: dict[int, NDArray[np.bool_] | None] | None = {} if segmenter is not None else None
        self.pending: deque[int] = deque()
        self.shape: tuple[int, int] | None = None
        self.score_floor: float | None = None
        self.detect_s = 0.0
        self.person_s = 0.0
        self.run_score_threshold = getattr(detector, "run_score_threshold", None)
        self.detector = _RecordingDetector(detector, self)
        self._segmenter = segmenter
        self.segmenter = None if segmenter is None else self._segment

    def _segment(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_] | None:
        if not self.pending:
            raise CacheMismatch("the segmenter was called for a frame the detector has not seen")
        index = self.pending.popleft()
        assert self._segmenter is not None and self.occluders is not None
        t = time.perf_counter()
        mask = self._segmenter(rgb)
        self.person_s += time.perf_counter() - t
        self.occluders[index] = None if mask is None else np.asarray(mask, dtype=bool)
        return mask


class _ReplayDetector:
    def __init__(self, replay: Replay) -> None:
        self._replay = replay
        self.run_score_threshold = replay.entry.meta.get("run_score_threshold")

    def __call__(self, frames: Sequence[NDArray[np.uint8]], frame_indices: Sequence[int] | None = None,
                 **kwargs: Any) -> list[list[FrameDetection]]:
        entry = self._replay.entry
        indices = list(range(len(frames))) if frame_indices is None else [int(i) for i in frame_indices]
        shape = tuple(entry.meta["shape"])
        out = []
        for i, frame in zip(indices, frames, strict=True):
            if tuple(frame.shape[:2]) != shape:
                raise CacheMismatch(f"frame {i} is {frame.shape[1]}x{frame.shape[0]} px, the cache entry was "
                                    f"recorded at {shape[1]}x{shape[0]}")
            if i not in entry.detections:
                raise CacheMismatch(f"frame {i} is not in the cache entry ({len(entry.detections)} frames)")
            out.append(list(entry.detections[i]))
        self._replay.pending.extend(indices)
        return out

    @contextlib.contextmanager
    def keeping_scores_from(self, score_threshold: float) -> Iterator[None]:
        floor = self._replay.entry.meta.get("score_floor")
        if floor is not None and score_threshold < float(floor) - 1e-12:
            raise CacheMismatch(f"the run keeps scores from {score_threshold}, the cache entry only from {floor}: "
                                "rebuild it (--refresh)")
        yield


class Replay:
    """A cache entry as a detector and a segmenter with the real ones' call interface; pass
    ``replay.detector`` and ``replay.segmenter`` (None when the entry has no person masks) to ``analyze``."""

    def __init__(self, entry: CachedDetections) -> None:
        self.entry = entry
        self.pending: deque[int] = deque()
        self.detector = _ReplayDetector(self)
        self.segmenter = None if entry.occluders is None else self._segment

    def _segment(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_] | None:
        if not self.pending:
            raise CacheMismatch("the segmenter was called for a frame the detector has not seen")
        index = self.pending.popleft()
        assert self.entry.occluders is not None
        mask = self.entry.occluders.get(index)
        if mask is not None and mask.shape != rgb.shape[:2]:
            raise CacheMismatch(f"frame {index}: cached person mask {mask.shape} for a frame {rgb.shape[:2]}")
        return mask


class DetectionCache:
    """The cache folder (see the module docstring)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self._hashes: dict[Path, str] = {}

    def _sha(self, path: Path) -> str:
        p = path.resolve()
        if p not in self._hashes:
            self._hashes[p] = file_sha256(p)
        return self._hashes[p]

    def folder(self, model_file: str | os.PathLike[str], video: str | os.PathLike[str], stride: int,
               intrinsics: Sequence[float] | None = None, bf16: bool = False) -> Path:
        """The entry folder of (model weights file, video file, stride, intrinsics, precision).

        ``intrinsics`` (fx, fy, cx, cy; None = the default camera) is part of the key because the detector's
        plane offsets depend on the camera (``arti3d.detect.detector``: depth under the default camera is
        scaled by the focal ratio), and so is the precision (``bf16``: the detector ran under bf16 autocast,
        whose rounding moves its outputs); the default camera in fp32 has no suffix."""
        m, v = Path(model_file), Path(video)
        name = f"{v.stem}-{self._sha(v)[:12]}-s{stride}"
        if intrinsics is not None:
            tag = ",".join(f"{float(x):.6g}" for x in intrinsics)
            name += "-k" + hashlib.sha256(tag.encode()).hexdigest()[:8]
        if bf16:
            name += "-bf16"
        return self.root / f"{m.stem}-{self._sha(m)[:12]}" / name

    def find(self, model_file: str | os.PathLike[str], video: str | os.PathLike[str],
             stride: int, intrinsics: Sequence[float] | None = None, bf16: bool = False) -> CachedDetections | None:
        """The entry of this stride, else the stride-1 entry (which holds every frame), else None."""
        for s in dict.fromkeys((stride, 1)):
            folder = self.folder(model_file, video, s, intrinsics, bf16)
            if (folder / DETECTIONS_FILE).is_file():
                return read_entry(folder)
        return None

    def store(self, model_file: str | os.PathLike[str], video: str | os.PathLike[str], stride: int,
              recorder: Recorder, intrinsics: Sequence[float] | None = None, bf16: bool = False,
              **meta: Any) -> Path:
        """Write what ``recorder`` saw as the entry of (model, video, stride, intrinsics, precision); returns its
        folder."""
        if recorder.shape is None:
            raise ValueError("the recorder saw no frame")
        info = {"model_file": str(model_file), "model_sha256": self._sha(Path(model_file)), "video": str(video),
                "video_sha256": self._sha(Path(video)), "stride": stride, "shape": list(recorder.shape),
                "score_floor": recorder.score_floor, "run_score_threshold": recorder.run_score_threshold,
                "person_masks": recorder.occluders is not None, "frames": len(recorder.detections),
                "detect_s": recorder.detect_s, "person_s": recorder.person_s if recorder.occluders is not None
                else None, "intrinsics": None if intrinsics is None else [float(x) for x in intrinsics],
                "precision": "bf16" if bf16 else "fp32", **meta}
        return write_entry(self.folder(model_file, video, stride, intrinsics, bf16), info, recorder.detections,
                           recorder.occluders)


def write_entry(folder: Path, meta: dict[str, Any], detections: dict[int, list[FrameDetection]],
                occluders: dict[int, NDArray[np.bool_] | None] | None) -> Path:
    """Write one entry into ``folder`` (replaced atomically: a temporary sibling renamed onto it)."""
    tmp = folder.with_name(f".{folder.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    doc = {"version": ENTRY_VERSION, "meta": {**meta, "person_masks": occluders is not None},
           "frames": [{"index": i, "detections": [d.to_dict() for d in detections[i]]} for i in sorted(detections)]}
    with gzip.open(tmp / DETECTIONS_FILE, "wt", encoding="utf-8", compresslevel=3) as f:
        json.dump(doc, f, default=_jsonable, separators=(",", ":"))
    if occluders is not None:
        arrays = {f"f{i}": np.packbits(m) for i, m in occluders.items() if m is not None}
        savez: Any = np.savez_compressed  # numpy's stub types **arrays as its keyword options
        savez(tmp / OCCLUDERS_FILE, **arrays)
    if folder.exists():
        shutil.rmtree(folder)
    tmp.rename(folder)
    return folder


def read_entry(folder: str | os.PathLike[str]) -> CachedDetections:
    """Read one entry folder."""
    p = Path(folder)
    with gzip.open(p / DETECTIONS_FILE, "rt", encoding="utf-8") as f:
        doc = json.load(f)
    if doc.get("version") != ENTRY_VERSION:
        raise CacheMismatch(f"{p}: cache entry version {doc.get('version')!r}, expected {ENTRY_VERSION}")
    meta = doc["meta"]
    detections = {int(fr["index"]): [FrameDetection.from_dict(d) for d in fr["detections"]] for fr in doc["frames"]}
    occluders: dict[int, NDArray[np.bool_] | None] | None = None
    if meta.get("person_masks"):
        h, w = meta["shape"]
        occluders = dict.fromkeys(detections)
        with np.load(p / OCCLUDERS_FILE) as z:
            for key in z.files:
                occluders[int(key[1:])] = np.unpackbits(z[key], count=h * w).reshape(h, w).astype(bool)
    return CachedDetections(meta=meta, detections=detections, occluders=occluders)


def mirrored_entry(entry: CachedDetections) -> CachedDetections:
    """The entry as a mirror-equivariant detector and segmenter would have given it on the video flipped
    left-right (``bench_video_real.py --mirror DIR --mirrored-detections``): what the stages after them make of
    it is then the original's answer mirrored, where they are mirror-equivariant themselves."""
    if entry.meta.get("intrinsics") is not None:
        raise CacheMismatch("an entry recorded with given intrinsics is not mirrored (its principal point may be "
                            "off centre)")
    width = int(entry.meta["shape"][1])
    detections = {i: [mirrored_detection(d, width) for d in dets] for i, dets in entry.detections.items()}
    occluders = None if entry.occluders is None else {
        i: None if m is None else np.ascontiguousarray(m[:, ::-1]) for i, m in entry.occluders.items()}
    return CachedDetections(meta={**entry.meta, "mirrored": True}, detections=detections, occluders=occluders)
