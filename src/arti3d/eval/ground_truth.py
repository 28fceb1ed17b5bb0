"""Ground truth for evaluation: the official ``cached_set_<split>.json``, synthetic ``gt.json`` results, and
the real-data sets (``realvideo_dev.json`` and DoorDetect, :mod:`arti3d.eval.realvideo`,
:mod:`arti3d.eval.doordetect`).

Frame: pixels of each ground-truth frame (u right, v down, boxes xyxy); normals in the OpenCV camera
frame (``arti3d.conventions``). Every reader returns a :class:`GroundTruth`, a map from
(clip name, frame index) to :class:`GtFrame`.

Official JSON (read by :mod:`arti3d.datasets.cached_set`): one record per keyframe and per annotated box;
``file_name`` is ``<clip name>_<frame offset>.<ext>``. Records sharing a file name (the authors' generator
stored several boxes of one keyframe that way) are merged into one :class:`GtFrame` whose ``records`` keep
the original grouping, because the ``official`` protocol evaluates each record on its own. The annotated
``normal`` is converted as the authors' evaluator does
(:func:`arti3d.conventions.official_annotation_normal_to_camera`, not renormalised), unless the file is
one of ours (annotations carry ``plane_offset_m``), whose normals are already in the camera frame.

Synthetic ground truth (``arti3d synth``): ``DIR/clips/<clip_id>/gt.json`` are :class:`VideoResult` files
with one detection per visible part and the exact 3D articulation; every frame of the clip is listed.

:func:`load_ground_truth` tells the formats apart by content: a folder with ``clips/*/gt.json``
(synthetic), a DoorDetect folder (``labels/`` and ``images/``) or one of its split files (``dev.txt``),
a JSON object with ``schema_version`` (one gt.json), with ``version``, ``coords`` and ``videos``
(realvideo dev annotations), or else an official ``cached_set`` JSON.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

from arti3d.conventions import official_annotation_normal_to_camera
from arti3d.datasets import cached_set as datasets
from arti3d.datasets.cached_set import CachedSet, CachedSetAnnotation, DatasetFormatError
from arti3d.errors import InputError, SchemaError
from arti3d.eval.errors import EvalInputError
from arti3d.geometry.axis2d import OFFSET_SCALE_PX, encode_axis, encode_translation_axis
from arti3d.geometry.boxes import box_center
from arti3d.results import FrameDetection, MotionType, VideoResult

__all__ = [
    "GroundTruth",
    "GtFrame",
    "GtPart",
    "NormalFrame",
    "PartKind",
    "clip_name_of_result",
    "ground_truth_from_results",
    "ground_truth_of_cached_set",
    "gt_part_from_annotation",
    "gt_part_from_detection",
    "gt_part_from_segment",
    "load_ground_truth",
    "read_cached_set",
    "read_synthetic_gt",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Box = tuple[float, float, float, float]
NormalFrame = Literal["auto", "official", "camera"]
#: Type of a ground-truth part: a motion type, or "part" when the source gives none (DoorDetect boxes);
#: an untyped part is only ever matched by the class-agnostic part AP (:mod:`arti3d.eval.matching`).
PartKind = Literal["rotation", "translation", "part"]
GtFormat = Literal["cached_set", "synthetic", "realvideo", "doordetect"]

#: File stems that do not name a clip; the folder holding the file names it instead.
GENERIC_STEMS = frozenset({"clip", "result", "gt", "frames"})


@dataclass(frozen=True, slots=True, kw_only=True)
class GtPart:
    """One annotated articulating part in one frame.

    Attributes:
        kind: "rotation", "translation", or "part" (type unknown; see :data:`PartKind`).
        box_xyxy_px: (x1, y1, x2, y2) in the frame's pixels.
        rotation_axis: (sin t, cos t, offset_px) relative to the box centre, or None when not annotated.
        translation_axis: (sin t, cos t) of the translation line's normal, never (0, 0), or None.
        official_rotation_axis: (sin t, cos t, q = p / 100) exactly as the authors' encoder gives it.
        official_translation_axis: (sin t, cos t) as the authors' encoder gives it; (0, 0) when the
            annotated segment passes through the box centre (spec 2.4 quirk: decodes to a vertical line).
        normal: plane normal in the camera frame (official files: converted, not renormalised), or None.
        direction_only: the annotated translation axis gives a direction only, not a line position (it
            starts at the box centre and is cut at the image border, realvideo_dev.json): the strict
            protocol judges it by direction (``MatchConfig.direction_max_deg``) instead of EA-score.
    """

    kind: PartKind
    box_xyxy_px: Box
    rotation_axis: Vec3 | None = None
    translation_axis: Vec2 | None = None
    official_rotation_axis: Vec3 | None = None
    official_translation_axis: Vec2 | None = None
    normal: Vec3 | None = None
    direction_only: bool = False

    @property
    def center_px(self) -> tuple[float, float]:
        """Box centre ((x1 + x2) / 2, (y1 + y2) / 2)."""
        c = box_center(self.box_xyxy_px)[0]
        return (float(c[0]), float(c[1]))


@dataclass(frozen=True, slots=True, kw_only=True)
class GtFrame:
    """The ground truth of one frame.

    Attributes:
        clip: clip name.
        frame_index: frame index in the clip (the official frame offset).
        width, height: frame size in pixels.
        parts: every annotated part of the frame (empty for a negative frame).
        records: the parts grouped as the source stored them (indices into ``parts``); a negative
            frame has one empty record.
        ignore_unmatched: the frame shows motion of another, unannotated part (realvideo
            ``unannotated_motion``): the strict protocol ignores (neither TP nor FP) every detection
            whose box IoU with all annotated parts of the frame is at most ``MatchConfig.iou_min``.
    """

    clip: str
    frame_index: int
    width: int
    height: int
    parts: tuple[GtPart, ...]
    records: tuple[tuple[int, ...], ...]
    ignore_unmatched: bool = False

    @property
    def positive(self) -> bool:
        """True when at least one part is annotated."""
        return bool(self.parts)


@dataclass(frozen=True, slots=True, kw_only=True)
class GroundTruth:
    """All ground-truth frames of a split.

    Attributes:
        source: the file or folder it was read from.
        format: "cached_set" (official JSON; keyframes only), "synthetic" (gt.json; every frame),
            "realvideo" (hand-annotated frames of real videos) or "doordetect" (photos, untyped part boxes;
            each photo is a clip with one frame, index 0).
        frames: (clip, frame index) -> frame, in reading order.
        videos: clip -> the full ground-truth result (synthetic only; carries the 3D articulations).
    """

    source: str
    format: GtFormat
    frames: dict[tuple[str, int], GtFrame]
    videos: dict[str, VideoResult] = field(default_factory=dict)

    @property
    def lists_every_frame(self) -> bool:
        """True when every frame of each clip is listed (so a prediction may not name others)."""
        return self.format == "synthetic"

    def clips(self) -> dict[str, tuple[int, ...]]:
        """clip -> its ground-truth frame indices, increasing."""
        out: dict[str, list[int]] = {}
        for clip, frame in self.frames:
            out.setdefault(clip, []).append(frame)
        return {c: tuple(sorted(f)) for c, f in out.items()}


def clip_name_of_result(result: VideoResult, path: Path, known: Collection[str] | None = None) -> str:
    """Clip name of a result file: the stem of ``video.source``, or, when that stem is generic
    ("clip", "result", "gt", "frames"), the name of the folder holding the file. When that folder name is
    not among ``known`` clips but the folder holding the source is (``.../clips/<id>/clip.mp4``), the
    latter is used."""
    stem = Path(result.video.source).stem
    if stem and stem not in GENERIC_STEMS:
        return stem
    holder = path.resolve().parent.name
    source_folder = Path(result.video.source).parent.name
    if known is not None and holder not in known and source_folder in known:
        return source_folder
    return holder


# --------------------------------------------------------------------------------------------- official JSON
def _segment(value: tuple[float, ...] | None) -> tuple[float, ...] | None:
    if value is None:
        return None
    if len(value) != 4 or not all(math.isfinite(float(v)) for v in value):
        raise EvalInputError(f"axis: expected 4 finite numbers. Got {value!r}")
    return None if (value[0] == value[2] and value[1] == value[3]) else tuple(float(v) for v in value)


def _encoded_axes(box: Box, rot_seg: tuple[float, ...] | None,
                  tra_seg: tuple[float, ...] | None) -> dict[str, Any]:
    """The GtPart axis fields of annotated segments (x1, y1, x2, y2), encoded as the official reader does."""
    center = box_center(box)[0]
    out: dict[str, Any] = {}
    if rot_seg is not None:
        off_rot = encode_axis(rot_seg, center)
        out["official_rotation_axis"] = off_rot
        out["rotation_axis"] = (off_rot[0], off_rot[1], off_rot[2] * OFFSET_SCALE_PX)
    if tra_seg is not None:
        s, c, _ = encode_axis(tra_seg, center)
        out["official_translation_axis"] = (s, c)
        out["translation_axis"] = encode_translation_axis(tra_seg, center)
    return out


def gt_part_from_segment(kind: MotionType, box_xyxy_px: Box, axis_segment_px: tuple[float, ...] | None, *,
                         direction_only: bool = False) -> GtPart:
    """A ground-truth part from a box and an annotated axis segment (x1, y1, x2, y2) of its own ``kind``,
    both in the frame's pixels, with the axis encoded exactly as in an official annotation (``rot_axis`` or
    ``tran_axis``). A segment whose ends coincide is not an axis (no axis annotated)."""
    seg = _segment(None if axis_segment_px is None else tuple(axis_segment_px))
    axes = _encoded_axes(box_xyxy_px, seg if kind == "rotation" else None, seg if kind == "translation" else None)
    return GtPart(kind=kind, box_xyxy_px=box_xyxy_px, direction_only=direction_only, **axes)


def gt_part_from_annotation(ann: CachedSetAnnotation, camera_normals: bool) -> GtPart:
    """A ground-truth part from a ``cached_set`` annotation; its ``normal`` is converted with
    :func:`~arti3d.conventions.official_annotation_normal_to_camera` unless ``camera_normals``. Both axes
    are read whatever the kind, as the authors' evaluator does."""
    box = cast(Box, tuple(float(v) for v in ann.box_xyxy_px))
    axes = _encoded_axes(box, _segment(ann.rot_axis_px), _segment(ann.tran_axis_px))
    normal: Vec3 | None = None
    if ann.normal is not None:
        g = cast(Vec3, tuple(float(v) for v in ann.normal))
        normal = g if camera_normals else cast(Vec3, tuple(official_annotation_normal_to_camera(g).tolist()))
    return GtPart(kind=ann.kind, box_xyxy_px=box, normal=normal, **axes)


