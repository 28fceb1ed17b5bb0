"""2D axis encode/decode: round trips, hand-computed cases and a slow reference for the clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from arti3d.geometry.axis2d import (
    axis_line_in_image,
    decode_axis_official,
    encode_axis,
    encode_translation_axis,
    translation_direction_px,
)

coord = st.floats(0, 639)
row = st.floats(0, 479)


def _dist_to_line(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    p0, p1 = line[:2], line[2:]
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    n = np.array([-d[1], d[0]])
    return np.abs((points - p0) @ n)


@given(coord, row, coord, row, st.floats(50, 590), st.floats(50, 430))
def test_encode_then_clip_reproduces_the_line(x1: float, y1: float, x2: float, y2: float, cx: float, cy: float) -> None:
    assume(math.hypot(x2 - x1, y2 - y1) > 5.0)
    s, c, q = encode_axis((x1, y1, x2, y2), (cx, cy))
    assume(q > 1e-6)
    assert math.isclose(s * s + c * c, 1.0, rel_tol=1e-12)
    line = axis_line_in_image(s, c, 100 * q, (cx, cy), 640, 480)
    assert line is not None  # the segment lies inside the image, so its line meets it
    np.testing.assert_allclose(_dist_to_line(np.array([[x1, y1], [x2, y2]]), line), 0.0, atol=1e-6)
    # endpoints are on the image border
    for x, y in line.reshape(2, 2):
        assert min(abs(x), abs(x - 639), abs(y), abs(y - 479)) < 1e-6


@given(st.floats(0, 2 * math.pi), st.floats(0.01, 3.0), st.floats(100, 540), st.floats(100, 380))
def test_decode_then_encode_round_trip(theta: float, q: float, cx: float, cy: float) -> None:
    s, c = math.sin(theta), math.cos(theta)
    line = axis_line_in_image(s, c, 100 * q, (cx, cy), 640, 480)
    assume(line is not None and np.linalg.norm(line[2:] - line[:2]) > 1.0)
    s2, c2, q2 = encode_axis(line, (cx, cy))
    np.testing.assert_allclose([s2, c2, q2], [s, c, q], atol=1e-7)


def test_hand_computed_vertical_axis() -> None:
    # Box centre (100, 100), axis x = 150: perpendicular points right (t = 0), p = 50 px.
    s, c, q = encode_axis((150, 20, 150, 300), (100, 100))
    np.testing.assert_allclose([s, c, q], [0.0, 1.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(axis_line_in_image(s, c, 50.0, (100, 100), 640, 480), [150, 0, 150, 479])


def test_line_missing_the_image_is_none() -> None:
    assert axis_line_in_image(0.0, 1.0, 1000.0, (100, 100), 640, 480) is None


def test_coincident_endpoints_raise() -> None:
    with pytest.raises(ValueError, match="coincident"):
        encode_axis((5, 5, 5, 5), (0, 0))


def test_translation_axis_direction() -> None:
    # A horizontal drawer pull-out through the box centre: direction (1, 0) up to sign.
    s, c = encode_translation_axis((100, 100, 200, 100), (100, 100))
    np.testing.assert_allclose(np.abs(translation_direction_px(s, c)), [1.0, 0.0], atol=1e-12)


def _slow_clip(s: float, c: float, p: float, center: tuple[float, float], w: int, h: int) -> np.ndarray | None:
    """Reference: sample the line densely and keep the extreme in-image samples."""
    foot = np.array(center) + p * np.array([c, s])
    d = np.array([-s, c])
    t = np.linspace(-3000, 3000, 600001)
    pts = foot[None] + t[:, None] * d[None]
    inside = (pts[:, 0] >= 0) & (pts[:, 0] <= w - 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= h - 1)
    if not inside.any():
        return None
    idx = np.flatnonzero(inside)
    return np.concatenate([pts[idx[0]], pts[idx[-1]]])


@pytest.mark.parametrize("theta_deg", [0.0, 17.0, 45.0, 90.0, 123.0, 200.0, 301.0])
def test_clip_matches_slow_reference(theta_deg: float) -> None:
    t = math.radians(theta_deg)
    fast = axis_line_in_image(math.sin(t), math.cos(t), 60.0, (300, 200), 640, 480)
    slow = _slow_clip(math.sin(t), math.cos(t), 60.0, (300.0, 200.0), 640, 480)
    assert fast is not None and slow is not None
    np.testing.assert_allclose(fast, slow, atol=0.02)  # reference sampled every 0.01 px


@given(st.floats(0, 2 * math.pi), st.floats(0.0, 2.0), st.floats(0, 639), st.floats(0, 479))
def test_official_decode_is_within_a_pixel_of_the_exact_line(theta: float, q: float, cx: float, cy: float) -> None:
    s, c = math.sin(theta), math.cos(theta)
    exact = axis_line_in_image(s, c, 100 * q, (cx, cy), 640, 480)
    official = np.array(decode_axis_official(s, c, q, (cx, cy)), dtype=np.float64)
    if exact is None:
        return
    assume(np.linalg.norm(exact[2:] - exact[:2]) > 20)
    if tuple(official) == (0, 0, 1, 1):
        return  # the official fallback for lines that graze a corner
    # Each official endpoint is an integer-truncated point of the exact line: within 1 px of it.
    assert np.all(_dist_to_line(official.reshape(2, 2), exact) < 1.5)
