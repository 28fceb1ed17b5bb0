"""Annotation clips: kept shots cut into 3 s clips resampled to 30 frames per second (90 frames), their 9 keyframes
(clip frames 5, 15, ..., 85) and a 3 x 3 mosaic of the keyframes, as the paper's annotators saw them.

Resampling picks, for each output time ``start_s + j / fps``, the source frame whose container timestamp is
nearest (so a 60 fps video keeps every other frame, a 10 fps one repeats each frame three times), never a frame
outside the shot. Pixels: the clip's frames are the video's frames downscaled so that the longer side is at
most ``ClipConfig.max_side_px`` (aspect kept), cropped by at most one row/column to even sizes (H.264 needs
them); a crop at the bottom/right keeps every pixel coordinate. Mosaic tile (r, c) = keyframe 3 r + c.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from arti3d.datasets.cached_set import keyframe_file_name, keyframe_offsets
from arti3d.io.atomic import atomic_write, write_json_atomic
from arti3d.mine.shots import Shot

__all__ = ["ClipConfig", "ClipFiles", "ClipFrames", "ClipPlan", "ClipAssembler", "even_crop", "keyframe_name",
           "make_mosaic", "nearest_indices", "plan_clips", "write_clip"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ClipConfig:
    """Settings of the clips.

    Attributes:
        clip_s: clip length in seconds (paper: 3).
        fps: output frame rate in frames per second (paper: 30).
        keyframe_first: clip frame of the first keyframe (paper: 5).
        keyframe_step: frames between keyframes (paper: 10); there must be exactly 9 keyframes (3 x 3 mosaic).
        max_side_px: longer side of the written frames in pixels.
        jpeg_quality: JPEG quality of keyframes and mosaics (1..100).
        crf: H.264 constant rate factor of ``clip.mp4`` (0..51, lower is better).
        write_video: also write ``clip.mp4`` (keyframes and mosaic are always written).
    """

    clip_s: float = 3.0
    fps: float = 30.0
    keyframe_first: int = 5
    keyframe_step: int = 10
    max_side_px: int = 640
    jpeg_quality: int = 92
    crf: int = 20
    write_video: bool = True

    def __post_init__(self) -> None:
        if not (self.clip_s > 0 and self.fps > 0):
            raise ValueError(f"ClipConfig.clip_s and fps must be > 0. Got {self.clip_s}, {self.fps}")
        if self.keyframe_first < 0 or self.keyframe_step < 1:
            raise ValueError(f"ClipConfig.keyframe_first must be >= 0 and keyframe_step >= 1. Got "
                             f"{self.keyframe_first}, {self.keyframe_step}")
        if len(self.keyframe_offsets) != 9:
            raise ValueError(f"ClipConfig must give exactly 9 keyframes (3 x 3 mosaic). Got {self.keyframe_offsets}")
        if self.max_side_px < 16:
            raise ValueError(f"ClipConfig.max_side_px must be >= 16. Got {self.max_side_px}")
        if not 1 <= self.jpeg_quality <= 100 or not 0 <= self.crf <= 51:
            raise ValueError(f"ClipConfig.jpeg_quality must be 1..100 and crf 0..51. Got {self.jpeg_quality}, "
                             f"{self.crf}")

    @property
    def frames_per_clip(self) -> int:
        """Frames in a clip (90)."""
        return round(self.clip_s * self.fps)

    @property
    def keyframe_offsets(self) -> tuple[int, ...]:
        """Clip frames shown to annotators (5, 15, ..., 85)."""
        return keyframe_offsets(self.frames_per_clip, self.keyframe_step, self.keyframe_first)


@dataclass(frozen=True, slots=True, kw_only=True)
class ClipPlan:
    """A clip to cut from a shot: output frame j is the source frame nearest ``slot_times_s[j]``."""

    video_id: str
    shot: Shot
    start_s: float
    slot_times_s: tuple[float, ...]


def plan_clips(video_id: str, shot: Shot, config: ClipConfig, source_fps: float) -> list[ClipPlan]:
    """Consecutive clips from the start of ``shot`` whose last frame time is inside it (half a source frame of
    slack); the shot's tail shorter than a clip is left out."""
    n = config.frames_per_clip
    slack_s = 0.5 / source_fps if source_fps > 0 else 0.5 / config.fps
    plans = []
    for k in range(max(0, math.floor(shot.duration_s / config.clip_s) + 1)):
        start = shot.start_s + k * config.clip_s
        times = tuple(start + j / config.fps for j in range(n))
        if times[-1] > shot.end_s + slack_s:
            break
        plans.append(ClipPlan(video_id=video_id, shot=shot, start_s=start, slot_times_s=times))
    return plans


