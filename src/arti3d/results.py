"""Result records: the contract between the stages (detect -> track -> articulate -> export).

All records are frozen dataclasses holding plain tuples, so they compare by value, hash, and
round-trip losslessly through JSON (``to_dict`` / ``from_dict``; floats are written with ``repr``
precision). Units follow ``arti3d.conventions``: camera frame in metres, pixels of the video's own
frames, and degrees in these records' angle fields because the records *are* the file format
(``angle_deg``); use :attr:`Articulation.angles_rad` inside computations.

The JSON layout is described by ``arti3d/schema/result-v1.schema.json`` (:data:`SCHEMA_VERSION`), one
schema for every 1.x version. Versions:

* 1.0: the first layout.
* 1.1: adds ``video_score`` to each detection (the video-level recognition score, or null), and ``source``
  ("detector" or "motion"), ``method`` ("flow", "masks" or null) and ``part_outline_px`` (the part's outline at
  the reference frame, for motion-sourced articulations; else null) to each articulation. Only additions,
  so 1.0 files still load: the new fields take their defaults (no video score, source "detector", method
  unknown) and the loaded record is version 1.1, as is any file it is saved to.
* 1.2: adds ``part_boxes_px`` to each articulation (per frame, the box of the part where the fitted model puts
  it, or null; the whole field is null in older files).
* 1.3: adds ``up_direction`` to each articulation (the room's up direction in the camera frame at its reference
  frame, from its vertical edges, or null where unknown; null in older files). Older files load as version 1.3.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from arti3d.errors import InputError, SchemaError
from arti3d.geometry.axis2d import axis_line_in_image, translation_direction_px
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.boxes import box_center
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import Rle
from arti3d.geometry.plane import Plane
from arti3d.io.atomic import write_json_atomic
from arti3d.io.documents import load_json_document

__all__ = [
    "ARTICULATION_METHODS",
    "ARTICULATION_SOURCES",
    "MOTION_TYPES",
    "SCHEMA_VERSION",
    "Articulation",
    "ArticulationMethod",
    "ArticulationSource",
    "FitStats",
    "FrameDetection",
    "MotionType",
    "Track",
    "VideoInfo",
    "VideoResult",
    "load_schema",
    "validate_result_dict",
]

SCHEMA_VERSION = "1.3"
MotionType = Literal["rotation", "translation"]
MOTION_TYPES: tuple[MotionType, ...] = ("rotation", "translation")
#: Where an articulation's track came from: detections of the detector, or motion where the detector missed.
ArticulationSource = Literal["detector", "motion"]
ARTICULATION_SOURCES: tuple[ArticulationSource, ...] = ("detector", "motion")
#: What explained an articulation's track: its optical flow, or the paper's fit of its masks.
ArticulationMethod = Literal["flow", "masks"]
ARTICULATION_METHODS: tuple[ArticulationMethod, ...] = ("flow", "masks")

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Box = tuple[float, float, float, float]


def _floats(values: Any, n: int | None, name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise SchemaError(f"{name}: expected a list of numbers. Got {values!r}") from exc
    if n is not None and len(out) != n:
        raise SchemaError(f"{name}: expected {n} numbers. Got {len(out)}")
    if not all(math.isfinite(v) for v in out):
        raise SchemaError(f"{name}: numbers must be finite. Got {values!r}")
    return out


def _opt(value: Any, fn: Any) -> Any:
    return None if value is None else fn(value)


def _kind(value: Any, name: str) -> MotionType:
    if value not in MOTION_TYPES:
        raise SchemaError(f"{name}: expected one of {MOTION_TYPES}. Got {value!r}")
    return cast(MotionType, value)


# --------------------------------------------------------------------------------------------- detections
@dataclass(frozen=True, slots=True, kw_only=True)
class FrameDetection:
    """One articulating planar part detected in one frame.

    Attributes:
        frame_index: index of the frame in the video (0-based, decoded order).
        box_xyxy_px: (x1, y1, x2, y2) in the frame's pixels.
        score: confidence in [0, 1].
        kind: "rotation" or "translation".
        mask: the part's visible mask (COCO RLE at the frame's size), if predicted.
        plane_normal: unit plane normal in the camera frame (points away from the camera), if predicted.
        plane_offset_m: plane offset d in metres (n . X = d), if known.
        rotation_axis: (sin t, cos t, offset_px) of the 2D rotation axis relative to the box centre
            (spec section 2.1, with the offset in pixels rather than p / 100), if predicted.
        translation_axis: (sin t, cos t) of the 2D translation axis' line normal, if predicted.
        video_score: the video-level recognition score in [0, 1]: ``score`` moved up where an accepted
            articulation explains the detection and the part moves at this frame, down where it is static or
            unexplained (``arti3d.motion_evidence``, which states the formula); None when not computed
            (results of schema 1.0, runs with ``RunConfig.video_score=None``). ``score`` stays the per-frame
            score of the paper's protocol.
    """

    frame_index: int
    box_xyxy_px: Box
    score: float
    kind: MotionType
    mask: Rle | None = None
    plane_normal: Vec3 | None = None
    plane_offset_m: float | None = None
    rotation_axis: Vec3 | None = None
    translation_axis: Vec2 | None = None
    video_score: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in MOTION_TYPES:
            raise ValueError(f"FrameDetection.kind must be one of {MOTION_TYPES}. Got {self.kind!r}")
        x1, y1, x2, y2 = self.box_xyxy_px
        if not (x1 <= x2 and y1 <= y2):
            raise ValueError(f"FrameDetection.box_xyxy_px must be xyxy with x1 <= x2, y1 <= y2. Got {self.box_xyxy_px}")
        if not 0.0 <= self.score <= 1.0:
            raise ValueError(f"FrameDetection.score must be in [0, 1]. Got {self.score}")
        if self.video_score is not None and not 0.0 <= self.video_score <= 1.0:
            raise ValueError(f"FrameDetection.video_score must be in [0, 1] or None. Got {self.video_score}")

    @property
    def type(self) -> MotionType:
        """:attr:`kind` under its result.json name (``"type"``)."""
        return self.kind

    @property
    def mask_rle(self) -> Rle | None:
        """:attr:`mask` under its result.json name (``"mask_rle"``)."""
        return self.mask

    @property
    def center_px(self) -> NDArray[np.float64]:
        """Box centre ((x1 + x2) / 2, (y1 + y2) / 2)."""
        return box_center(self.box_xyxy_px)[0]

    @property
    def plane(self) -> Plane | None:
        """The full plane when both normal and offset are known."""
        if self.plane_normal is None or self.plane_offset_m is None:
            return None
        return Plane.from_normal_offset(self.plane_normal, self.plane_offset_m)

    def rotation_axis_line(self, width: int, height: int) -> NDArray[np.float64] | None:
        """The rotation axis as a float line (x1, y1, x2, y2) clipped to a ``width`` x ``height`` image."""
        if self.rotation_axis is None:
            return None
        s, c, p = self.rotation_axis
        return axis_line_in_image(s, c, p, self.center_px, width, height)

    def translation_direction(self) -> NDArray[np.float64] | None:
        """Unit image direction (du, dv) of the translation axis (sign ambiguous)."""
        if self.translation_axis is None:
            return None
        return np.asarray(translation_direction_px(*self.translation_axis))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (see the schema)."""
        return {
            "frame_index": self.frame_index,
            "box_xyxy_px": list(self.box_xyxy_px),
            "score": self.score,
            "type": self.kind,
            "mask_rle": None if self.mask is None else self.mask.to_dict(),
            "plane_normal": None if self.plane_normal is None else list(self.plane_normal),
            "plane_offset_m": self.plane_offset_m,
            "rotation_axis": None if self.rotation_axis is None else dict(
                zip(("sin", "cos", "offset_px"), self.rotation_axis, strict=True)),
            "translation_axis": None if self.translation_axis is None else dict(
                zip(("sin", "cos"), self.translation_axis, strict=True)),
            "video_score": self.video_score,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FrameDetection:
        """Inverse of :meth:`to_dict`."""
        try:
            rot = d.get("rotation_axis")
            tra = d.get("translation_axis")
            return cls(
                frame_index=int(d["frame_index"]),
                box_xyxy_px=cast(Box, _floats(d["box_xyxy_px"], 4, "box_xyxy_px")),
                score=float(d["score"]),
                kind=_kind(d["type"], "type"),
                mask=_opt(d.get("mask_rle"), Rle.from_dict),
                plane_normal=_opt(d.get("plane_normal"), lambda v: _floats(v, 3, "plane_normal")),
                plane_offset_m=_opt(d.get("plane_offset_m"), float),
                rotation_axis=None if rot is None else (float(rot["sin"]), float(rot["cos"]), float(rot["offset_px"])),
                translation_axis=None if tra is None else (float(tra["sin"]), float(tra["cos"])),
                video_score=_opt(d.get("video_score"), float),
            )
        except KeyError as exc:
            raise SchemaError(f"detection: missing field {exc.args[0]!r}") from exc
        except ValueError as exc:
            raise SchemaError(f"detection: {exc}") from exc


# --------------------------------------------------------------------------------------------- tracks
@dataclass(frozen=True, slots=True, kw_only=True)
class Track:
    """Detections of one part followed over time.

    Attributes:
        track_id: unique id within a video.
        kind: motion type of the track: its detections' kind, or with ``TrackerConfig(separate_kinds=False)``
            (kinds mixed) their score-weighted majority (``arti3d.track.majority_kind``).
        frames: frame indices with a detection, strictly increasing.
        detection_indices: for each of ``frames``, the index of the detection in that frame's list.
    """

    track_id: int
    kind: MotionType
    frames: tuple[int, ...]
    detection_indices: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.frames) != len(self.detection_indices):
            raise ValueError("Track.frames and Track.detection_indices must have the same length")
        if any(b <= a for a, b in zip(self.frames, self.frames[1:], strict=False)):
            raise ValueError(f"Track.frames must be strictly increasing. Got {self.frames}")

    @property
    def type(self) -> MotionType:
        """:attr:`kind` under its result.json name (``"type"``)."""
        return self.kind

    @property
    def span(self) -> tuple[int, int]:
        """(first, last) frame index, inclusive."""
        return (self.frames[0], self.frames[-1])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"track_id": self.track_id, "type": self.kind, "frames": list(self.frames),
                "detection_indices": list(self.detection_indices)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Track:
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(track_id=int(d["track_id"]), kind=_kind(d["type"], "type"),
                       frames=tuple(int(f) for f in d["frames"]),
                       detection_indices=tuple(int(i) for i in d["detection_indices"]))
        except KeyError as exc:
            raise SchemaError(f"track: missing field {exc.args[0]!r}") from exc
        except ValueError as exc:
            raise SchemaError(f"track: {exc}") from exc


