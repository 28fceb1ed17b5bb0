"""Planes and 3D axes: lifting, projection, offsets from depth, axis lifting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from arti3d.geometry.axis2d import axis_line_in_image, encode_axis
from arti3d.geometry.axis3d import Axis3D, lift_axis_to_plane, lift_translation_to_plane
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane, lift_mask_to_plane, lift_pixels_to_plane, plane_offset_from_depth
from tests.tolerances import GEOM_ATOL_M, GEOM_ATOL_PX

unit = st.floats(-1, 1)


def _plane(nx: float, ny: float, d: float) -> Plane:
    # a plane the camera sees from the front: normal close to +z
    return Plane.from_normal_offset([nx, ny, 1.0], d)


@given(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(0.3, 10.0), st.floats(0, 639), st.floats(0, 479))
def test_lift_then_project_is_identity(nx: float, ny: float, d: float, u: float, v: float) -> None:
    cam = Camera.default(640, 480)
    plane = _plane(nx, ny, d)
    p = lift_pixels_to_plane([u, v], plane, cam)
    assume(np.all(np.isfinite(p)))
    np.testing.assert_allclose(cam.project(p), [u, v], atol=GEOM_ATOL_PX)
    np.testing.assert_allclose(plane.signed_distance(p), 0.0, atol=GEOM_ATOL_M * d)


def test_rays_away_from_plane_give_nan() -> None:
    plane = Plane.from_normal_offset([0.0, 0.0, 1.0], 2.0)
    pts = plane.intersect_rays([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    assert np.all(np.isnan(pts))


def test_plane_normalises_and_orients_towards_the_plane() -> None:
    p = Plane.from_normal_offset([0.0, 0.0, -2.0], -3.0)
    assert p.normal == (0.0, 0.0, 1.0) and p.offset_m == 1.5
    with pytest.raises(ValueError, match="unit"):
        Plane((0.0, 0.0, 2.0), 1.0)
    q = Plane.from_vector(np.array([0.0, 0.0, 2.5]))
    assert q.offset_m == 2.5 and Plane.from_dict(q.to_dict()) == q


def test_offset_from_depth_empty_mask_is_none(camera: Camera) -> None:
    depth = np.ones((480, 640))
    assert plane_offset_from_depth(depth, np.zeros((480, 640), bool), [0, 0, 1], camera) is None
    with pytest.raises(ValueError, match="must both be"):
        plane_offset_from_depth(np.ones((10, 10)), np.ones((10, 10), bool), [0, 0, 1], camera)


@given(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(0.5, 8.0))
def test_offset_from_depth_recovers_any_plane(nx: float, ny: float, d: float) -> None:
    cam = Camera.default(160, 120)
    plane = _plane(nx, ny, d)
    depth = plane.intersect_rays(cam.rays(cam.pixel_grid()))[..., 2]
    mask = np.zeros((120, 160), bool)
    mask[30:90, 40:130] = True
    est = plane_offset_from_depth(depth, mask, plane.normal, cam)
    assert est is not None and math.isclose(est, plane.offset_m, rel_tol=1e-10)


def test_lift_mask_points_are_on_plane(camera: Camera) -> None:
    plane = _plane(0.1, -0.2, 2.0)
    mask = np.zeros((480, 640), bool)
    mask[200:210, 300:320] = True
    pts = lift_mask_to_plane(mask, plane, camera)
    assert pts.shape == (200, 3)
    np.testing.assert_allclose(plane.signed_distance(pts), 0, atol=1e-12)


@given(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(1.0, 6.0),
       st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_lift_axis_recovers_3d_line(nx: float, ny: float, d: float, ax: float, ay: float, az: float) -> None:
    cam = Camera.default(640, 480)
    plane = _plane(nx, ny, d)
    # a 3D line inside the plane: through the plane point on the optical axis, direction in the plane
    origin = plane.intersect_rays([0.0, 0.0, 1.0])
    direction = np.cross(plane.n, [ax, ay, az])
    assume(np.linalg.norm(direction) > 0.2)
    true = Axis3D.from_point_direction(origin, direction)
    ends_px = cam.project(np.stack([true.p - 0.3 * true.d, true.p + 0.3 * true.d]))
    assume(np.all(np.isfinite(ends_px)) and np.linalg.norm(ends_px[1] - ends_px[0]) > 30)
    s, c, q = encode_axis(ends_px.reshape(4), (320.0, 240.0))
    assume(q > 1e-4)
    line = axis_line_in_image(s, c, 100 * q, (320.0, 240.0), 640, 480)
    assume(line is not None)
    try:
        lifted = lift_axis_to_plane(line, plane, cam)
    except ValueError:
        assume(False)
        raise
    cosang = abs(float(np.dot(lifted.d, true.d)))
    assert cosang > 1 - 1e-9
    np.testing.assert_allclose(true.distance_to(lifted.p), 0.0, atol=1e-7 * max(1.0, float(np.linalg.norm(lifted.p))))


def test_lift_translation_keeps_image_direction(camera: Camera) -> None:
    plane = Plane.from_normal_offset([0, 0, 1], 2.0)
    ax = lift_translation_to_plane((320, 240), (1.0, 0.0), plane, camera)
    np.testing.assert_allclose(ax.d, [1.0, 0.0, 0.0], atol=1e-12)
    ax2 = lift_translation_to_plane((320, 240), (-1.0, 0.0), plane, camera)
    np.testing.assert_allclose(ax2.d, [-1.0, 0.0, 0.0], atol=1e-12)


def test_axis_helpers() -> None:
    ax = Axis3D.from_point_direction([1.0, 2.0, 3.0], [0.0, 0.0, 2.0])
    assert ax.direction == (0.0, 0.0, 1.0)
    np.testing.assert_allclose(ax.canonical().p, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(ax.distance_to([[1.0, 5.0, 9.0]]), [3.0])
    assert Axis3D.from_dict(ax.to_dict()) == ax
    assert ax.reversed().direction == (0.0, 0.0, -1.0)
    assert ax.angle_to_deg(ax.reversed()) == 0.0  # sign-invariant
    tilted = Axis3D.from_point_direction([0.0, 0.0, 0.0], [1.0, 0.0, 1.0])
    assert ax.angle_to_deg(tilted) == pytest.approx(45.0)
    with pytest.raises(ValueError, match="distinct"):
        Axis3D.from_points([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="unit"):
        Axis3D((0.0, 0.0, 0.0), (0.0, 0.0, 3.0))


def test_lift_axis_behind_camera_raises(camera: Camera) -> None:
    plane = Plane.from_normal_offset([0, -1, 0.05], 1.0)  # nearly the ceiling: many rays never meet it
    with pytest.raises(ValueError, match="do not lift"):
        lift_axis_to_plane((0, 470, 639, 470), plane, camera)