def read_cached_set(path: str | Path, normal_frame: NormalFrame = "auto") -> GroundTruth:
    """Read a ``cached_set_<split>.json`` (:mod:`arti3d.datasets.cached_set`) as ground truth.

    Args:
        path: the JSON file.
        normal_frame: frame of the annotations' ``normal``: "official" (converted with
            :func:`~arti3d.conventions.official_annotation_normal_to_camera`), "camera" (used as is), or "auto"
            (camera when the annotations carry ``plane_offset_m``, as ours do).

    Raises:
        EvalInputError: naming the file and the record/field on any problem.
    """
    try:
        return ground_truth_of_cached_set(datasets.read_cached_set(path), normal_frame)
    except InputError as exc:
        raise EvalInputError(str(exc)) from None


def ground_truth_of_cached_set(cached: CachedSet, normal_frame: NormalFrame = "auto") -> GroundTruth:
    """The key frames of a parsed ``cached_set`` as ground truth. Records sharing a file name are merged into
    one :class:`GtFrame` whose ``records`` keep the original grouping (the ``official`` protocol scores each
    record on its own).

    Raises:
        EvalInputError: a file name that is not ``<clip name>_<frame offset>.<ext>``.
    """
    camera_normals = cached.camera_normals if normal_frame == "auto" else normal_frame == "camera"
    parts: dict[tuple[str, int], list[GtPart]] = {}
    groups: dict[tuple[str, int], list[tuple[int, ...]]] = {}
    sizes: dict[tuple[str, int], tuple[int, int]] = {}
    for i, rec in enumerate(cached.records):
        key = rec.keyframe
        if key is None:
            raise EvalInputError(f"{cached.path}: data[{i}].file_name: expected '<clip name>_<frame offset>.<ext>'. "
                                 f"Got {rec.file_name!r}")
        if sizes.setdefault(key, (rec.width, rec.height)) != (rec.width, rec.height):
            raise EvalInputError(f"{cached.path}: data[{i}]: size {(rec.width, rec.height)} differs from an earlier "
                                 "record of the same keyframe")
        frame_parts = parts.setdefault(key, [])
        start = len(frame_parts)
        frame_parts.extend(gt_part_from_annotation(a, camera_normals) for a in rec.annotations)
        groups.setdefault(key, []).append(tuple(range(start, len(frame_parts))))
    frames = {key: GtFrame(clip=key[0], frame_index=key[1], width=sizes[key][0], height=sizes[key][1],
                           parts=tuple(parts[key]), records=tuple(groups[key])) for key in parts}
    return GroundTruth(source=str(cached.path), format="cached_set", frames=frames)


