"""The demo's verdict: one pass/fail line per measure, each against a tolerance stated here with its reason.

The tolerances are the evaluation toolkit's own thresholds (the looser of its two levels), never values picked
to make a particular model pass:

* synthetic clip (exact 3D ground truth, :mod:`arti3d.eval.metrics3d`): the found type is the true one; the
  axis direction within 10 deg and the hinge within 0.10 m of the true one (the 10 deg / 10 cm levels of the 3D
  table); the angle RMSE within 10 deg (or the displacement RMSE within 0.10 m); the moving window's IoU with
  the true one and the share of the true articulation's frames the found one spans both >= 0.5 (the RMSE is
  computed only where both exist: a result that covers a third of the motion can have a small RMSE); no false
  articulation.
* real clip (a 2D annotation, :mod:`arti3d.eval.realvideo`): the most confident articulation has the annotated
  type; on at least half of the annotated frames its box of the part (where its fitted model puts the part,
  ``Articulation.part_boxes_px``) overlaps the annotated one with IoU >= 0.5 (the paper's detection
  criterion) and its re-projected axis scores EA >= 0.5 (the paper's +axis criterion; a translation axis
  within 20 deg, as the strict protocol asks of direction-only annotations); its moving window overlaps the
  annotated one with IoU >= 0.5. A frame the articulation does not cover counts as a miss.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arti3d.eval.ea_score import ea_score, gt_segment, segment_angle_rad
from arti3d.eval.ground_truth import gt_part_from_segment
from arti3d.eval.matching import MatchConfig
from arti3d.eval.metrics3d import (
    ANGLE_THRESHOLDS_DEG,
    DISTANCE_THRESHOLDS_M,
    MOVING_IOU_MIN,
    ArticulationErrors,
    track_boxes,
)
from arti3d.eval.realvideo import RealVideoClip
from arti3d.geometry.boxes import box_iou
from arti3d.results import Articulation, VideoResult

__all__ = ["AXIS_DIRECTION_MAX_DEG", "AXIS_POSITION_MAX_M", "COVERAGE_MIN", "DISPLACEMENT_RMSE_MAX_M", "EA_MIN",
           "FRAME_FRACTION_MIN", "IOU_MIN", "RMSE_MAX_DEG", "Check", "real_checks", "synthetic_checks"]

AXIS_DIRECTION_MAX_DEG = ANGLE_THRESHOLDS_DEG[-1]
AXIS_POSITION_MAX_M = DISTANCE_THRESHOLDS_M[-1]
RMSE_MAX_DEG = ANGLE_THRESHOLDS_DEG[-1]
DISPLACEMENT_RMSE_MAX_M = DISTANCE_THRESHOLDS_M[-1]
COVERAGE_MIN = MOVING_IOU_MIN
#: The paper's criteria: box IoU and EA-score above 0.5; the strict protocol's direction tolerance.
IOU_MIN = 0.5
EA_MIN = 0.5
DIRECTION_MAX_DEG = MatchConfig().direction_max_deg
#: Share of the annotated frames on which the box and the axis must be right.
FRAME_FRACTION_MIN = 0.5


@dataclass(frozen=True, slots=True, kw_only=True)
class Check:
    """One line of a verdict."""

    measure: str
    value: str
    tolerance: str
    passed: bool


def _fmt(value: float | None, unit: str, digits: int) -> str:
    return "missed" if value is None else f"{value + 0.0:.{digits}f}{(' ' + unit) if unit else ''}"


def _at_most(measure: str, value: float | None, limit: float, unit: str, digits: int) -> Check:
    return Check(measure=measure, value=_fmt(value, unit, digits),
                 tolerance=f"<= {limit:g}{' ' + unit if unit else ''}", passed=value is not None and value <= limit)


def _at_least(measure: str, value: float | None, limit: float, digits: int = 2) -> Check:
    return Check(measure=measure, value=_fmt(value, "", digits), tolerance=f">= {limit:g}",
                 passed=value is not None and value >= limit)


def _coverage(gt: Articulation, pred: Articulation | None) -> float | None:
    if pred is None:
        return None
    covered = set(gt.frames) & set(range(pred.frames[0], pred.frames[-1] + 1))
    return len(covered) / max(1, len(gt.frames))


def synthetic_checks(errors: ArticulationErrors, gt: Articulation, pred: Articulation | None,
                     false_articulations: int) -> list[Check]:
    """The verdict on the synthetic clip's articulation (see the module docstring)."""
    found = errors.pred_kind
    checks = [Check(measure="type", value=found or "missed", tolerance=f"= {errors.kind}", passed=found == errors.kind),
              _at_most("axis direction error", errors.axis_direction_deg, AXIS_DIRECTION_MAX_DEG, "deg", 1)]
    if errors.kind == "rotation":
        checks += [_at_most("hinge position error", errors.axis_position_m, AXIS_POSITION_MAX_M, "m", 3),
                   _at_most("angle RMSE (common frames)", errors.angle_rmse_deg, RMSE_MAX_DEG, "deg", 1)]
    else:
        checks.append(_at_most("displacement RMSE (common frames)", errors.displacement_rmse_m,
                               DISPLACEMENT_RMSE_MAX_M, "m", 3))
    checks += [_at_least("frames covered (share of the true ones)", _coverage(gt, pred), COVERAGE_MIN),
               _at_least("moving window IoU", errors.moving_iou, MOVING_IOU_MIN),
               Check(measure="false articulations", value=str(false_articulations), tolerance="= 0",
                     passed=false_articulations == 0)]
    return checks


