"""Camera intrinsics: defaults, scaling, field of view, projection round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from arti3d.geometry.camera import SCANNET_FOCAL_PX, Camera
from tests.tolerances import GEOM_ATOL_PX


def test_default_is_scannet_at_640x480() -> None:
    cam = Camera.default(640, 480)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (SCANNET_FOCAL_PX, SCANNET_FOCAL_PX, 319.5, 239.5)


@pytest.mark.parametrize(("w", "h"), [(1920, 1080), (480, 854), (320, 240), (1, 1)])
def test_default_keeps_horizontal_fov_and_square_pixels(w: int, h: int) -> None:
    cam = Camera.default(w, h)
    assert cam.fx == cam.fy  # aspect ratio not squashed
    np.testing.assert_allclose(cam.hfov_deg, Camera.default(640, 480).hfov_deg, rtol=1e-12)
    assert (cam.cx, cam.cy) == ((w - 1) / 2, (h - 1) / 2)


def test_from_fov_hand_computed() -> None:
    cam = Camera.from_fov(200, 100, 90.0)
    np.testing.assert_allclose(cam.fx, 100.0)
    assert cam.cx == 99.5 and cam.cy == 49.5


@pytest.mark.parametrize("bad", [0.0, 180.0, -5.0])
def test_from_fov_rejects_bad_fov(bad: float) -> None:
    with pytest.raises(ValueError, match="hfov_deg"):
        Camera.from_fov(640, 480, bad)


def test_from_matrix_reads_k_and_round_trips() -> None:
    K = [[500.0, 0.0, 319.5], [0.0, 510.0, 239.0], [0.0, 0.0, 1.0]]
    cam = Camera.from_matrix(K, 640, 480)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height) == (500.0, 510.0, 319.5, 239.0, 640, 480)
    np.testing.assert_array_equal(cam.K, K)
    assert Camera.from_matrix(Camera.default(1920, 1080).K, 1920, 1080) == Camera.default(1920, 1080)
    with pytest.raises(ValueError, match=r"K must have shape \(3, 3\). Got \(2, 3\)"):
        Camera.from_matrix(np.eye(3)[:2], 640, 480)


def test_invalid_values_raise() -> None:
    with pytest.raises(ValueError, match="fx"):
        Camera(fx=-1.0, fy=1.0, cx=0, cy=0, width=10, height=10)
    with pytest.raises(ValueError, match="width"):
        Camera(fx=1.0, fy=1.0, cx=0, cy=0, width=0, height=10)
    with pytest.raises(ValueError, match="shape"):
        Camera.default(10, 10).project([1.0, 2.0])


@given(st.integers(16, 4000), st.integers(16, 4000), st.integers(16, 4000), st.integers(16, 4000))
def test_scaling_round_trip(w: int, h: int, w2: int, h2: int) -> None:
    cam = Camera.default(w, h)
    back = cam.scaled(w2, h2).scaled(w, h)
    np.testing.assert_allclose(back.K, cam.K, rtol=1e-12, atol=1e-9)
    assert back.size == cam.size


def test_scaling_maps_border_to_border() -> None:
    cam = Camera.default(640, 480)
    small = cam.scaled(320, 240)
    # The left edge of pixel 0 (u = -0.5) stays the left edge; the centre stays the centre.
    assert small.cx == 159.5 and small.cy == 119.5
    assert small.fx == cam.fx / 2


@given(st.floats(-300, 900), st.floats(-300, 700), st.floats(0.1, 50.0))
def test_unproject_project_identity(u: float, v: float, z: float) -> None:
    cam = Camera.default(640, 480)
    p = cam.unproject([u, v], z)
    np.testing.assert_allclose(cam.project(p), [u, v], atol=GEOM_ATOL_PX)
    assert math.isclose(float(p[2]), z)


def test_points_behind_camera_do_not_project() -> None:
    cam = Camera.default(640, 480)
    assert np.all(np.isnan(cam.project([[0.1, 0.2, -1.0], [0.0, 0.0, 0.0]])))


def test_dict_round_trip() -> None:
    cam = Camera.from_fov(1280, 720, 63.0)
    assert Camera.from_dict(cam.to_dict()) == cam