# --------------------------------------------------------------------------------------------- synthetic
def gt_part_from_detection(det: FrameDetection) -> GtPart:
    """A ground-truth part from a ground-truth :class:`FrameDetection` (synthetic gt.json)."""
    rot = det.rotation_axis
    tra = det.translation_axis
    return GtPart(kind=det.kind, box_xyxy_px=det.box_xyxy_px, rotation_axis=rot, translation_axis=tra,
                  official_rotation_axis=None if rot is None else (rot[0], rot[1], rot[2] / OFFSET_SCALE_PX),
                  official_translation_axis=tra, normal=det.plane_normal)


def _frames_of_result(clip: str, result: VideoResult) -> dict[tuple[str, int], GtFrame]:
    out = {}
    for frame_index, dets in zip(result.video.frame_indices, result.detections, strict=True):
        parts = tuple(gt_part_from_detection(d) for d in dets)
        records = tuple((i,) for i in range(len(parts))) or ((),)
        out[(clip, frame_index)] = GtFrame(clip=clip, frame_index=frame_index, width=result.video.width,
                                           height=result.video.height, parts=parts, records=records)
    return out


def ground_truth_from_results(videos: dict[str, VideoResult], source: str = "<memory>") -> GroundTruth:
    """Ground truth from in-memory :class:`VideoResult` records keyed by clip name (synthetic format)."""
    frames: dict[tuple[str, int], GtFrame] = {}
    for clip, result in videos.items():
        frames.update(_frames_of_result(clip, result))
    return GroundTruth(source=source, format="synthetic", frames=frames, videos=dict(videos))