# --------------------------------------------------------------------------------------------- articulations
@dataclass(frozen=True, slots=True, kw_only=True)
class FitStats:
    """How well one 3D hypothesis explains a track.

    Attributes:
        r2: coefficient of determination of the linear fit of angle/displacement against time.
        slope: slope of that fit, in ``slope_unit``.
        slope_unit: e.g. "deg/s" or "m/s".
        inlier_fraction: fraction of observed frames whose reprojection IoU exceeds the inlier threshold.
        mean_iou: mean reprojection IoU over observed frames.
        score: the hypothesis-selection score (documented by the optimizer).
        hinge_stillness: for a rotation explained by its flow, how still the part's flow is along the reported
            hinge against its flow farthest from it (``arti3d.articulate.flow_fit.hinge_stillness``: 1 = the hinge
            does not move at all, 0 = it moves as much as the free edge); None otherwise. Optional in
            result.json (schema 1.1).
    """

    r2: float
    slope: float
    slope_unit: str
    inlier_fraction: float
    mean_iou: float
    score: float
    hinge_stillness: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``hinge_stillness`` only when known)."""
        out: dict[str, Any] = {"r2": self.r2, "slope": self.slope, "slope_unit": self.slope_unit,
                               "inlier_fraction": self.inlier_fraction, "mean_iou": self.mean_iou,
                               "score": self.score}
        if self.hinge_stillness is not None:
            out["hinge_stillness"] = self.hinge_stillness
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FitStats:
        """Inverse of :meth:`to_dict`."""
        still = d.get("hinge_stillness")
        return cls(r2=float(d["r2"]), slope=float(d["slope"]), slope_unit=str(d["slope_unit"]),
                   inlier_fraction=float(d["inlier_fraction"]), mean_iou=float(d["mean_iou"]),
                   score=float(d["score"]), hinge_stillness=None if still is None else float(still))


@dataclass(frozen=True, slots=True, kw_only=True)
class Articulation:
    """One articulated part explained over a whole track by a single 3D plane and axis.

    The plane is the part's plane in the reference state (angle 0 / displacement 0). Frame ``frames[i]``
    shows the part rotated by ``angle_deg[i]`` about ``axis`` (right-hand rule) or translated by
    ``displacement_m[i]`` along ``axis.direction``.

    Attributes:
        track_id: the explained track.
        kind: "rotation" or "translation".
        axis: 3D axis (camera frame, metres).
        plane: part plane at the reference state.
        reference_frame: frame whose detection defined the hypothesis.
        frames: every frame of the track's span, increasing (gap frames included).
        angle_deg: per-frame rotation angle in degrees (rotation only).
        displacement_m: per-frame displacement in metres (translation only).
        interpolated: per frame, True where the value was interpolated over a detection gap.
        inliers: per frame, True where the reprojection IoU exceeds the inlier threshold.
        iou: per frame, the reprojection IoU (0 for interpolated frames).
        axis_lines_px: per frame, the 2D axis re-projected from the 3D axis (x1, y1, x2, y2), or None
            where it leaves the image.
        moving_frames: (first, last) frame, inclusive, where the part is moving (from its first motion to its
            last, a pause while it is held open included, as in ``articulate.articulation.moving_span``); None
            if it never moves.
        fit: statistics of the accepted hypothesis.
        confidence: in [0, 1].
        source: where the track came from: ``"detector"`` (a track of detections; every file of schema 1.0)
            or ``"motion"`` (a moving region where the detector found nothing).
        method: what explained the track: ``"flow"`` (its optical flow) or ``"masks"`` (the paper's fit of
            its masks); None when not recorded (schema 1.0 files, ground truth).
        part_outline_px: the part's outline polygon at ``reference_frame`` ((u, v) pixels), for articulations
            whose track has no detections in the result (``source="motion"``: the moving region's outline);
            None otherwise (the exports take the outline from the track's detection).
        part_boxes_px: per frame, the xyxy box of the part's reference outline moved by that frame's value by
            the fitted 3D model and projected (clipped to the image; None where it cannot be), also on frames
            where the track has no detection; None when not recorded (files before schema 1.2).
        up_direction: the room's up direction (unit, camera frame, the frame of ``axis`` and ``plane``) at
            ``reference_frame``, from the vanishing point of its vertical edges (``arti3d.upright``); None where
            it was not found or not recorded (files before schema 1.3). The exports stand the model upright by it
            and the summaries call a hinge vertical or horizontal against it.
    """

    track_id: int
    kind: MotionType
    axis: Axis3D
    plane: Plane
    reference_frame: int
    frames: tuple[int, ...]
    angle_deg: tuple[float, ...] | None = None
    displacement_m: tuple[float, ...] | None = None
    interpolated: tuple[bool, ...]
    inliers: tuple[bool, ...]
    iou: tuple[float, ...]
    axis_lines_px: tuple[Box | None, ...]
    moving_frames: tuple[int, int] | None
    fit: FitStats
    confidence: float
    source: ArticulationSource = "detector"
    method: ArticulationMethod | None = None
    part_outline_px: tuple[tuple[float, float], ...] | None = None
    part_boxes_px: tuple[Box | None, ...] | None = None
    up_direction: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.up_direction is not None and not (
                len(self.up_direction) == 3 and abs(math.hypot(*self.up_direction) - 1.0) < 1e-6):
            raise ValueError(f"Articulation.up_direction must be a unit 3-vector. Got {self.up_direction}")
        if self.part_outline_px is not None and len(self.part_outline_px) < 3:
            raise ValueError(f"Articulation.part_outline_px needs at least 3 points. Got {len(self.part_outline_px)}")
        if self.source not in ARTICULATION_SOURCES:
            raise ValueError(f"Articulation.source must be one of {ARTICULATION_SOURCES}. Got {self.source!r}")
        if self.method is not None and self.method not in ARTICULATION_METHODS:
            raise ValueError(f"Articulation.method must be one of {ARTICULATION_METHODS} or None. "
                             f"Got {self.method!r}")
        n = len(self.frames)
        values = self.angle_deg if self.kind == "rotation" else self.displacement_m
        other = self.displacement_m if self.kind == "rotation" else self.angle_deg
        if values is None or other is not None:
            raise ValueError(f"Articulation of kind {self.kind!r} needs exactly "
                             f"{'angle_deg' if self.kind == 'rotation' else 'displacement_m'}")
        for name in ("interpolated", "inliers", "iou", "axis_lines_px", "part_boxes_px"):
            if getattr(self, name) is not None and len(getattr(self, name)) != n:
                raise ValueError(f"Articulation.{name} must have one entry per frame ({n}). "
                                 f"Got {len(getattr(self, name))}")
        if len(values) != n:
            raise ValueError(f"Articulation values must have one entry per frame ({n}). Got {len(values)}")

    @property
    def type(self) -> MotionType:
        """:attr:`kind` under its result.json name (``"type"``)."""
        return self.kind

    @property
    def values_deg_or_m(self) -> tuple[float, ...]:
        """Per-frame angle in degrees (rotation) or displacement in metres (translation)."""
        return cast(tuple[float, ...], self.angle_deg if self.kind == "rotation" else self.displacement_m)

    @property
    def values(self) -> tuple[float, ...]:
        """Deprecated name of :attr:`values_deg_or_m` (removed in the next release)."""
        warnings.warn("Articulation.values is deprecated; use values_deg_or_m (degrees or metres)",
                      DeprecationWarning, stacklevel=2)
        return self.values_deg_or_m

    @property
    def angles_rad(self) -> NDArray[np.float64]:
        """Per-frame angle in radians (rotation only)."""
        if self.angle_deg is None:
            raise ValueError("a translation articulation has no angles")
        return np.radians(np.asarray(self.angle_deg, dtype=np.float64))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "track_id": self.track_id, "type": self.kind, "axis": self.axis.to_dict(),
            "plane": self.plane.to_dict(), "reference_frame": self.reference_frame,
            "frames": list(self.frames),
            "angle_deg": None if self.angle_deg is None else list(self.angle_deg),
            "displacement_m": None if self.displacement_m is None else list(self.displacement_m),
            "interpolated": list(self.interpolated), "inliers": list(self.inliers), "iou": list(self.iou),
            "axis_lines_px": [None if a is None else list(a) for a in self.axis_lines_px],
            "moving_frames": None if self.moving_frames is None else list(self.moving_frames),
            "fit": self.fit.to_dict(), "confidence": self.confidence, "source": self.source,
            "method": self.method,
            "part_outline_px": None if self.part_outline_px is None else [list(p) for p in self.part_outline_px],
            "part_boxes_px": None if self.part_boxes_px is None else [None if b is None else list(b)
                                                                      for b in self.part_boxes_px],
            "up_direction": None if self.up_direction is None else list(self.up_direction),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Articulation:
        """Inverse of :meth:`to_dict`."""
        try:
            mv = d.get("moving_frames")
            return cls(
                track_id=int(d["track_id"]), kind=_kind(d["type"], "type"),
                axis=Axis3D.from_dict(d["axis"]), plane=Plane.from_dict(d["plane"]),
                reference_frame=int(d["reference_frame"]),
                frames=tuple(int(f) for f in d["frames"]),
                angle_deg=_opt(d.get("angle_deg"), lambda v: _floats(v, None, "angle_deg")),
                displacement_m=_opt(d.get("displacement_m"), lambda v: _floats(v, None, "displacement_m")),
                interpolated=tuple(bool(x) for x in d["interpolated"]),
                inliers=tuple(bool(x) for x in d["inliers"]),
                iou=tuple(float(x) for x in d["iou"]),
                axis_lines_px=tuple(None if a is None else cast(Box, _floats(a, 4, "axis_lines_px"))
                                    for a in d["axis_lines_px"]),
                moving_frames=None if mv is None else (int(mv[0]), int(mv[1])),
                fit=FitStats.from_dict(d["fit"]), confidence=float(d["confidence"]),
                source=cast(ArticulationSource, d.get("source", "detector")),
                method=cast("ArticulationMethod | None", d.get("method")),
                part_outline_px=_opt(d.get("part_outline_px"), lambda v: tuple(
                    cast(tuple[float, float], _floats(p, 2, "part_outline_px")) for p in v)),
                part_boxes_px=_opt(d.get("part_boxes_px"), lambda v: tuple(
                    None if b is None else cast(Box, _floats(b, 4, "part_boxes_px")) for b in v)),
                up_direction=_opt(d.get("up_direction"), lambda v: cast(
                    tuple[float, float, float], _floats(v, 3, "up_direction"))),
            )
        except KeyError as exc:
            raise SchemaError(f"articulation: missing field {exc.args[0]!r}") from exc
        except ValueError as exc:
            raise SchemaError(f"articulation: {exc}") from exc


# --------------------------------------------------------------------------------------------- video
@dataclass(frozen=True, slots=True, kw_only=True)
class VideoInfo:
    """What was analysed.

    Attributes:
        source: path or name of the input.
        width: frame width in pixels.
        height: frame height in pixels.
        fps: the container's average frame rate (frames per second), 0 when unknown (images).
        frame_indices: the analysed frames' indices, increasing.
        timestamps_s: the analysed frames' timestamps in seconds.
    """

    source: str
    width: int
    height: int
    fps: float
    frame_indices: tuple[int, ...]
    timestamps_s: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.frame_indices) != len(self.timestamps_s):
            raise ValueError("VideoInfo.frame_indices and timestamps_s must have the same length")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"source": self.source, "width": self.width, "height": self.height, "fps": self.fps,
                "frame_indices": list(self.frame_indices), "timestamps_s": list(self.timestamps_s)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VideoInfo:
        """Inverse of :meth:`to_dict`."""
        return cls(source=str(d["source"]), width=int(d["width"]), height=int(d["height"]), fps=float(d["fps"]),
                   frame_indices=tuple(int(i) for i in d["frame_indices"]),
                   timestamps_s=tuple(float(t) for t in d["timestamps_s"]))


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoResult:
    """Everything arti3d found in one video: the content of ``result.json``.

    Attributes:
        video: what was analysed.
        camera: the intrinsics used (the video's own pixels).
        detections: per analysed frame (aligned with ``video.frame_indices``), its detections.
        tracks: tracks built from the detections.
        articulations: accepted articulations.
        config: the settings that produced the result (JSON-ready).
        schema_version: version of the JSON layout; a loaded file of an older 1.x version is upgraded to
            :data:`SCHEMA_VERSION` (the module docstring lists what each version added).
    """

    video: VideoInfo
    camera: Camera
    detections: tuple[tuple[FrameDetection, ...], ...]
    tracks: tuple[Track, ...] = ()
    articulations: tuple[Articulation, ...] = ()
    config: dict[str, Any] = field(default_factory=dict, hash=False, compare=True)
    schema_version: str = SCHEMA_VERSION

    def __post_init__(self) -> None:
        if len(self.detections) != len(self.video.frame_indices):
            raise ValueError(f"VideoResult.detections must have one list per analysed frame "
                             f"({len(self.video.frame_indices)}). Got {len(self.detections)}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict following ``result-v1.schema.json``."""
        return {
            "schema_version": self.schema_version,
            "video": self.video.to_dict(),
            "camera": self.camera.to_dict(),
            "detections": [[d.to_dict() for d in frame] for frame in self.detections],
            "tracks": [t.to_dict() for t in self.tracks],
            "articulations": [a.to_dict() for a in self.articulations],
            "config": self.config,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VideoResult:
        """Inverse of :meth:`to_dict` (validates against the schema first; older 1.x layouts are upgraded)."""
        validate_result_dict(d)
        return cls(
            video=VideoInfo.from_dict(d["video"]), camera=Camera.from_dict(d["camera"]),
            detections=tuple(tuple(FrameDetection.from_dict(x) for x in frame) for frame in d["detections"]),
            tracks=tuple(Track.from_dict(t) for t in d["tracks"]),
            articulations=tuple(Articulation.from_dict(a) for a in d["articulations"]),
            config=dict(d.get("config", {})), schema_version=SCHEMA_VERSION,
        )

    def save(self, path: str | Path) -> Path:
        """Write ``result.json`` atomically (strict JSON; the same result gives the same bytes)."""
        return write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> VideoResult:
        """Read a ``result.json``; raises :class:`SchemaError` naming the file on any problem."""
        p = Path(path)
        try:
            data = load_json_document(p, "result file")
        except InputError as exc:
            raise SchemaError(str(exc)) from None
        try:
            return cls.from_dict(data)
        except SchemaError as exc:
            raise SchemaError(f"{p}: {exc}") from exc


@cache
def load_schema() -> dict[str, Any]:
    """The packaged JSON Schema of ``result.json`` (version :data:`SCHEMA_VERSION`)."""
    text = resources.files("arti3d").joinpath("schema/result-v1.schema.json").read_text(encoding="utf-8")
    return cast(dict[str, Any], json.loads(text))


def validate_result_dict(data: Any) -> None:
    """Raise :class:`SchemaError` (with the JSON path of the first problem) if ``data`` breaks the schema."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(load_schema())
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        where = "/".join(str(p) for p in err.absolute_path) or "<root>"
        raise SchemaError(f"result does not follow schema v{SCHEMA_VERSION} at {where}: {err.message}")