def nearest_indices(source_times_s: Sequence[float], slot_times_s: Sequence[float]) -> NDArray[np.int64]:
    """For each slot time, the position of the nearest source time (ties go to the earlier frame)."""
    src = np.asarray(source_times_s, np.float64)
    slots = np.asarray(slot_times_s, np.float64)
    right = np.clip(np.searchsorted(src, slots, side="left"), 0, len(src) - 1)
    left = np.clip(right - 1, 0, len(src) - 1)
    take_left = np.abs(slots - src[left]) <= np.abs(src[right] - slots)
    return np.where(take_left, left, right).astype(np.int64)


@dataclass(slots=True)
class ClipFrames:
    """An assembled clip: its frames and the source frame index and timestamp of each."""

    plan: ClipPlan
    frames: list[NDArray[np.uint8]] = field(default_factory=list)
    source_indices: list[int] = field(default_factory=list)
    source_times_s: list[float] = field(default_factory=list)

    @property
    def clip_id(self) -> str:
        """``<video id>_<shot id>_<first source frame>`` (the official clip naming, spec §7.2)."""
        return f"{self.plan.video_id}_{self.plan.shot.shot_id}_{self.source_indices[0]}"


class ClipAssembler:
    """Streaming resampler: feed the decoded frames in order; completed clips come out of :meth:`update`."""

    def __init__(self, plans: Sequence[ClipPlan]) -> None:
        self._pending = sorted(plans, key=lambda p: p.start_s)
        self._active: list[ClipFrames] = []
        self._previous: tuple[int, float, NDArray[np.uint8]] | None = None
        self.incomplete: list[ClipPlan] = []

    def update(self, index: int, time_s: float, rgb: NDArray[np.uint8]) -> list[ClipFrames]:
        """Add the next source frame; returns the clips it completed."""
        while self._pending and self._pending[0].start_s <= time_s:
            self._active.append(ClipFrames(plan=self._pending.pop(0)))
        done = []
        for clip in list(self._active):
            self._fill(clip, index, time_s, rgb)
            if len(clip.frames) == len(clip.plan.slot_times_s):
                done.append(clip)
                self._active.remove(clip)
        self._previous = (index, time_s, rgb)
        return done

    def _fill(self, clip: ClipFrames, index: int, time_s: float, rgb: NDArray[np.uint8]) -> None:
        shot = clip.plan.shot
        while len(clip.frames) < len(clip.plan.slot_times_s):
            slot = clip.plan.slot_times_s[len(clip.frames)]
            if slot > time_s:
                return
            candidates = [(index, time_s, rgb)] if index <= shot.end_frame else []
            prev = self._previous
            if prev is not None and shot.start_frame <= prev[0] <= shot.end_frame:
                candidates.insert(0, prev)
            if not candidates:
                return
            chosen = min(candidates, key=lambda c: abs(c[1] - slot))  # min keeps the earlier frame on ties
            clip.frames.append(chosen[2])
            clip.source_indices.append(chosen[0])
            clip.source_times_s.append(chosen[1])

    def finish(self) -> list[ClipFrames]:
        """End of the stream: clips still open are completed with the last frame when it is within half a
        frame interval of their remaining slots, else recorded in :attr:`incomplete`."""
        done = []
        for clip in self._active:
            prev = self._previous
            remaining = clip.plan.slot_times_s[len(clip.frames):]
            interval = 1.0 / 30.0 if len(clip.source_times_s) < 2 else \
                max(1e-3, clip.source_times_s[-1] - clip.source_times_s[-2])
            if prev is not None and clip.frames and all(t - prev[1] <= 0.5 * interval + 1e-6 for t in remaining) \
                    and prev[0] <= clip.plan.shot.end_frame:
                for _ in remaining:
                    clip.frames.append(prev[2])
                    clip.source_indices.append(prev[0])
                    clip.source_times_s.append(prev[1])
                done.append(clip)
            else:
                self.incomplete.append(clip.plan)
        self.incomplete.extend(self._pending)
        self._active, self._pending = [], []
        return done