def read_synthetic_gt(paths: list[Path], source: str, clip_names: list[str] | None = None) -> GroundTruth:
    """Read synthetic ``gt.json`` files (``VideoResult`` files of ``arti3d synth``) into one :class:`GroundTruth`.

    Args:
        paths: the gt.json files.
        source: what to report as the source.
        clip_names: the clip name of each file (default: :func:`clip_name_of_result`).
    """
    videos: dict[str, VideoResult] = {}
    for i, path in enumerate(paths):
        try:
            result = VideoResult.load(path)
        except SchemaError as exc:
            raise EvalInputError(str(exc)) from exc
        clip = clip_names[i] if clip_names is not None else clip_name_of_result(result, path)
        if clip in videos:
            raise EvalInputError(f"{path}: clip name {clip!r} is used by two ground-truth files")
        videos[clip] = result
    return ground_truth_from_results(videos, source)


def load_ground_truth(path: str | Path, normal_frame: NormalFrame = "auto") -> GroundTruth:
    """Read ground truth from an official ``cached_set_<split>.json``, a synthetic dataset folder
    (``DIR/clips/*/gt.json``), a single ``gt.json``, a realvideo dev-annotation JSON
    (top-level ``version``, ``coords`` and ``videos``; :mod:`arti3d.eval.realvideo`), or a DoorDetect
    folder (its ``dev`` split) or split file such as ``doordetect/dev.txt`` (:mod:`arti3d.eval.doordetect`).

    A cached_set JSON beside a ``clips/`` folder (our synthetic datasets) is evaluated on its keyframes,
    and the 3D ground truth of its clips is read from ``clips/<clip>/gt.json`` for the 3D metrics."""
    # The real-data readers build on this module's records, so they are imported here, not at the top.
    from arti3d.eval import doordetect, realvideo

    p = Path(path)
    if doordetect.is_doordetect(p):
        return doordetect.read_doordetect(p)
    if p.is_dir():
        files = sorted(p.glob("clips/*/gt.json"))
        if not files:
            sets = sorted(x.name for x in p.glob("cached_set_*.json"))
            hint = f"; pass one of its official files instead ({', '.join(sets)})" if sets else ""
            raise EvalInputError(f"{p}: no clips/*/gt.json ground truth found{hint}")
        return read_synthetic_gt(files, str(p), [f.parent.name for f in files])
    if not p.is_file():
        raise EvalInputError(f"{p}: no such file or folder")
    try:
        head = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise EvalInputError(f"{p}: not valid JSON ({exc})") from exc
    if isinstance(head, dict) and "schema_version" in head:
        return read_synthetic_gt([p], str(p))
    if realvideo.is_realvideo_doc(head):
        return realvideo.parse_realvideo(head, p)
    try:
        truth = ground_truth_of_cached_set(datasets.parse_cached_set(head, p), normal_frame)
    except DatasetFormatError as exc:
        raise EvalInputError(str(exc)) from None
    beside = {f.parent.name: f for f in sorted(p.parent.glob("clips/*/gt.json"))}
    clips = {c for c, _ in truth.frames}
    found = [c for c in sorted(clips) if c in beside]
    if not found:
        return truth
    # A synthetic dataset's cached_set: keep its keyframes for the 2D protocol, add the 3D ground truth.
    videos = read_synthetic_gt([beside[c] for c in found], str(p.parent), found).videos
    return dataclasses.replace(truth, videos=videos)
