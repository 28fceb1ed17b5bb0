"""3D articulation metrics against ground truth with exact 3D axes (the gt.json files of ``arti3d synth``).

Frame: OpenCV camera frame in metres; angles in degrees in the outputs (``arti3d.conventions``).
The paper could not report these (its ground truth is 2D). Per ground-truth articulation:

* matching: the predicted articulation of the same clip whose track boxes overlap the ground-truth
  track's boxes most (sum of per-frame box IoU over the ground-truth frames); when none overlaps, the
  most confident unmatched one. Each prediction explains at most one ground-truth articulation.
* type accuracy: matched and of the same type (a miss counts as wrong).
* axis direction error: angle between the axis lines, sign-invariant, in degrees.
* axis position error (rotation): mean distance in metres from 11 points of the ground-truth axis "near
  the part" (the stretch onto which the part's box corners, lifted onto its plane, project) to the
  predicted axis line.
* angle / displacement RMSE: over the frames both articulations cover, after flipping the prediction's
  sign when its axis points the other way, with both series taken relative to the first common frame
  (each model picks its own reference state); needs two common frames.
* moving IoU: intersection over union of the inclusive [first, last] moving-frame intervals (both None: 1).

Each summary gives n, mean and median over the articulations where the metric exists, and the fraction
of *all* ground-truth articulations of that type within each threshold (misses and type errors fail).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from arti3d.geometry.boxes import box_iou
from arti3d.geometry.plane import lift_pixels_to_plane
from arti3d.results import MOTION_TYPES, Articulation, MotionType, VideoResult

__all__ = ["ArticulationErrors", "Metrics3D", "articulation_errors", "metrics_3d", "track_boxes"]

#: Thresholds of the summaries: degrees for angles, metres for positions / displacements.
ANGLE_THRESHOLDS_DEG = (5.0, 10.0)
DISTANCE_THRESHOLDS_M = (0.05, 0.10)
MOVING_IOU_MIN = 0.5
Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class ArticulationErrors:
    """The errors of one ground-truth articulation (None where a metric does not apply or was missed)."""

    clip: str
    gt_track_id: int
    kind: MotionType
    pred_track_id: int | None
    pred_kind: MotionType | None
    axis_direction_deg: float | None
    axis_position_m: float | None
    angle_rmse_deg: float | None
    displacement_rmse_m: float | None
    moving_iou: float | None


@dataclass(frozen=True, slots=True, kw_only=True)
class Metrics3D:
    """Summaries of :class:`ArticulationErrors` plus the false articulations."""

    summary: dict[str, object]
    per_articulation: tuple[ArticulationErrors, ...]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"summary": self.summary, "per_articulation": [asdict(e) for e in self.per_articulation]}


def track_boxes(result: VideoResult, track_id: int) -> dict[int, Box]:
    """Frame index -> box of the track ``track_id``'s detection in that frame (empty for an unknown track)."""
    position = {f: i for i, f in enumerate(result.video.frame_indices)}
    for track in result.tracks:
        if track.track_id == track_id:
            return {f: result.detections[position[f]][j].box_xyxy_px
                    for f, j in zip(track.frames, track.detection_indices, strict=True)
                    if f in position and j < len(result.detections[position[f]])}
    return {}


def _overlap(gt_boxes: dict[int, Box], pred_boxes: dict[int, Box]) -> float:
    common = [f for f in gt_boxes if f in pred_boxes]
    if not common:
        return 0.0
    ious = [box_iou(gt_boxes[f], pred_boxes[f])[0, 0] for f in common]
    return float(np.sum(ious)) / max(len(gt_boxes), 1)


def _near_part_points(gt: VideoResult, art: Articulation) -> np.ndarray:
    """(11, 3) points of the ground-truth axis next to the part (see the module docstring)."""
    axis = art.axis
    position = {f: i for i, f in enumerate(gt.video.frame_indices)}
    for f in art.frames:
        for det in gt.detections[position[f]] if f in position else ():
            plane = det.plane or art.plane
            x1, y1, x2, y2 = det.box_xyxy_px
            corners = np.array([[x1, y1], [x2, y1], [x1, y2], [x2, y2], [(x1 + x2) / 2, (y1 + y2) / 2]])
            pts = lift_pixels_to_plane(corners, plane, gt.camera)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts):
                t = (pts - axis.p) @ axis.d
                return axis.p + np.linspace(t.min(), t.max(), 11)[:, None] * axis.d
    return np.repeat(axis.canonical().p[None], 11, axis=0)


def _series_rmse(gt: Articulation, pred: Articulation, sign: float) -> float | None:
    pred_at = dict(zip(pred.frames, pred.values_deg_or_m, strict=True))
    common = [(g, pred_at[f]) for f, g in zip(gt.frames, gt.values_deg_or_m, strict=True) if f in pred_at]
    if len(common) < 2:
        return None
    g = np.array([c[0] for c in common])
    p = sign * np.array([c[1] for c in common])
    err = (p - p[0]) - (g - g[0])
    return float(np.sqrt(np.mean(err**2)))


