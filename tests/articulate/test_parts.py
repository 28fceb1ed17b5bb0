"""Pieces of the optimiser: the linear fit and acceptance test, smoothing, trends, motion spans, signs."""

from __future__ import annotations

import numpy as np
import pytest

from arti3d.articulate.articulation import local_linear_smooth, moving_span, project_line_px, value_strokes
from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.motion_fit import linear_fit, summarise_fit
from arti3d.articulate.search import robust_local_trend
from arti3d.geometry.camera import Camera


def test_linear_fit_hand_computed() -> None:
    slope, intercept, r2 = linear_fit(np.array([0.0, 1.0, 2.0, 3.0]), np.array([1.0, 3.0, 5.0, 7.0]))
    assert (slope, intercept, r2) == pytest.approx((2.0, 1.0, 1.0))
    # y = (0, 1, 0, 1): slope 0.2, r = 0.447..., R^2 = 0.2
    slope, _, r2 = linear_fit(np.arange(4.0), np.array([0.0, 1.0, 0.0, 1.0]))
    assert slope == pytest.approx(0.2) and r2 == pytest.approx(0.2)
    assert linear_fit(np.arange(5.0), np.full(5, 0.3))[2] == 0.0  # a static part has R^2 = 0


def test_acceptance_reasons() -> None:
    cfg = ArticulationConfig()
    t = np.arange(20.0)
    moving = np.radians(np.linspace(0, 40, 20))
    good = summarise_fit(moving, np.full(20, 0.9), t, 19.0, cfg)
    assert good.accepted and good.score == pytest.approx(0.9) and good.normalised_slope == pytest.approx(np.radians(40))
    assert summarise_fit(moving, np.full(20, 0.5), t, 19.0, cfg).reason.startswith("0 inliers")  # IoU must exceed 0.5
    few = np.where(t < 4, 0.9, 0.2)
    assert "inliers < 5" in summarise_fit(moving, few, t, 19.0, cfg).reason
    slow = np.radians(np.linspace(0, 5, 20))  # 5 degrees over the track < 0.1 rad
    assert "normalised slope" in summarise_fit(slow, np.full(20, 0.9), t, 19.0, cfg).reason
    zigzag = np.radians(np.where(t % 2 == 0, 0.0, 30.0)) + 0.001 * t
    assert "R^2" in summarise_fit(zigzag, np.full(20, 0.9), t, 19.0, cfg).reason


def test_smoothing_keeps_lines_and_reduces_noise(rng: np.random.Generator) -> None:
    t = np.arange(50.0)
    line = 0.3 * t + 2.0
    np.testing.assert_allclose(local_linear_smooth(t, line, np.ones(50), 6), line, atol=1e-9)
    noisy = line + rng.normal(0, 1.0, 50)
    smoothed = local_linear_smooth(t, noisy, np.ones(50), 6)
    assert np.sqrt(np.mean((smoothed - line) ** 2)) < 0.6 * np.sqrt(np.mean((noisy - line) ** 2))
    np.testing.assert_array_equal(local_linear_smooth(t, noisy, np.ones(50), 0), noisy)


def test_robust_trend_ignores_a_run_of_wild_values() -> None:
    t = np.arange(40.0)
    values = 0.02 * t
    wild = values.copy()
    wild[18:23] += np.pi  # five mirrored frames in a row
    trend = robust_local_trend(wild, t, np.ones(40, dtype=bool), 8)
    np.testing.assert_allclose(trend[18:23], values[18:23], atol=1e-9)


def test_moving_span() -> None:
    frames = np.arange(100, 130)
    values = np.concatenate([np.zeros(10), np.linspace(0, 1.0, 11)[1:], np.ones(10)])
    assert moving_span(values, frames, 0.02) == (109, 119)  # last frame at rest, first frame at the end value
    assert moving_span(np.zeros(30), frames, 0.02) is None
    # a wiggle of 0.05 before the real motion: part of the motion by the absolute tolerance, not by a tenth of
    # the range (0.1)
    wiggle = values.copy()
    wiggle[2:6] = [0.05, 0.05, -0.05, -0.05]
    assert moving_span(wiggle, frames, 0.02) == (101, 119)
    # by a tenth of the range the wiggle is gone, and so are the ramp's first and last tenths
    assert moving_span(wiggle, frames, 0.02, range_fraction=0.1) == (110, 118)
    # below tolerance / fraction the absolute tolerance rules alone
    small = values * 0.03
    assert moving_span(small, frames, 0.02, range_fraction=0.1) == moving_span(small, frames, 0.02) == (115, 115)


def test_value_strokes_turn_where_the_values_go_back_by_more_than_the_reversal() -> None:
    ramp = np.concatenate([np.zeros(5), np.linspace(0, 10, 11)[1:], np.full(5, 10.0)])
    assert value_strokes(ramp, 1.0) == [(4, 14)]  # from the last start value to the first end value
    assert value_strokes(np.full(8, 3.0), 0.5) == [] and value_strokes(np.array([1.0]), 0.5) == []
    assert value_strokes(np.array([0.0, 0.4, 0.1, 0.45, 0.2]), 0.5) == []  # never leaves a 0.5 band
    # a wiggle of 0.8 in the middle of the ramp is part of it at a reversal of 1, a stroke of its own at 0.5
    wiggly = np.array([0.0, 2.0, 4.0, 3.2, 5.0, 7.0])
    assert value_strokes(wiggly, 1.0) == [(0, 5)]
    assert value_strokes(wiggly, 0.5) == [(0, 2), (2, 3), (3, 5)]
    # opened, held (wiggling under the reversal) and shut: two strokes meeting at the widest opening
    held = np.array([0.0, 5.0, 10.0, 9.6, 10.2, 9.8, 5.0, 0.0, 0.3])
    assert value_strokes(held, 1.0) == [(0, 4), (4, 7)]
    # falling first, and a last stroke that ends where the values stop
    assert value_strokes(np.array([5.0, 4.0, 0.0, 0.5, 3.0, 3.2, 3.1]), 1.0) == [(0, 2), (2, 5)]


def test_projected_line_is_clipped_to_the_image(camera: Camera) -> None:
    line = project_line_px(np.array([0.0, 0.0, 2.0]), np.array([0.0, 1.0, 0.0]), camera, 0.5)
    assert line is not None
    x1, y1, x2, y2 = line
    assert x1 == pytest.approx(camera.cx) and x2 == pytest.approx(camera.cx)
    assert sorted([y1, y2]) == pytest.approx([0.0, camera.height - 1.0])
    assert project_line_px(np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, 1.0]), camera, 0.5) is None  # through the eye