def even_crop(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Drop the last row and/or column when the size is odd (H.264 4:2:0 needs even sizes)."""
    height, width = rgb.shape[:2]
    return rgb[: height - height % 2, : width - width % 2]


def make_mosaic(keyframes: Sequence[NDArray[np.uint8]]) -> NDArray[np.uint8]:
    """The 3 x 3 mosaic ``(3 H, 3 W, 3)`` of 9 equally sized keyframes, row by row."""
    if len(keyframes) != 9:
        raise ValueError(f"a mosaic needs 9 keyframes. Got {len(keyframes)}")
    shapes = {k.shape for k in keyframes}
    if len(shapes) != 1:
        raise ValueError(f"mosaic keyframes must share one size. Got {sorted(shapes)}")
    rows = [np.concatenate(keyframes[3 * r: 3 * r + 3], axis=1) for r in range(3)]
    return np.concatenate(rows, axis=0)


def keyframe_name(clip_id: str, offset: int) -> str:
    """``<clip id>_<offset>.jpg`` (the ``cached_set`` key-frame naming, JPEG)."""
    return keyframe_file_name(clip_id, offset, "jpg")


@dataclass(frozen=True, slots=True, kw_only=True)
class ClipFiles:
    """Where a clip was written, relative to the mining output folder."""

    clip_id: str
    video: str | None
    mosaic: str
    keyframes: tuple[str, ...]
    meta: str
    width: int
    height: int


def _save_jpeg(path: Path, rgb: NDArray[np.uint8], quality: int) -> None:
    with atomic_write(path) as tmp:
        Image.fromarray(rgb).save(tmp, format="JPEG", quality=quality)


def _save_mp4(path: Path, frames: Sequence[NDArray[np.uint8]], config: ClipConfig) -> None:
    rate = Fraction(config.fps).limit_denominator(1001)
    with atomic_write(path) as tmp:
        with av.open(str(tmp), mode="w") as container:
            stream = container.add_stream("libx264", rate=rate, options={"crf": str(config.crf), "preset": "fast"})
            stream.height, stream.width = frames[0].shape[:2]
            stream.pix_fmt = "yuv420p"
            for j, rgb in enumerate(frames):
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
                frame.pts = j
                frame.time_base = 1 / rate
                container.mux(stream.encode(frame))
            container.mux(stream.encode())


def write_clip(outdir: Path, clip: ClipFrames, config: ClipConfig) -> ClipFiles:
    """Write ``clips/<id>/clip.mp4``, ``clips/<id>/mosaic.jpg``, ``clips/<id>/clip.json`` and
    ``keyframes/<id>_<offset>.jpg`` under ``outdir`` (each atomically); returns the relative paths."""
    clip_id = clip.clip_id
    frames = [even_crop(f) for f in clip.frames]
    folder = outdir / "clips" / clip_id
    keyframes = [frames[o] for o in config.keyframe_offsets]
    names = []
    for offset, rgb in zip(config.keyframe_offsets, keyframes, strict=True):
        name = f"keyframes/{keyframe_name(clip_id, offset)}"
        _save_jpeg(outdir / name, rgb, config.jpeg_quality)
        names.append(name)
    _save_jpeg(folder / "mosaic.jpg", make_mosaic(keyframes), config.jpeg_quality)
    video = None
    if config.write_video:
        _save_mp4(folder / "clip.mp4", frames, config)
        video = f"clips/{clip_id}/clip.mp4"
    height, width = frames[0].shape[:2]
    meta = {"clip_id": clip_id, "video_id": clip.plan.video_id, "shot_id": clip.plan.shot.shot_id,
            "start_s": clip.plan.start_s, "fps": config.fps, "width": width, "height": height,
            "keyframe_offsets": list(config.keyframe_offsets), "keyframes": names,
            "source_frame_indices": clip.source_indices, "source_times_s": clip.source_times_s}
    write_json_atomic(folder / "clip.json", meta)
    return ClipFiles(clip_id=clip_id, video=video, mosaic=f"clips/{clip_id}/mosaic.jpg", keyframes=tuple(names),
                     meta=f"clips/{clip_id}/clip.json", width=width, height=height)
