"""EA-score between two 2D axis lines (spec section 6.3). Frame: image pixels (u right, v down).

Both lines are full-image segments (x1, y1, x2, y2). With the segment's angle
a = -pi/2 if x1 == x2 else arctan((y1 - y2) / (x1 - x2)) (so a in [-pi/2, pi/2)), the angular
difference d = min(|a_p - a_g|, pi - |a_p - a_g|) and the distance D between the segments' midpoints:

    S_A = max(0, 1 - d / (pi / 2))^2,   S_E = max(0, 1 - D / N)^2,   EA = S_A * S_E,

with N = max(W, H) (640 at 640x480). A degenerate predicted segment (both ends equal) scores 0.

Two ways to turn an axis into a segment, one per protocol:

* ``official``: :func:`arti3d.geometry.axis2d.decode_axis_official`, the authors' integer decoder
  (truncated coordinates, (0, 0, 1, 1) for a line that misses the image), with q = offset_px / 100 for
  a rotation axis and offset 0 for a translation axis (line through the box centre).
* ``strict``: :func:`arti3d.geometry.axis2d.axis_line_in_image`, the exact float line clipped to the
  image; a line that misses the image (or has no direction) has no segment and scores 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, cast

from numpy.typing import ArrayLike

from arti3d.eval.ground_truth import GtPart
from arti3d.geometry.axis2d import OFFSET_SCALE_PX, axis_line_in_image, decode_axis_official
from arti3d.results import FrameDetection, MotionType

__all__ = ["EaScore", "Protocol", "ea_score", "gt_segment", "pred_segment", "segment_angle_rad"]

Protocol = Literal["strict", "official"]
Segment = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class EaScore:
    """EA-score and its two factors, all in [0, 1]."""

    ea: float
    sa: float
    se: float


def segment_angle_rad(segment: ArrayLike) -> float:
    """The official line angle in [-pi/2, pi/2) of a segment (x1, y1, x2, y2)."""
    x1, y1, x2, y2 = (float(v) for v in cast("Sequence[float]", segment))
    if x1 == x2:
        return -math.pi / 2
    return math.atan((y1 - y2) / (x1 - x2))


def ea_score(pred_segment_px: ArrayLike, gt_segment_px: ArrayLike, norm_px: float = 640.0) -> EaScore:
    """EA-score of a predicted against a ground-truth segment (x1, y1, x2, y2), spec 6.3.

    Args:
        pred_segment_px, gt_segment_px: full-image segments in pixels.
        norm_px: midpoint-distance normaliser, max(W, H) of the image (640 at 640x480).

    >>> s = ea_score((122, 0, 138, 479), (118, 0, 132, 479))
    >>> round(s.ea, 6), round(s.sa, 6), round(s.se, 6)
    (0.979215, 0.994696, 0.984436)
    """
    px1, py1, px2, py2 = (float(v) for v in cast("Sequence[float]", pred_segment_px))
    gx1, gy1, gx2, gy2 = (float(v) for v in cast("Sequence[float]", gt_segment_px))
    if px1 == px2 and py1 == py2:
        return EaScore(0.0, 0.0, 0.0)
    diff = abs(segment_angle_rad((px1, py1, px2, py2)) - segment_angle_rad((gx1, gy1, gx2, gy2)))
    delta = min(diff, math.pi - diff)
    sa = max(0.0, 1.0 - delta / (math.pi / 2)) ** 2
    dist = math.hypot((px1 + px2) / 2 - (gx1 + gx2) / 2, (py1 + py2) / 2 - (gy1 + gy2) / 2)
    se = max(0.0, 1.0 - dist / norm_px) ** 2
    return EaScore(sa * se, sa, se)


def _official(s: float, c: float, q: float, center: tuple[float, float], width: int, height: int) -> Segment:
    x1, y1, x2, y2 = decode_axis_official(s, c, q, center, width, height)
    return (float(x1), float(y1), float(x2), float(y2))


def _strict(s: float, c: float, offset_px: float, center: tuple[float, float], width: int,
            height: int) -> Segment | None:
    if s == 0.0 and c == 0.0:
        return None
    line = axis_line_in_image(s, c, offset_px, center, width, height)
    return None if line is None else (float(line[0]), float(line[1]), float(line[2]), float(line[3]))


def pred_segment(det: FrameDetection, kind: MotionType, protocol: Protocol, width: int,
                 height: int) -> Segment | None:
    """The predicted ``kind`` axis of ``det`` as a full-image segment, or None when it has none."""
    params: tuple[float, ...] | None = det.rotation_axis if kind == "rotation" else det.translation_axis
    if params is None:
        return None
    cx, cy = (float(v) for v in det.center_px)
    offset_px = params[2] if kind == "rotation" else 0.0
    if protocol == "official":
        return _official(params[0], params[1], offset_px / OFFSET_SCALE_PX, (cx, cy), width, height)
    return _strict(params[0], params[1], offset_px, (cx, cy), width, height)


def gt_segment(part: GtPart, protocol: Protocol, width: int, height: int) -> Segment | None:
    """The ground-truth axis of ``part`` (of its own kind) as a full-image segment, or None when not
    annotated. The official protocol decodes the authors' own encoding of the annotation."""
    center = part.center_px
    if protocol == "official":
        if part.kind == "rotation":
            q = part.official_rotation_axis
            return None if q is None else _official(q[0], q[1], q[2], center, width, height)
        t = part.official_translation_axis
        return None if t is None else _official(t[0], t[1], 0.0, center, width, height)
    if part.kind == "rotation":
        r = part.rotation_axis
        return None if r is None else _strict(r[0], r[1], r[2], center, width, height)
    tr = part.translation_axis
    return None if tr is None else _strict(tr[0], tr[1], 0.0, center, width, height)
