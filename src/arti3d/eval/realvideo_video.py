"""Video-level scores of one :class:`~arti3d.results.VideoResult` against its realvideo annotation (issue 12).

Frame: each video's own pixels (u right, v down) and frame indices (``arti3d.conventions``); angles in degrees.
Where :mod:`arti3d.eval.realvideo` scores per-frame *detections* (AP, AUROC), this scores the *articulations*
of a result, the answer a user reads:

* **type**: the kind of the most confident articulation (highest ``confidence``; ties: the first) equals the
  annotated ``type``; no articulation is a miss.
* **moving window**: the temporal IoU of the inclusive frame ranges ``moving_frames`` and ``motion_window``,
  best over the articulations of the annotated type (0 when there is none, or it never moves); a success is
  IoU >= ``VideoScoreConfig.window_iou_min`` (0.5).
* **axis**: the *scored articulation* is the right-type articulation with the best moving-window IoU (ties:
  the more confident). At each positive annotated frame its re-projected 2D axis (``axis_lines_px`` at that
  frame) is compared with the annotated one; a frame the articulation does not cover (or where its line
  leaves the image) is a miss, and so is every frame when no articulation has the right type. With stride
  k > 1 the line of the nearest covered frame within k // 2 frames stands for an annotated frame.

  - rotation: EA-score (:func:`arti3d.eval.ea_score.ea_score`) >= ``ea_min`` (0.5) on border-to-border
    lines at 640x480, the convention of the strict protocol (``MatchConfig.ea_size_px``): both segments are
    mapped from their video's pixels onto a 640x480 image, extended to its border
    (:func:`arti3d.geometry.axis2d.axis_line_in_image`) and scored with the midpoint normaliser 640.
  - translation: the annotation gives a direction (box centre -> pull-out direction); a result line is an
    undirected segment, so the error is the smaller angle between the two *lines* (sign-free, in [0, 90]
    deg), measured in the video's own pixels as the strict protocol does for ``direction_only`` parts; a hit
    is an error <= ``direction_max_deg`` (20 deg). The sign of the 3D axis is not used: which way is
    "positive" is a convention of the fit (``arti3d.articulate.articulation``), not an image fact.
* **box**: at each positive annotated frame with a box, the scored articulation's box of its part
  (``Articulation.part_boxes_px``: where its fitted model puts the part) is a hit when its IoU with the
  annotated box is >= ``box_iou_min`` (0.5, the paper's detection criterion); its track's detection box in that
  frame is scored alike for comparison (``detection_iou``: what the detector alone says). Frames without a
  box, and results without ``part_boxes_px`` (files before schema 1.2), are misses for the model's box.
* **negatives**: each scored negative frame (``positive: false``, negatives inside ``unannotated_motion``
  already dropped by the reader) is *covered* when any articulation's ``moving_frames`` contains it.

:func:`summarize_video_scores` adds these up over clips against the issue's targets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from arti3d.datasets.realvideo import RealVideoClip
from arti3d.eval.ea_score import ea_score, segment_angle_rad
from arti3d.eval.metrics3d import track_boxes
from arti3d.geometry.axis2d import axis_line_in_image
from arti3d.geometry.boxes import box_iou
from arti3d.results import MOTION_TYPES, Articulation, MotionType, VideoResult

__all__ = ["FrameAxisScore", "FrameBoxScore", "VideoScore", "VideoScoreConfig", "interval_iou",
           "line_direction_error_deg", "rotation_axis_ea", "score_video", "summarize_video_scores"]

Segment = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoScoreConfig:
    """Thresholds of the video-level scores (the issue's; see the module docstring)."""

    window_iou_min: float = 0.5
    """A moving window is found when its temporal IoU with the annotated one is at least this."""
    ea_min: float = 0.5
    """A rotation axis frame is a hit when its EA-score is at least this."""
    ea_size_px: tuple[int, int] = (640, 480)
    """(W, H) in pixels of the image both rotation axes are mapped onto for the EA-score."""
    direction_max_deg: float = 20.0
    """A translation axis frame is a hit when the line angle error is at most this (degrees)."""
    box_iou_min: float = 0.5
    """A part box is a hit when its IoU with the annotated box is at least this."""

    def __post_init__(self) -> None:
        for name in ("window_iou_min", "ea_min", "box_iou_min"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"VideoScoreConfig.{name} must be in [0, 1]. Got {value}")
        if not 0.0 <= self.direction_max_deg <= 90.0:
            raise ValueError(f"VideoScoreConfig.direction_max_deg must be in [0, 90]. Got {self.direction_max_deg}")
        size = self.ea_size_px
        if not (len(size) == 2 and all(isinstance(v, int) and v > 1 for v in size)):
            raise ValueError(f"VideoScoreConfig.ea_size_px must be two integers > 1 (W, H). Got {size!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameAxisScore:
    """The scored articulation's axis at one positive annotated frame.

    Attributes:
        frame_index: the annotated frame.
        ea: rotation: the EA-score at 640x480 (None: no line there, a miss); translation: None.
        direction_error_deg: translation: the line angle error in degrees (None: no line); rotation: None.
        hit: the frame passes (EA >= ``ea_min`` or error <= ``direction_max_deg``).
    """

    frame_index: int
    ea: float | None
    direction_error_deg: float | None
    hit: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameBoxScore:
    """The scored articulation's box of its part at one positive annotated frame with a box.

    Attributes:
        frame_index: the annotated frame.
        iou: IoU of the articulation's model box (``part_boxes_px``) with the annotated box (None: no box).
        detection_iou: IoU of its track's detection box in that frame (None: the track has no detection there).
        hit: ``iou >= box_iou_min``.
        detection_hit: ``detection_iou >= box_iou_min``.
    """

    frame_index: int
    iou: float | None
    detection_iou: float | None
    hit: bool
    detection_hit: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoScore:
    """Every video-level number of one clip.

    Attributes:
        clip: the clip's name.
        kind: the annotated type.
        articulations: how many articulations the result has.
        top_kind: the most confident articulation's kind (None: no articulation).
        top_confidence: its confidence.
        type_ok: ``top_kind == kind``.
        window_iou: best moving-window IoU over the right-type articulations (0 when there is none).
        window_ok: ``window_iou >= window_iou_min``.
        scored_track_id: the track of the articulation whose axis is scored (None: no right-type one).
        scored_moving_frames: its ``moving_frames``.
        axis_frames: one score per positive annotated frame, increasing index.
        negative_frames: the scored negative frames.
        negatives_covered: those inside some articulation's ``moving_frames``.
        box_frames: one box score per positive annotated frame with a box, increasing index.
    """

    clip: str
    kind: MotionType
    articulations: int
    top_kind: MotionType | None
    top_confidence: float | None
    type_ok: bool
    window_iou: float
    window_ok: bool
    scored_track_id: int | None
    scored_moving_frames: tuple[int, int] | None
    axis_frames: tuple[FrameAxisScore, ...]
    negative_frames: tuple[int, ...]
    negatives_covered: tuple[int, ...]
    box_frames: tuple[FrameBoxScore, ...] = ()

    @property
    def axis_hits(self) -> int:
        """Positive annotated frames whose axis is right."""
        return sum(f.hit for f in self.axis_frames)

    @property
    def box_hits(self) -> int:
        """Positive annotated frames whose model box of the part is right."""
        return sum(f.hit for f in self.box_frames)

    @property
    def detection_box_hits(self) -> int:
        """Positive annotated frames whose track detection box is right (``box_iou_min`` alike)."""
        return sum(f.detection_hit for f in self.box_frames)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (the fields, plus ``axis_hits``, ``box_hits`` and ``detection_box_hits``)."""
        return {**asdict(self), "axis_hits": self.axis_hits, "box_hits": self.box_hits,
                "detection_box_hits": self.detection_box_hits}


def interval_iou(a: tuple[int, int] | None, b: tuple[int, int] | None) -> float:
    """Temporal IoU of two inclusive frame ranges (first, last); 0 when either is None.

    >>> interval_iou((0, 9), (5, 14)), interval_iou((3, 3), (3, 3)), interval_iou(None, (0, 1))
    (0.3333333333333333, 1.0, 0.0)
    """
    if a is None or b is None:
        return 0.0
    inter = max(0, min(a[1], b[1]) - max(a[0], b[0]) + 1)
    union = (a[1] - a[0] + 1) + (b[1] - b[0] + 1) - inter
    return inter / union if union > 0 else 0.0


def _border_line(segment: Segment, sx: float, sy: float, size: tuple[int, int]) -> Segment | None:
    """The line through ``segment`` scaled by (sx, sy), clipped to a ``size`` image; None if degenerate or
    outside."""
    x1, y1, x2, y2 = segment[0] * sx, segment[1] * sy, segment[2] * sx, segment[3] * sy
    length = math.hypot(x2 - x1, y2 - y1)
    if length == 0.0 or not math.isfinite(length):
        return None
    # axis_line_in_image walks along (-sin t, cos t) from the foot point: that is (dx, dy) here
    line = axis_line_in_image(-(x2 - x1) / length, (y2 - y1) / length, 0.0, (x1, y1), size[0], size[1])
    return None if line is None else (float(line[0]), float(line[1]), float(line[2]), float(line[3]))


def rotation_axis_ea(pred_segment_px: Segment, pred_size: tuple[int, int], gt_segment_px: Segment,
                     gt_size: tuple[int, int], ea_size_px: tuple[int, int] = (640, 480)) -> float:
    """EA-score of two axis segments given in their images' pixels (sizes (W, H)), both mapped onto an
    ``ea_size_px`` image and extended to its border; 0 when either line misses that image.

    >>> round(rotation_axis_ea((244, 0, 276, 719), (1280, 720), (118, 0, 132, 479), (640, 480)), 6)
    0.979261
    """
    w, h = ea_size_px
    pred = _border_line(pred_segment_px, w / pred_size[0], h / pred_size[1], ea_size_px)
    gt = _border_line(gt_segment_px, w / gt_size[0], h / gt_size[1], ea_size_px)
    if pred is None or gt is None:
        return 0.0
    return ea_score(pred, gt, float(max(w, h))).ea


def line_direction_error_deg(a: Segment, b: Segment) -> float:
    """Angle in [0, 90] degrees between the lines through two segments (x1, y1, x2, y2), sign-free.

    >>> line_direction_error_deg((0, 0, 10, 0), (5, 5, -5, 5))
    0.0
    >>> round(line_direction_error_deg((0, 0, 1, 1), (0, 0, 0, 1)), 6)
    45.0
    """
    d = abs(segment_angle_rad(a) - segment_angle_rad(b)) % math.pi
    return math.degrees(min(d, math.pi - d))


def _stride(result: VideoResult) -> int:
    steps = np.diff(np.asarray(result.video.frame_indices, dtype=np.int64))
    steps = steps[steps > 0]
    return int(steps.min()) if steps.size else 1


def _nearest(frames: Sequence[int], values: Sequence[Segment | None], frame: int, tolerance: int) -> Segment | None:
    """The value at ``frame``, or at the nearest of ``frames`` within ``tolerance``; None if none."""
    best: tuple[int, Segment | None] | None = None
    for f, value in zip(frames, values, strict=True):
        gap = abs(f - frame)
        if gap <= tolerance and (best is None or gap < best[0]):
            best = (gap, value)
    return None if best is None or best[1] is None else tuple(float(v) for v in best[1])  # type: ignore[return-value]


def _line_at(art: Articulation, frame: int, tolerance: int) -> Segment | None:
    """``art``'s axis line at ``frame``, or at the nearest covered frame within ``tolerance``; None if none."""
    return _nearest(art.frames, art.axis_lines_px, frame, tolerance)


def _axis_frames(clip: RealVideoClip, result: VideoResult, art: Articulation | None,
                 cfg: VideoScoreConfig) -> list[FrameAxisScore]:
    tolerance = _stride(result) // 2
    size_pred = (result.video.width, result.video.height)
    out = []
    for f in clip.frames:
        if not f.positive or f.axis_px is None:
            continue
        line = None if art is None else _line_at(art, f.index, tolerance)
        if clip.kind == "rotation":
            ea = None if line is None else rotation_axis_ea(line, size_pred, f.axis_px, (clip.width, clip.height),
                                                            cfg.ea_size_px)
            out.append(FrameAxisScore(frame_index=f.index, ea=ea, direction_error_deg=None,
                                      hit=ea is not None and ea >= cfg.ea_min))
        else:
            err = None if line is None else line_direction_error_deg(line, f.axis_px)
            out.append(FrameAxisScore(frame_index=f.index, ea=None, direction_error_deg=err,
                                      hit=err is not None and err <= cfg.direction_max_deg))
    return out


def _box_frames(clip: RealVideoClip, result: VideoResult, art: Articulation | None,
                cfg: VideoScoreConfig) -> list[FrameBoxScore]:
    tolerance = _stride(result) // 2
    sx, sy = clip.width / result.video.width, clip.height / result.video.height
    detected = {} if art is None else track_boxes(result, art.track_id)

    def scaled(box: Segment | None) -> Segment | None:
        return None if box is None else (box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy)

    out = []
    for f in clip.frames:
        if not f.positive or f.box_xyxy_px is None:
            continue
        truth = tuple(float(v) for v in f.box_xyxy_px)
        model = None if art is None or art.part_boxes_px is None else scaled(
            _nearest(art.frames, art.part_boxes_px, f.index, tolerance))
        det = scaled(_nearest(list(detected), list(detected.values()), f.index, tolerance))
        iou = None if model is None else float(box_iou(np.array([model]), np.array([truth]))[0, 0])
        det_iou = None if det is None else float(box_iou(np.array([det]), np.array([truth]))[0, 0])
        out.append(FrameBoxScore(frame_index=f.index, iou=iou, detection_iou=det_iou,
                                 hit=iou is not None and iou >= cfg.box_iou_min,
                                 detection_hit=det_iou is not None and det_iou >= cfg.box_iou_min))
    return out


def score_video(clip: RealVideoClip, result: VideoResult, config: VideoScoreConfig | None = None) -> VideoScore:
    """The video-level scores of ``result`` (one analysed video) against ``clip`` (module docstring)."""
    cfg = config or VideoScoreConfig()
    arts = list(result.articulations)
    top = max(arts, key=lambda a: a.confidence, default=None)  # max keeps the first of equal confidences
    right = [a for a in arts if a.kind == clip.kind]
    scored = max(right, key=lambda a: (interval_iou(a.moving_frames, clip.motion_window), a.confidence),
                 default=None)
    window_iou = 0.0 if scored is None else interval_iou(scored.moving_frames, clip.motion_window)
    negatives = tuple(f.index for f in clip.frames if not f.positive)
    covered = tuple(i for i in negatives
                    if any(a.moving_frames is not None and a.moving_frames[0] <= i <= a.moving_frames[1]
                           for a in arts))
    return VideoScore(
        clip=clip.name, kind=clip.kind, articulations=len(arts), top_kind=None if top is None else top.kind,
        top_confidence=None if top is None else float(top.confidence),
        type_ok=top is not None and top.kind == clip.kind, window_iou=window_iou,
        window_ok=scored is not None and window_iou >= cfg.window_iou_min,
        scored_track_id=None if scored is None else scored.track_id,
        scored_moving_frames=None if scored is None else scored.moving_frames,
        axis_frames=tuple(_axis_frames(clip, result, scored, cfg)), negative_frames=negatives,
        negatives_covered=covered, box_frames=tuple(_box_frames(clip, result, scored, cfg)))


def summarize_video_scores(scores: Sequence[VideoScore]) -> dict[str, Any]:
    """Totals over clips: ``{"videos", "type_ok", "window_ok", "window_iou_mean", "axis": {kind: {"hits",
    "frames", "fraction"}}, "boxes": {"hits", "detection_hits", "frames"}, "negatives", "negatives_covered"}``
    (fraction None where a kind has no frames)."""
    axis: dict[str, dict[str, Any]] = {}
    for kind in MOTION_TYPES:
        frames = [f for s in scores if s.kind == kind for f in s.axis_frames]
        hits = sum(f.hit for f in frames)
        axis[kind] = {"videos": sum(s.kind == kind for s in scores), "hits": hits, "frames": len(frames),
                      "fraction": hits / len(frames) if frames else None}
    return {
        "videos": len(scores),
        "type_ok": sum(s.type_ok for s in scores),
        "window_ok": sum(s.window_ok for s in scores),
        "window_iou_mean": float(np.mean([s.window_iou for s in scores])) if scores else None,
        "axis": axis,
        "boxes": {"hits": sum(s.box_hits for s in scores), "detection_hits": sum(s.detection_box_hits for s in scores),
                  "frames": sum(len(s.box_frames) for s in scores)},
        "negatives": sum(len(s.negative_frames) for s in scores),
        "negatives_covered": sum(len(s.negatives_covered) for s in scores),
    }
