"""``hinges_beyond``: hinges beyond a part on its borrowed plane, each on the plane turned about it."""

from __future__ import annotations

import math

import numpy as np

from arti3d.articulate.turned_hinges import EDGE_ON_DEG, hinges_beyond
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane


def _facing() -> tuple[Plane, np.ndarray, np.ndarray]:
    """A plane facing the camera 2 m ahead, a 0.4 m square region centred on the optical axis, its corners' rays."""
    plane = Plane.from_normal_offset(np.array([0.0, 0.0, 1.0]), 2.0)
    corners = np.array([[-0.2, -0.2, 2.0], [0.2, -0.2, 2.0], [0.2, 0.2, 2.0], [-0.2, 0.2, 2.0]])
    return plane, corners.mean(axis=0), corners / np.linalg.norm(corners, axis=1, keepdims=True)


def test_hinges_lie_in_the_plane_beyond_the_part_with_the_plane_turned_about_them() -> None:
    plane, centroid, rays = _facing()
    up = np.array([0.0, 1.0, 0.0])
    tilts = [math.radians(t) for t in (-60.0, 0.0, 30.0)]
    points, dirs, normals, turned = hinges_beyond(plane, centroid, 0.3, up, 2.0, 5, tilts, rays)
    assert points.shape == dirs.shape == normals.shape == (15, 3) and turned.shape == (15,)
    # each hinge lies in the given plane, along the given direction, at the offsets -2 .. 2 radii across it
    np.testing.assert_allclose(points @ plane.n, plane.offset_m, atol=1e-12)
    np.testing.assert_allclose(dirs, np.broadcast_to(up, dirs.shape))
    np.testing.assert_allclose(np.unique(np.round(points[:, 0], 9)), np.linspace(-0.6, 0.6, 5), atol=1e-9)
    # each plane holds its hinge, is turned about it by its tilt, and faces the camera (positive offset)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    np.testing.assert_allclose(normals @ up, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.degrees(np.arccos(np.clip(normals @ plane.n, -1, 1))),
                               np.degrees(np.abs(turned)), atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", normals, points) > 0)
    assert sorted(set(np.round(np.degrees(turned), 9))) == [-60.0, 0.0, 30.0]


def test_a_plane_turned_edge_on_or_behind_the_camera_is_left_out() -> None:
    plane, centroid, rays = _facing()
    up = np.array([0.0, 1.0, 0.0])
    # turned by 85 deg the plane nearly holds the camera's rays to the region: edge-on
    edge_on = math.radians(90.0 - EDGE_ON_DEG / 2)
    points, *_ = hinges_beyond(plane, centroid, 0.3, up, 1.0, 3, [edge_on], rays)
    assert points.shape == (0, 3)
    # turned by 60 deg about a hinge 6 m to the side, the plane passes behind the camera for the region's rays
    points, _, normals, _ = hinges_beyond(plane, centroid, 0.3, up, 20.0, 3, [math.radians(60.0)], rays)
    assert points.shape[0] < 3
    for p, n in zip(points, normals, strict=True):
        depths = (n @ p) / (rays @ n)
        assert np.all(depths > 0)


def test_the_hinges_of_a_level_direction_spread_along_the_cameras_y_axis() -> None:
    camera = Camera.default(320, 240)
    plane, centroid, _ = _facing()
    rays = camera.rays(np.array([[150.0, 110.0], [170.0, 110.0], [170.0, 130.0], [150.0, 130.0]]))
    level = np.array([1.0, 0.0, 0.0])
    points, dirs, _, _ = hinges_beyond(plane, centroid, 0.3, level, 1.0, 3, [0.0], rays)
    np.testing.assert_allclose(points[:, 1], [-0.3, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(points[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(dirs, np.broadcast_to(level, dirs.shape))
