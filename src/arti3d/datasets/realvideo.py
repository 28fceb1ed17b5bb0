"""Hand-made ground truth of real videos (``realvideo_dev.json``): frozen records and their reader.

Frame: each video's own pixels after the container's display rotation (u right, v down, boxes xyxy), and
frame indices counted from 0 in presentation order, as :func:`arti3d.io.video.open_video` yields them
(``arti3d.conventions``).

The format (version 1; described beside the data in ``realvideo_dev.md``) is one JSON object with
``version`` (1), ``coords`` ("original pixels") and ``videos``, a list of clips: ``file`` (the video, relative
to the JSON's folder), ``width``/``height`` (pixels after display rotation), optional ``frame_count``,
``type`` ("rotation" or "translation"), ``motion_window`` and ``keyframe_window`` ([first, last] frame),
``unannotated_motion`` (a list of [first, last] windows, inclusive, in which another, unannotated part
moves), ``confidence``, ``note`` and ``frames``: each frame has ``index`` and ``positive``; a positive frame
also has ``box`` [x1, y1, x2, y2], ``axis`` [x1, y1, x2, y2], ``polygon`` (4 corners), ``axis_visible`` and
``note``. Rotation axes are 2 points on the hinge line; a translation axis starts at the box centre and
points along the pull-out direction, cut at the image border, so only its direction means anything.

The clip name is the stem of ``file`` (``a3d_teaser_microwave``), which is the stem of ``video.source`` in
the result.json that ``arti3d run`` writes for that video. A negative frame inside an ``unannotated_motion``
window is no negative (something does move there): it is left out of :attr:`RealVideoClip.frames` and
listed in :attr:`RealVideoClip.dropped_frames`. How the evaluator scores these records is
:mod:`arti3d.eval.realvideo`'s business.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from arti3d.datasets.cached_set import DatasetFormatError
from arti3d.io.documents import load_json_document
from arti3d.results import MOTION_TYPES, MotionType

__all__ = ["FORMAT_VERSION", "RealVideoClip", "RealVideoFrame", "is_realvideo_doc", "parse_realvideo_clips",
           "read_realvideo_clips"]

#: The ``version`` this reader understands.
FORMAT_VERSION = 1
#: The top-level keys that identify the format.
TOP_LEVEL_KEYS = frozenset({"version", "coords", "videos"})
#: How far (pixels) a box or axis end may lie outside the image before it is an error (annotation slack).
BORDER_SLACK_PX = 2.0

Window = tuple[int, int]
Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class RealVideoFrame:
    """One annotated frame.

    Attributes:
        index: frame index in the video.
        positive: True when the clip's part is annotated in it.
        box_xyxy_px: the part's box (positive frames), else None.
        axis_px: two points (x1, y1, x2, y2) on the axis (positive frames; a translation axis gives only a
            direction), else None.
        in_unannotated_motion: the frame lies in one of the clip's ``unannotated_motion`` windows.
    """

    index: int
    positive: bool
    box_xyxy_px: Box | None = None
    axis_px: Box | None = None
    in_unannotated_motion: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class RealVideoClip:
    """One annotated video.

    Attributes:
        name: clip name (the video file's stem).
        video_path: the video file (resolved against the JSON's folder).
        width, height: frame size in pixels after display rotation.
        kind: the clip's motion type.
        motion_window: (first, last) frame in which the part moves.
        keyframe_window: (first, last) frame the positive frames were taken from.
        unannotated_motion: (first, last) windows in which another, unannotated part moves.
        confidence: the annotator's label ("high", "medium", ...), or "".
        frames: the annotated frames, increasing index, less ``dropped_frames``.
        dropped_frames: annotated negative frames left out because they lie in ``unannotated_motion``.
    """

    name: str
    video_path: Path
    width: int
    height: int
    kind: MotionType
    motion_window: Window
    keyframe_window: Window
    unannotated_motion: tuple[Window, ...]
    confidence: str
    frames: tuple[RealVideoFrame, ...]
    dropped_frames: tuple[int, ...]

    @property
    def frame_indices(self) -> tuple[int, ...]:
        """Indices of the scored frames (the frames a prediction must analyse), increasing."""
        return tuple(f.index for f in self.frames)

    def in_unannotated_motion(self, frame_index: int) -> bool:
        """True when ``frame_index`` lies in one of the ``unannotated_motion`` windows."""
        return any(a <= frame_index <= b for a, b in self.unannotated_motion)


def is_realvideo_doc(doc: Any) -> bool:
    """True when a parsed JSON document looks like a realvideo annotation file (``version``, ``coords``
    and ``videos`` at the top level)."""
    return isinstance(doc, dict) and TOP_LEVEL_KEYS <= doc.keys()


def _int(value: Any, where: str, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise DatasetFormatError(f"{where}: expected an integer >= {minimum}. Got {value!r}")
    return value


def _floats(value: Any, n: int, where: str) -> tuple[float, ...]:
    ok = isinstance(value, list) and len(value) == n and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise DatasetFormatError(f"{where}: expected a list of {n} finite numbers. Got {value!r}")
    return tuple(float(v) for v in value)


def _window(value: Any, where: str) -> Window:
    if not (isinstance(value, list) and len(value) == 2):
        raise DatasetFormatError(f"{where}: expected [first, last] frame indices. Got {value!r}")
    first, last = _int(value[0], f"{where}[0]"), _int(value[1], f"{where}[1]")
    if last < first:
        raise DatasetFormatError(f"{where}: last frame before the first. Got {value!r}")
    return (first, last)


def _inside(points: tuple[float, ...], width: int, height: int) -> bool:
    xs, ys = points[0::2], points[1::2]
    return (all(-BORDER_SLACK_PX <= x <= width + BORDER_SLACK_PX for x in xs)
            and all(-BORDER_SLACK_PX <= y <= height + BORDER_SLACK_PX for y in ys))


def _positive_frame(frame: dict[str, Any], index: int, kind: MotionType, width: int, height: int,
                    moving_other: bool, where: str) -> RealVideoFrame:
    box = _floats(frame.get("box"), 4, f"{where}.box")
    if not (box[0] < box[2] and box[1] < box[3]):
        raise DatasetFormatError(f"{where}.box: expected x1 < x2 and y1 < y2. Got {list(box)}")
    if not _inside(box, width, height):
        raise DatasetFormatError(f"{where}.box: {list(box)} lies outside the {width}x{height} image")
    axis = _floats(frame.get("axis"), 4, f"{where}.axis")
    if axis[:2] == axis[2:]:
        raise DatasetFormatError(f"{where}.axis: its two points coincide. Got {list(axis)}")
    if kind == "rotation" and not _inside(axis, width, height):
        raise DatasetFormatError(f"{where}.axis: {list(axis)} lies outside the {width}x{height} image")
    return RealVideoFrame(index=index, positive=True, box_xyxy_px=cast(Box, box), axis_px=cast(Box, axis),
                          in_unannotated_motion=moving_other)


def _clip_frames(video: dict[str, Any], kind: MotionType, size: tuple[int, int], windows: tuple[Window, ...],
                 where: str) -> tuple[list[RealVideoFrame], list[int]]:
    frames = video.get("frames")
    if not isinstance(frames, list) or not frames:
        raise DatasetFormatError(f"{where}.frames: expected a non-empty list of frames")
    count = video.get("frame_count")
    kept: list[RealVideoFrame] = []
    dropped: list[int] = []
    seen: set[int] = set()
    for j, frame in enumerate(frames):
        fw = f"{where}.frames[{j}]"
        if not isinstance(frame, dict):
            raise DatasetFormatError(f"{fw}: expected a frame object")
        index = _int(frame.get("index"), f"{fw}.index")
        if isinstance(count, int) and index >= count:
            raise DatasetFormatError(f"{fw}.index: {index} is past the clip's frame_count {count}")
        if index in seen:
            raise DatasetFormatError(f"{fw}.index: frame {index} is annotated twice")
        seen.add(index)
        positive = frame.get("positive")
        if not isinstance(positive, bool):
            raise DatasetFormatError(f"{fw}.positive: expected true or false. Got {positive!r}")
        moving_other = any(a <= index <= b for a, b in windows)
        if not positive and moving_other:
            dropped.append(index)
            continue
        kept.append(_positive_frame(frame, index, kind, *size, moving_other, fw) if positive
                    else RealVideoFrame(index=index, positive=False, in_unannotated_motion=moving_other))
    kept.sort(key=lambda f: f.index)
    return kept, sorted(dropped)


def _clip(video: Any, root: Path, where: str) -> RealVideoClip:
    if not isinstance(video, dict):
        raise DatasetFormatError(f"{where}: expected a video object")
    file = video.get("file")
    if not isinstance(file, str) or not file:
        raise DatasetFormatError(f"{where}.file: expected the video's path. Got {file!r}")
    size = (_int(video.get("width"), f"{where}.width", 1), _int(video.get("height"), f"{where}.height", 1))
    kind = video.get("type")
    if kind not in MOTION_TYPES:
        raise DatasetFormatError(f"{where}.type: expected one of {MOTION_TYPES}. Got {kind!r}")
    raw_windows = video.get("unannotated_motion", [])
    if not isinstance(raw_windows, list):
        raise DatasetFormatError(f"{where}.unannotated_motion: expected a list of [first, last] windows")
    windows = tuple(_window(w, f"{where}.unannotated_motion[{k}]") for k, w in enumerate(raw_windows))
    name = Path(file).stem
    frames, dropped = _clip_frames(video, kind, size, windows, where)
    confidence = video.get("confidence", "")
    return RealVideoClip(name=name, video_path=root / file, width=size[0], height=size[1], kind=kind,
                         motion_window=_window(video.get("motion_window"), f"{where}.motion_window"),
                         keyframe_window=_window(video.get("keyframe_window"), f"{where}.keyframe_window"),
                         unannotated_motion=windows, confidence=confidence if isinstance(confidence, str) else "",
                         frames=tuple(frames), dropped_frames=tuple(dropped))


def parse_realvideo_clips(doc: Any, path: str | os.PathLike[str]) -> list[RealVideoClip]:
    """The clips of a parsed realvideo document; ``path`` is the file it came from (videos are relative
    to its folder, errors name it).

    Raises:
        DatasetFormatError: naming the file and the field on any problem.
    """
    p = Path(path)
    if not is_realvideo_doc(doc):
        raise DatasetFormatError(f"{p}: expected an object with 'version', 'coords' and 'videos' (realvideo format)")
    if doc["version"] != FORMAT_VERSION:
        raise DatasetFormatError(f"{p}: version: only {FORMAT_VERSION} is supported. Got {doc['version']!r}")
    if doc["coords"] != "original pixels":
        raise DatasetFormatError(f"{p}: coords: only 'original pixels' is supported. Got {doc['coords']!r}")
    videos = doc["videos"]
    if not isinstance(videos, list) or not videos:
        raise DatasetFormatError(f"{p}: videos: expected a non-empty list of videos")
    clips: list[RealVideoClip] = []
    try:
        for i, video in enumerate(videos):
            clip = _clip(video, p.parent, f"videos[{i}]")
            if any(c.name == clip.name for c in clips):
                raise DatasetFormatError(f"videos[{i}].file: clip name {clip.name!r} is used by two videos")
            clips.append(clip)
    except DatasetFormatError as exc:
        raise DatasetFormatError(f"{p}: {exc}") from exc
    return clips


def read_realvideo_clips(path: str | os.PathLike[str]) -> list[RealVideoClip]:
    """Read the clips of a realvideo annotation file (see the module docstring).

    Raises:
        InputError: the file is missing or not JSON.
        DatasetFormatError: a malformed field (named with the file).
    """
    return parse_realvideo_clips(load_json_document(path, "realvideo annotation file"), path)
