"""The room's axes from the vanishing points of its vertical and horizontal edges (``arti3d.upright``)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.upright import SceneAxes, UprightConfig, horizontal_axes, up_from_segments

W, H = 640, 480


def _pitched_down(pitch_deg: float) -> NDArray[np.float64]:
    """World -> camera rotation of a camera pitched down by ``pitch_deg`` (world: x right, y down, z forward; the
    world's up then leans towards the camera, negative z)."""
    a = math.radians(pitch_deg)
    return np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])


def _segments(camera: Camera, rot: NDArray[np.float64], seed: int = 0, verticals: int = 30, clutter: int = 60,
              horizontals: int = 0) -> NDArray[np.float64]:
    """Projected 3D segments before the camera: ``verticals`` world-vertical ones (0.3-1 m long, starting 1.5-4 m
    ahead at a random pixel), ``clutter`` in random directions, then ``horizontals`` along the world's x or z axis
    (in turn); only those wholly in front of the camera and in the image."""
    rng = np.random.default_rng(seed)
    out = []
    room = [np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])]
    for k in range(verticals + clutter + horizontals):
        start = camera.unproject(rng.uniform([0, 0], [W, H]).reshape(1, 2), np.array([rng.uniform(1.5, 4.0)]))[0]
        if k < verticals:
            d = rot @ room[0]
        elif k < verticals + clutter:
            d = rng.normal(size=3)
        else:
            d = rot @ room[1 + k % 2]
        ends = np.stack([start, start + rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 1.0) * d / np.linalg.norm(d)])
        if float(ends[:, 2].min()) < 0.5:
            continue
        px = camera.project(ends)
        if np.all((px >= 0) & (px < [W, H])):
            out.append(px.reshape(4))
    return np.array(out)


@pytest.mark.parametrize("pitch_deg", [0.0, 20.0, 40.0])
def test_up_from_segments_finds_the_vertical_among_clutter(pitch_deg: float) -> None:
    camera = Camera.default(W, H)
    rot = _pitched_down(pitch_deg)
    up = up_from_segments(_segments(camera, rot), camera)
    assert up is not None
    truth = rot @ np.array([0.0, -1.0, 0.0])
    # exact segments; the few clutter segments passing within inlier_deg of the vanishing point pull it a little
    assert math.degrees(math.acos(min(1.0, float(up @ truth)))) < 0.5
    assert up[1] < 0 and (pitch_deg == 0 or up[2] < 0)  # points up, leaning towards the camera


def test_up_from_segments_gives_nothing_without_upright_structure() -> None:
    camera = Camera.default(W, H)
    assert up_from_segments(_segments(camera, np.eye(3), verticals=0, clutter=120), camera) is None
    assert up_from_segments(np.zeros((0, 4)), camera) is None


def test_horizontal_axes_are_the_rooms_among_clutter() -> None:
    # the room turned 30 deg about its vertical and seen by a camera pitched down 20 deg: both horizontal axes
    # within 0.5 deg; without horizontal edges there is no answer
    camera = Camera.default(W, H)
    yaw = math.radians(30.0)
    turn = np.array([[math.cos(yaw), 0.0, math.sin(yaw)], [0.0, 1.0, 0.0], [-math.sin(yaw), 0.0, math.cos(yaw)]])
    rot = _pitched_down(20.0) @ turn
    segments = _segments(camera, rot, seed=1, clutter=30, horizontals=40)
    up = up_from_segments(segments, camera)
    assert up is not None
    axes = horizontal_axes(segments, camera, up)
    assert axes is not None
    for truth in (rot @ np.array([1.0, 0.0, 0.0]), rot @ np.array([0.0, 0.0, 1.0])):
        assert min(math.degrees(math.acos(min(1.0, abs(float(h @ truth))))) for h in axes) < 0.5
    assert abs(float(axes[0] @ axes[1])) < 1e-9 and abs(float(axes[0] @ up)) < 1e-9
    assert horizontal_axes(_segments(camera, rot, seed=1, clutter=30), camera, up) is None


def test_scene_axes_detect_the_edges_of_a_drawn_room() -> None:
    # white edges drawn from the projected segments of a camera pitched down 30 deg: LSD finds both sides of every
    # drawn line; the answer is kept per frame
    camera = Camera.default(W, H)
    rot = _pitched_down(30.0)
    image = np.zeros((H, W, 3), dtype=np.uint8)
    for x1, y1, x2, y2 in _segments(camera, rot, seed=3, clutter=20, horizontals=30):
        cv2.line(image, (round(x1), round(y1)), (round(x2), round(y2)), (255, 255, 255), 3, cv2.LINE_AA)
    calls: list[int] = []

    def frame(i: int) -> NDArray[np.uint8]:
        calls.append(i)
        return image

    scene = SceneAxes(frame, 5, camera)
    axes = scene(2)
    assert axes is not None and axes.horizontal is not None
    assert math.degrees(math.acos(min(1.0, float(axes.up @ (rot @ np.array([0.0, -1.0, 0.0])))))) < 1.0
    truth = rot @ np.array([1.0, 0.0, 0.0])
    assert min(math.degrees(math.acos(min(1.0, abs(float(h @ truth))))) for h in axes.horizontal) < 1.0
    assert scene(2) is axes and sorted(calls) == [0, 1, 2, 3, 4]  # the frame and its two neighbours on each side
    assert scene(7) is None  # not an analysed frame
    assert SceneAxes(frame, 5, camera, UprightConfig(enabled=False))(2) is None


def test_upright_config_refuses_bad_values() -> None:
    with pytest.raises(ValueError, match="max_tilt_deg"):
        UprightConfig(max_tilt_deg=90.0)
    with pytest.raises(ValueError, match="min_inliers"):
        UprightConfig(min_inliers=1)
    with pytest.raises(ValueError, match="horizontal_min_share"):
        UprightConfig(horizontal_min_share=2.0)