def _part_box(result: VideoResult, art: Articulation, frame: int) -> tuple[float, float, float, float] | None:
    """The articulation's box of its part in ``frame``: where its fitted model puts the part
    (``Articulation.part_boxes_px``), else (files without it) its track's detection box."""
    if art.part_boxes_px is not None:
        return art.part_boxes_px[art.frames.index(frame)] if frame in art.frames else None
    return track_boxes(result, art.track_id).get(frame)


def _line_angle_deg(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    d = abs(segment_angle_rad(a) - segment_angle_rad(b)) % math.pi
    return math.degrees(min(d, math.pi - d))


def _interval_iou(a: tuple[int, int] | None, b: tuple[int, int]) -> float:
    if a is None:
        return 0.0
    inter = max(0, min(a[1], b[1]) - max(a[0], b[0]) + 1)
    return inter / (max(a[1], b[1]) - min(a[0], b[0]) + 1)


def real_checks(clip: RealVideoClip, result: VideoResult) -> list[Check]:
    """The verdict on the real clip against its 2D annotation (see the module docstring)."""
    arts = sorted(result.articulations, key=lambda a: -a.confidence)
    art = arts[0] if arts else None
    positives = [f for f in clip.frames if f.positive and f.box_xyxy_px is not None]
    boxes_ok = axes_ok = 0
    for f in positives:
        box = None if art is None else _part_box(result, art, f.index)
        if box is not None and box_iou(np.asarray(box), np.asarray(f.box_xyxy_px)) >= IOU_MIN:
            boxes_ok += 1
        if art is None or art.kind != clip.kind or f.axis_px is None or f.index not in art.frames:
            continue
        line = art.axis_lines_px[art.frames.index(f.index)]
        if line is None:
            continue
        if clip.kind == "rotation":
            part = gt_part_from_segment(clip.kind, f.box_xyxy_px, f.axis_px)  # type: ignore[arg-type]
            truth = gt_segment(part, "strict", clip.width, clip.height)
            ok = truth is not None and ea_score(line, truth, max(clip.width, clip.height)).ea >= EA_MIN
        else:
            ok = _line_angle_deg(line, f.axis_px) <= DIRECTION_MAX_DEG
        axes_ok += int(ok)
    n = max(1, len(positives))
    axis_rule = f"EA >= {EA_MIN:g}" if clip.kind == "rotation" else f"within {DIRECTION_MAX_DEG:g} deg"
    return [
        Check(measure="type (most confident articulation)", value=art.kind if art else "missed",
              tolerance=f"= {clip.kind}", passed=art is not None and art.kind == clip.kind),
        Check(measure=f"box IoU >= {IOU_MIN:g} on annotated frames", value=f"{boxes_ok}/{len(positives)}",
              tolerance=f">= {FRAME_FRACTION_MIN:.0%}", passed=boxes_ok / n >= FRAME_FRACTION_MIN),
        Check(measure=f"axis {axis_rule} on annotated frames", value=f"{axes_ok}/{len(positives)}",
              tolerance=f">= {FRAME_FRACTION_MIN:.0%}", passed=axes_ok / n >= FRAME_FRACTION_MIN),
        _at_least("moving window IoU", None if art is None else _interval_iou(art.moving_frames, clip.motion_window),
                  MOVING_IOU_MIN),
    ]