def _moving_iou(a: tuple[int, int] | None, b: tuple[int, int] | None) -> float:
    if a is None and b is None:
        return 1.0
    if a is None or b is None:
        return 0.0
    inter = max(0, min(a[1], b[1]) - max(a[0], b[0]) + 1)
    union = (a[1] - a[0] + 1) + (b[1] - b[0] + 1) - inter
    return inter / union if union > 0 else 0.0


def _errors(clip: str, gt: VideoResult, art: Articulation, pred: Articulation | None) -> ArticulationErrors:
    none = {"axis_direction_deg": None, "axis_position_m": None, "angle_rmse_deg": None,
            "displacement_rmse_m": None, "moving_iou": None}
    if pred is None:
        return ArticulationErrors(clip=clip, gt_track_id=art.track_id, kind=art.kind, pred_track_id=None,
                                  pred_kind=None, **none)
    values = dict(none, moving_iou=_moving_iou(art.moving_frames, pred.moving_frames))
    if pred.kind == art.kind:
        values["axis_direction_deg"] = art.axis.angle_to_deg(pred.axis)
        sign = -1.0 if float(np.dot(art.axis.d, pred.axis.d)) < 0 else 1.0
        rmse = _series_rmse(art, pred, sign)
        if art.kind == "rotation":
            values["axis_position_m"] = float(np.mean(pred.axis.distance_to(_near_part_points(gt, art))))
            values["angle_rmse_deg"] = rmse
        else:
            values["displacement_rmse_m"] = rmse
    return ArticulationErrors(clip=clip, gt_track_id=art.track_id, kind=art.kind, pred_track_id=pred.track_id,
                              pred_kind=pred.kind, **values)


def articulation_errors(clip: str, gt: VideoResult, pred: VideoResult) -> tuple[list[ArticulationErrors], int]:
    """Errors of every ground-truth articulation of one clip, and the number of unmatched predictions."""
    remaining = sorted(pred.articulations, key=lambda a: -a.confidence)
    out = []
    for art in gt.articulations:
        gt_boxes = track_boxes(gt, art.track_id)
        best, best_overlap = None, 0.0
        for cand in remaining:
            ov = _overlap(gt_boxes, track_boxes(pred, cand.track_id))
            if ov > best_overlap:
                best, best_overlap = cand, ov
        if best is None and remaining:
            best = remaining[0]
        if best is not None:
            remaining.remove(best)
        out.append(_errors(clip, gt, art, best))
    return out, len(remaining)


def _stats(values: list[float | None], n_total: int, thresholds: tuple[float, ...], unit: str,
           higher_is_better: bool = False) -> dict[str, object]:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    out: dict[str, object] = {"n": int(v.size), "mean": float(v.mean()) if v.size else None,
                              "median": float(np.median(v)) if v.size else None}
    for t in thresholds:
        ok = int(np.sum(v >= t)) if higher_is_better else int(np.sum(v <= t))
        key = f"{'at_least' if higher_is_better else 'within'}_{t:g}{unit}"
        out[key] = ok / n_total if n_total else None
    return out


def metrics_3d(pairs: list[tuple[str, VideoResult, VideoResult]]) -> Metrics3D:
    """3D metrics over (clip, ground truth, prediction) triples (see the module docstring)."""
    errors: list[ArticulationErrors] = []
    false_articulations = 0
    negative_clips = negative_with_articulation = 0
    for clip, gt, pred in pairs:
        errs, unmatched = articulation_errors(clip, gt, pred)
        errors.extend(errs)
        false_articulations += unmatched
        if not gt.articulations:
            negative_clips += 1
            negative_with_articulation += int(bool(pred.articulations))
    summary: dict[str, object] = {
        "n_gt": len(errors), "n_matched": sum(e.pred_kind is not None for e in errors),
        "type_accuracy": (sum(e.pred_kind == e.kind for e in errors) / len(errors)) if errors else None,
        "false_articulations": false_articulations, "negative_clips": negative_clips,
        "negative_clips_with_articulation": negative_with_articulation,
    }
    for kind in MOTION_TYPES:
        ek = [e for e in errors if e.kind == kind]
        n = len(ek)
        per: dict[str, object] = {
            "n_gt": n, "type_accuracy": (sum(e.pred_kind == kind for e in ek) / n) if n else None,
            "axis_direction_deg": _stats([e.axis_direction_deg for e in ek], n, ANGLE_THRESHOLDS_DEG, "deg"),
            "moving_iou": _stats([e.moving_iou for e in ek], n, (MOVING_IOU_MIN,), "", higher_is_better=True),
        }
        if kind == "rotation":
            per["axis_position_m"] = _stats([e.axis_position_m for e in ek], n, DISTANCE_THRESHOLDS_M, "m")
            per["angle_rmse_deg"] = _stats([e.angle_rmse_deg for e in ek], n, ANGLE_THRESHOLDS_DEG, "deg")
        else:
            per["displacement_rmse_m"] = _stats([e.displacement_rmse_m for e in ek], n, DISTANCE_THRESHOLDS_M, "m")
        summary[kind] = per
    return Metrics3D(summary=summary, per_articulation=tuple(errors))
