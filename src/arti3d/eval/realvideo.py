"""Hand-made ground truth of real videos (``realvideo_dev.json``) read into a :class:`GroundTruth`.

Frame: each video's own pixels after the container's display rotation (u right, v down, boxes xyxy), and
frame indices counted from 0 in presentation order, as :func:`arti3d.io.video.open_video` yields them
(``arti3d.conventions``).

The format (version 1; described beside the data in ``realvideo_dev.md``) is one JSON object with
``version`` (1), ``coords`` ("original pixels") and ``videos``, a list of clips: ``file`` (the video, relative
to the JSON's folder), ``width``/``height`` (pixels after display rotation), optional ``frame_count``,
``type`` ("rotation" or "translation"), ``motion_window`` and ``keyframe_window`` ([first, last] frame),
``unannotated_motion`` (a list of [first, last] windows in which another, unannotated part moves),
``confidence``, ``note`` and ``frames``: each frame has ``index`` and ``positive``; a positive frame also
has ``box`` [x1, y1, x2, y2], ``axis`` [x1, y1, x2, y2], ``polygon`` (4 corners), ``axis_visible`` and
``note``. Rotation axes are 2 points on the hinge line; a translation axis starts at the box centre and
points along the pull-out direction, cut at the image border, so only its direction means anything.

How it maps onto the evaluator:

* clip name = the stem of ``file`` (``a3d_teaser_microwave``), which is the stem of ``video.source`` in
  the result.json that ``arti3d run`` writes for that video, so predictions pair by name; frame = ``index``.
* a positive frame holds one :class:`GtPart` of the clip's ``type``, its box as annotated and its axis
  encoded as the official reader encodes ``rot_axis`` / ``tran_axis``
  (:func:`~arti3d.eval.ground_truth.gt_part_from_segment`). Translation parts are ``direction_only``: the
  strict protocol's +axis levels accept a predicted translation line within ``MatchConfig.direction_max_deg``
  (20 deg) of the annotated direction instead of asking for EA-score > 0.5 (see :mod:`arti3d.eval.matching`).
* a ``positive: false`` frame is a negative frame (no parts).
* ``unannotated_motion`` (windows inclusive at both ends): a negative frame inside a window is left out of
  the ground truth (something does move there, so it is no negative; :attr:`RealVideoClip.dropped_frames`
  lists them); a positive frame inside one is marked ``ignore_unmatched``, so detections overlapping none
  of its annotated parts (IoU <= ``MatchConfig.iou_min``), which may be the other moving part, are neither
  true nor false positives. Detections of the other part in frames outside its windows are false
  positives as usual: there it does not move.
* ``polygon``, ``axis_visible``, ``note``, ``confidence`` and the windows are not scored; the windows and
  the confidence are kept in :class:`RealVideoClip`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from arti3d.eval.errors import EvalInputError
from arti3d.eval.ground_truth import GroundTruth, GtFrame, gt_part_from_segment
from arti3d.results import MOTION_TYPES, MotionType

__all__ = ["FORMAT_VERSION", "RealVideoClip", "ground_truth_of_clips", "is_realvideo_doc", "parse_realvideo",
           "parse_realvideo_clips", "read_realvideo", "read_realvideo_clips"]

#: The ``version`` this reader understands.
FORMAT_VERSION = 1
#: The top-level keys that identify the format.
TOP_LEVEL_KEYS = frozenset({"version", "coords", "videos"})
#: How far (pixels) a box or axis end may lie outside the image before it is an error (annotation slack).
BORDER_SLACK_PX = 2.0

Window = tuple[int, int]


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
        frames: the scored ground-truth frames, increasing index.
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
    frames: tuple[GtFrame, ...]
    dropped_frames: tuple[int, ...]

    @property
    def frame_indices(self) -> tuple[int, ...]:
        """Indices of the scored frames (the frames a prediction must analyse), increasing."""
        return tuple(f.frame_index for f in self.frames)

    def in_unannotated_motion(self, frame_index: int) -> bool:
        """True when ``frame_index`` lies in one of the ``unannotated_motion`` windows."""
        return any(a <= frame_index <= b for a, b in self.unannotated_motion)


def is_realvideo_doc(doc: Any) -> bool:
    """True when a parsed JSON document looks like a realvideo annotation file (``version``, ``coords``
    and ``videos`` at the top level)."""
    return isinstance(doc, dict) and TOP_LEVEL_KEYS <= doc.keys()


def _int(value: Any, where: str, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise EvalInputError(f"{where}: expected an integer >= {minimum}. Got {value!r}")
    return value


def _floats(value: Any, n: int, where: str) -> tuple[float, ...]:
    ok = isinstance(value, list) and len(value) == n and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise EvalInputError(f"{where}: expected a list of {n} finite numbers. Got {value!r}")
    return tuple(float(v) for v in value)


def _window(value: Any, where: str) -> Window:
    if not (isinstance(value, list) and len(value) == 2):
        raise EvalInputError(f"{where}: expected [first, last] frame indices. Got {value!r}")
    first, last = _int(value[0], f"{where}[0]"), _int(value[1], f"{where}[1]")
    if last < first:
        raise EvalInputError(f"{where}: last frame before the first. Got {value!r}")
    return (first, last)


def _inside(points: tuple[float, ...], width: int, height: int) -> bool:
    xs, ys = points[0::2], points[1::2]
    return (all(-BORDER_SLACK_PX <= x <= width + BORDER_SLACK_PX for x in xs)
            and all(-BORDER_SLACK_PX <= y <= height + BORDER_SLACK_PX for y in ys))


def _positive_part(frame: dict[str, Any], kind: MotionType, width: int, height: int, where: str) -> Any:
    box = _floats(frame.get("box"), 4, f"{where}.box")
    if not (box[0] < box[2] and box[1] < box[3]):
        raise EvalInputError(f"{where}.box: expected x1 < x2 and y1 < y2. Got {list(box)}")
    if not _inside(box, width, height):
        raise EvalInputError(f"{where}.box: {list(box)} lies outside the {width}x{height} image")
    axis = _floats(frame.get("axis"), 4, f"{where}.axis")
    if axis[:2] == axis[2:]:
        raise EvalInputError(f"{where}.axis: its two points coincide. Got {list(axis)}")
    if kind == "rotation" and not _inside(axis, width, height):
        raise EvalInputError(f"{where}.axis: {list(axis)} lies outside the {width}x{height} image")
    return gt_part_from_segment(kind, cast(Any, box), axis, direction_only=kind == "translation")


def _clip_frames(video: dict[str, Any], name: str, kind: MotionType, size: tuple[int, int],
                 windows: tuple[Window, ...], where: str) -> tuple[list[GtFrame], list[int]]:
    frames = video.get("frames")
    if not isinstance(frames, list) or not frames:
        raise EvalInputError(f"{where}.frames: expected a non-empty list of frames")
    count = video.get("frame_count")
    kept: list[GtFrame] = []
    dropped: list[int] = []
    seen: set[int] = set()
    for j, frame in enumerate(frames):
        fw = f"{where}.frames[{j}]"
        if not isinstance(frame, dict):
            raise EvalInputError(f"{fw}: expected a frame object")
        index = _int(frame.get("index"), f"{fw}.index")
        if isinstance(count, int) and index >= count:
            raise EvalInputError(f"{fw}.index: {index} is past the clip's frame_count {count}")
        if index in seen:
            raise EvalInputError(f"{fw}.index: frame {index} is annotated twice")
        seen.add(index)
        positive = frame.get("positive")
        if not isinstance(positive, bool):
            raise EvalInputError(f"{fw}.positive: expected true or false. Got {positive!r}")
        moving_other = any(a <= index <= b for a, b in windows)
        if not positive and moving_other:
            dropped.append(index)
            continue
        parts = (_positive_part(frame, kind, *size, fw),) if positive else ()
        kept.append(GtFrame(clip=name, frame_index=index, width=size[0], height=size[1], parts=parts,
                            records=((0,),) if parts else ((),), ignore_unmatched=positive and moving_other))
    kept.sort(key=lambda f: f.frame_index)
    return kept, sorted(dropped)


def _clip(video: Any, root: Path, where: str) -> RealVideoClip:
    if not isinstance(video, dict):
        raise EvalInputError(f"{where}: expected a video object")
    file = video.get("file")
    if not isinstance(file, str) or not file:
        raise EvalInputError(f"{where}.file: expected the video's path. Got {file!r}")
    size = (_int(video.get("width"), f"{where}.width", 1), _int(video.get("height"), f"{where}.height", 1))
    kind = video.get("type")
    if kind not in MOTION_TYPES:
        raise EvalInputError(f"{where}.type: expected one of {MOTION_TYPES}. Got {kind!r}")
    raw_windows = video.get("unannotated_motion", [])
    if not isinstance(raw_windows, list):
        raise EvalInputError(f"{where}.unannotated_motion: expected a list of [first, last] windows")
    windows = tuple(_window(w, f"{where}.unannotated_motion[{k}]") for k, w in enumerate(raw_windows))
    name = Path(file).stem
    frames, dropped = _clip_frames(video, name, kind, size, windows, where)
    confidence = video.get("confidence", "")
    return RealVideoClip(name=name, video_path=root / file, width=size[0], height=size[1], kind=kind,
                         motion_window=_window(video.get("motion_window"), f"{where}.motion_window"),
                         keyframe_window=_window(video.get("keyframe_window"), f"{where}.keyframe_window"),
                         unannotated_motion=windows, confidence=confidence if isinstance(confidence, str) else "",
                         frames=tuple(frames), dropped_frames=tuple(dropped))


def parse_realvideo_clips(doc: Any, path: str | Path) -> list[RealVideoClip]:
    """The clips of a parsed realvideo document; ``path`` is the file it came from (videos are relative
    to its folder, errors name it).

    Raises:
        EvalInputError: naming the file and the field on any problem.
    """
    p = Path(path)
    if not is_realvideo_doc(doc):
        raise EvalInputError(f"{p}: expected an object with 'version', 'coords' and 'videos' (realvideo format)")
    if doc["version"] != FORMAT_VERSION:
        raise EvalInputError(f"{p}: version: only {FORMAT_VERSION} is supported. Got {doc['version']!r}")
    if doc["coords"] != "original pixels":
        raise EvalInputError(f"{p}: coords: only 'original pixels' is supported. Got {doc['coords']!r}")
    videos = doc["videos"]
    if not isinstance(videos, list) or not videos:
        raise EvalInputError(f"{p}: videos: expected a non-empty list of videos")
    clips: list[RealVideoClip] = []
    try:
        for i, video in enumerate(videos):
            clip = _clip(video, p.parent, f"videos[{i}]")
            if any(c.name == clip.name for c in clips):
                raise EvalInputError(f"videos[{i}].file: clip name {clip.name!r} is used by two videos")
            clips.append(clip)
    except EvalInputError as exc:
        raise EvalInputError(f"{p}: {exc}") from exc
    return clips


def read_realvideo_clips(path: str | Path) -> list[RealVideoClip]:
    """Read the clips of a realvideo annotation file (see the module docstring).

    Raises:
        EvalInputError: missing file, invalid JSON, or a malformed field (named with the file).
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise EvalInputError(f"{p}: no such file") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise EvalInputError(f"{p}: not valid JSON ({exc})") from exc
    return parse_realvideo_clips(doc, p)


def ground_truth_of_clips(clips: list[RealVideoClip], source: str) -> GroundTruth:
    """One :class:`GroundTruth` ("realvideo" format) holding the scored frames of ``clips``."""
    frames = {(f.clip, f.frame_index): f for c in clips for f in c.frames}
    return GroundTruth(source=source, format="realvideo", frames=frames)


def parse_realvideo(doc: Any, path: str | Path) -> GroundTruth:
    """The ground truth of a parsed realvideo document (see :func:`parse_realvideo_clips`)."""
    return ground_truth_of_clips(parse_realvideo_clips(doc, path), str(path))


def read_realvideo(path: str | Path) -> GroundTruth:
    """Read a realvideo annotation file as ground truth (``arti3d eval --gt realvideo_dev.json``)."""
    return ground_truth_of_clips(read_realvideo_clips(path), str(path))
