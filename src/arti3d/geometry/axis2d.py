"""2D articulation axes in the image. Frame: pixels (u right, v down), see ``arti3d.conventions``.

The network regresses a rotation axis relative to its box centre as (sin t, cos t, p / 100): t is the
direction of the perpendicular from the box centre to the axis line and p >= 0 its length in pixels,
so that every point x of the line (relative to the centre) satisfies x . (cos t, sin t) = p
(official spec section 2.1). A translation axis is a direction only: the line through the box centre
whose normal is (cos t, sin t), i.e. the motion direction is (-sin t, cos t) up to sign.

Two decoders are provided:

* :func:`decode_axis_official` reproduces the authors' ``angle_offset_to_axis`` bit for bit (integer
  truncation, edge order, degenerate cases; spec section 2.4). Used by the ``official`` evaluation protocol.
* :func:`axis_line_in_image` is the exact float version: the infinite line clipped to the image
  rectangle [0, W-1] x [0, H-1]. Used everywhere else.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "OFFSET_SCALE_PX",
    "axis_line_in_image",
    "decode_axis_official",
    "encode_axis",
    "encode_translation_axis",
    "line_params_from_points",
    "rescale_line",
    "translation_direction_px",
]

#: The offset p is regressed as p / 100 (spec section 2.1; the constant has no other meaning).
OFFSET_SCALE_PX = 100.0


def _sign(x: float) -> float:
    return float(np.sign(x))


def encode_axis(segment_px: ArrayLike, center_px: ArrayLike) -> tuple[float, float, float]:
    """Encode an axis segment (x1, y1, x2, y2) relative to a box centre as (sin t, cos t, p / 100).

    Exactly spec section 2.1. If the line passes through the centre (C = 0) the target is (0, 0, 0).

    >>> [round(x, 7) for x in encode_axis((120, 60, 130, 390), (200, 225))]
    [0.0302891, -0.9995412, 0.7496559]
    """
    x1, y1, x2, y2 = (float(x) for x in np.asarray(segment_px, dtype=np.float64).reshape(4))
    cx, cy = (float(x) for x in np.asarray(center_px, dtype=np.float64).reshape(2))
    if x1 == x2 and y1 == y2:
        raise ValueError(f"axis segment has coincident endpoints. Got {(x1, y1, x2, y2)}")
    x1, y1, x2, y2 = x1 - cx, y1 - cy, x2 - cx, y2 - cy
    a = y1 - y2
    b = x2 - x1
    c = x1 * y2 - x2 * y1
    length = math.hypot(a, b)
    p = abs(c) / length
    s = _sign(c)
    cos_t = -a * s / length
    sin_t = -b * s / length
    return (sin_t, cos_t, p / OFFSET_SCALE_PX)


def encode_translation_axis(segment_px: ArrayLike, center_px: ArrayLike) -> tuple[float, float]:
    """Encode a translation axis as (sin t, cos t) of its line normal, offset ignored (spec section 2.3).

    The sign is ambiguous when the segment passes through the centre; the loss compares doubled angles.
    """
    sin_t, cos_t, _ = encode_axis(segment_px, center_px)
    if sin_t == 0.0 and cos_t == 0.0:
        # The line passes through the centre: take the normal of the segment direction itself.
        x1, y1, x2, y2 = (float(x) for x in np.asarray(segment_px, dtype=np.float64).reshape(4))
        length = math.hypot(x2 - x1, y2 - y1)
        cos_t, sin_t = -(y1 - y2) / length, -(x2 - x1) / length
    return (sin_t, cos_t)


def line_params_from_points(p0: ArrayLike, p1: ArrayLike, center_px: ArrayLike) -> tuple[float, float, float]:
    """(sin t, cos t, p_px) of the line through two points, relative to ``center_px`` (p in pixels)."""
    sin_t, cos_t, q = encode_axis(np.concatenate([np.ravel(p0), np.ravel(p1)]), center_px)
    return (sin_t, cos_t, q * OFFSET_SCALE_PX)


def rescale_line(sin_t: float, cos_t: float, offset_px: float, sx: float, sy: float) -> tuple[float, float, float]:
    """A line x cos t + y sin t = p (relative to a box centre) in pixels A -> the same line in pixels B.

    ``x_A = sx * x_B`` and ``y_A = sy * y_B`` (the box centre maps with the image); returns
    (sin t', cos t', p') with p' >= 0 in pixels B, or (0, 0, 0) when (sin t, cos t) = (0, 0).
    """
    a, b = cos_t * sx, sin_t * sy
    k = math.hypot(a, b)
    if k == 0.0:
        return (0.0, 0.0, 0.0)
    cos_f, sin_f, p_f = a / k, b / k, offset_px / k
    if p_f < 0:
        cos_f, sin_f, p_f = -cos_f, -sin_f, -p_f
    return (sin_f, cos_f, p_f)


def translation_direction_px(sin_t: float, cos_t: float) -> tuple[float, float]:
    """Unit image direction (du, dv) of a translation axis whose line normal is (cos t, sin t)."""
    norm = math.hypot(sin_t, cos_t)
    if norm == 0.0:
        raise ValueError("translation axis (sin t, cos t) = (0, 0) has no direction")
    return (-sin_t / norm, cos_t / norm)


def decode_axis_official(sin_t: float, cos_t: float, offset: float, center_px: ArrayLike,
                         width: int = 640, height: int = 480) -> tuple[int, int, int, int]:
    """Decode (sin t, cos t, p / 100) to an integer full-image segment, bit-exact with the official code.

    Spec section 2.4: foot point F = centre + p (cos t, sin t); direction angle
    a = -pi/2 if sin t == 0 else -arctan(cos t / sin t); intersections tested in the order left, right,
    top, bottom edge, each accepted if its free coordinate lies in [0, H) or [0, W), truncated with int();
    P2 is the next accepted point that differs from P1 (else P2 = P1); (0, 0, 1, 1) when nothing
    intersects. For a translation axis pass ``offset = 0``.

    >>> decode_axis_official(0.0302891, -0.9995412, 0.7496559, (200, 225))
    (118, 0, 132, 479)
    """
    x0, y0 = (float(x) for x in np.asarray(center_px, dtype=np.float64).reshape(2))
    p = OFFSET_SCALE_PX * float(offset)
    fx = x0 + p * float(cos_t)
    fy = y0 + p * float(sin_t)
    sin_t = float(sin_t)
    cos_t = float(cos_t)
    alpha = -math.pi / 2 if sin_t == 0 else -math.atan(cos_t / sin_t)
    if alpha == -math.pi / 2:
        return (int(fx), 0, int(fx), int(height - 1))
    if alpha == 0.0:
        return (0, int(fy), int(width - 1), int(fy))
    k = math.tan(alpha)
    candidates: list[tuple[int, int]] = []
    y_left = fy - k * fx
    if 0 <= y_left < height:
        candidates.append((0, int(y_left)))
    y_right = fy + k * (width - 1 - fx)
    if 0 <= y_right < height:
        candidates.append((int(width - 1), int(y_right)))
    x_top = fx - fy / k
    if 0 <= x_top < width:
        candidates.append((int(x_top), 0))
    x_bottom = fx - fy / k + (height - 1) / k
    if 0 <= x_bottom < width:
        candidates.append((int(x_bottom), int(height - 1)))
    if not candidates:
        return (0, 0, 1, 1)
    p1 = candidates[0]
    p2 = next((c for c in candidates[1:] if c != p1), p1)
    return (p1[0], p1[1], p2[0], p2[1])


def axis_line_in_image(sin_t: float, cos_t: float, offset_px: float, center_px: ArrayLike,
                       width: int, height: int) -> NDArray[np.float64] | None:
    """The axis line clipped to the image rectangle [0, W-1] x [0, H-1], in float pixels.

    Args:
        sin_t, cos_t: direction of the perpendicular from the centre to the line (normalised here).
        offset_px: p in pixels (not divided by 100); 0 for a translation axis.
        center_px: (2,) box centre.
        width, height: image size in pixels.

    Returns:
        (4,) array (x1, y1, x2, y2) with the endpoints ordered by increasing parameter along the line
        direction (-sin t, cos t), or None when the line misses the image.
    """
    norm = math.hypot(sin_t, cos_t)
    if norm == 0.0:
        raise ValueError("axis (sin t, cos t) = (0, 0) has no direction")
    c, s = cos_t / norm, sin_t / norm
    x0, y0 = (float(x) for x in np.asarray(center_px, dtype=np.float64).reshape(2))
    foot = np.array([x0 + offset_px * c, y0 + offset_px * s])
    direction = np.array([-s, c])
    lo, hi = -math.inf, math.inf
    for axis, upper in ((0, width - 1.0), (1, height - 1.0)):
        if abs(direction[axis]) < 1e-15:
            if not -1e-9 <= foot[axis] <= upper + 1e-9:
                return None
            continue
        t0 = (0.0 - foot[axis]) / direction[axis]
        t1 = (upper - foot[axis]) / direction[axis]
        lo = max(lo, min(t0, t1))
        hi = min(hi, max(t0, t1))
    if lo > hi + 1e-9:
        return None
    return np.concatenate([foot + lo * direction, foot + hi * direction])
