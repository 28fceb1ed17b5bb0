"""The scene's up direction from the vanishing point of its vertical edges (``arti3d.upright``)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.upright import SceneUp, UprightConfig, up_from_segments

W, H = 640, 480


def _pitched_down(pitch_deg: float) -> NDArray[np.float64]:
    """World -> camera rotation of a camera pitched down by ``pitch_deg`` (world: x right, y down, z forward; the
    world's up then leans towards the camera, negative z)."""
    a = math.radians(pitch_deg)
    return np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])


def _segments(camera: Camera, rot: NDArray[np.float64], seed: int = 0, verticals: int = 30, clutter: int = 60
              ) -> NDArray[np.float64]:
    """Projected 3D segments before the camera: ``verticals`` world-vertical ones (0.3-1 m long, starting 1.5-4 m
    ahead at a random pixel) and ``clutter`` in random directions; only those wholly in front of the camera and in
    the image."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(verticals + clutter):
        start = camera.unproject(rng.uniform([0, 0], [W, H]).reshape(1, 2), np.array([rng.uniform(1.5, 4.0)]))[0]
        d = rot @ np.array([0.0, 1.0, 0.0]) if k < verticals else rng.normal(size=3)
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


def test_scene_up_detects_the_edges_of_a_drawn_room() -> None:
    # white edges drawn from the projected segments of a camera pitched down 30 deg: LSD finds both sides of every
    # drawn line; the answer is kept per frame
    camera = Camera.default(W, H)
    rot = _pitched_down(30.0)
    image = np.zeros((H, W, 3), dtype=np.uint8)
    for x1, y1, x2, y2 in _segments(camera, rot, seed=3, clutter=20):
        cv2.line(image, (round(x1), round(y1)), (round(x2), round(y2)), (255, 255, 255), 3, cv2.LINE_AA)
    calls: list[int] = []

    def frame(i: int) -> NDArray[np.uint8]:
        calls.append(i)
        return image

    scene = SceneUp(frame, 5, camera)
    up = scene(2)
    assert up is not None
    truth = rot @ np.array([0.0, -1.0, 0.0])
    assert math.degrees(math.acos(min(1.0, float(up @ truth)))) < 1.0
    assert scene(2) is up and sorted(calls) == [0, 1, 2, 3, 4]  # the frame and its two neighbours on each side
    assert scene(7) is None  # not an analysed frame
    assert SceneUp(frame, 5, camera, UprightConfig(enabled=False))(2) is None


def test_upright_config_refuses_bad_values() -> None:
    with pytest.raises(ValueError, match="max_tilt_deg"):
        UprightConfig(max_tilt_deg=90.0)
    with pytest.raises(ValueError, match="min_inliers"):
        UprightConfig(min_inliers=1)
