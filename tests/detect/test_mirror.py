"""``arti3d.detect.mirror``: the detector on frames mirrored left-right, its answers read back on the frames."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.detect.mirror import detect_mirrored, mirrored_camera, mirrored_detection
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle
from arti3d.results import FrameDetection

W, H = 40, 30


def _detection() -> FrameDetection:
    mask = np.zeros((H, W), dtype=bool)
    mask[5:20, 3:12] = True  # columns 3-11: box (2.5, 4.5, 11.5, 19.5) in continuous pixels
    t = math.radians(30.0)
    return FrameDetection(frame_index=7, box_xyxy_px=(2.5, 4.5, 11.5, 19.5), score=0.5, kind="rotation",
                          mask=mask_to_rle(mask), plane_normal=(0.3, -0.2, 0.93), plane_offset_m=1.5,
                          rotation_axis=(math.sin(t), math.cos(t), 4.0), translation_axis=(math.sin(t), math.cos(t)))


def test_a_mirrored_detection_is_the_detection_of_the_flipped_frame_and_its_own_inverse() -> None:
    det = _detection()
    m = mirrored_detection(det, W)
    assert m.box_xyxy_px == (27.5, 4.5, 36.5, 19.5)  # u -> 39 - u
    assert m.mask is not None and det.mask is not None and np.array_equal(m.mask.decode(), det.mask.decode()[:, ::-1])
    assert m.plane_normal == (-0.3, -0.2, 0.93) and m.plane_offset_m == 1.5 and m.score == 0.5
    assert m.rotation_axis is not None and det.rotation_axis is not None
    # the axis line's image points, mirrored, lie on the mirrored axis line
    line, mirrored_line = det.rotation_axis_line(W, H), m.rotation_axis_line(W, H)
    assert line is not None and mirrored_line is not None
    a, b = np.asarray(mirrored_line, dtype=np.float64).reshape(2, 2)
    normal = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    for point in np.asarray(line, dtype=np.float64).reshape(2, 2):
        assert abs(float((np.array([W - 1 - point[0], point[1]]) - a) @ normal)) < 1e-6
    assert mirrored_detection(m, W) == det


def test_the_mirrored_camera_has_the_mirrored_principal_point() -> None:
    cam = Camera(fx=50.0, fy=50.0, cx=12.0, cy=14.0, width=W, height=H)
    m = mirrored_camera(cam)
    assert (m.fx, m.fy, m.cx, m.cy, m.width, m.height) == (50.0, 50.0, 27.0, 14.0, W, H)
    # a point's pixel on the mirrored frame is its mirrored pixel: X -> -X in the camera frame
    point = np.array([[0.3, -0.1, 2.0]])
    u = cam.project(point)[0]
    assert np.allclose(m.project(point * np.array([-1.0, 1.0, 1.0]))[0], [W - 1 - u[0], u[1]])
    centred = Camera.default(W, H)
    assert mirrored_camera(centred) == centred


class _LeftHalf:
    """Finds the brighter half of the frame: a box over the left half when it is the brighter one."""

    def __init__(self) -> None:
        self.cameras: list[Camera] = []

    def __call__(self, frames: Sequence[NDArray[np.uint8]], frame_indices: Sequence[int] | None = None,
                 camera: Camera | None = None) -> list[list[FrameDetection]]:
        assert camera is not None and frame_indices is not None
        self.cameras.append(camera)
        out = []
        for frame, i in zip(frames, frame_indices, strict=True):
            left = float(frame[:, : W // 2].mean()) > float(frame[:, W // 2:].mean())
            out.append([FrameDetection(frame_index=i, box_xyxy_px=(-0.5, -0.5, W / 2 - 0.5, H - 0.5), score=0.8,
                                       kind="rotation", plane_normal=(0.6, 0.0, 0.8))] if left else [])
        return out


def test_detect_mirrored_runs_the_detector_on_the_flipped_frames_and_mirrors_back() -> None:
    frame = np.zeros((H, W, 3), dtype=np.uint8)
    frame[:, W // 2:] = 200  # the right half is bright: the detector sees it on the left once mirrored
    cam = Camera(fx=50.0, fy=50.0, cx=12.0, cy=14.0, width=W, height=H)
    det = _LeftHalf()
    assert det([frame], [3], cam) == [[]]
    (found,) = detect_mirrored(det, [frame], [3], cam)
    assert det.cameras[-1] == mirrored_camera(cam)
    (d,) = found
    assert d.frame_index == 3 and d.box_xyxy_px == (W / 2 - 0.5, -0.5, W - 0.5, H - 0.5)  # the right half
    assert d.plane_normal == (-0.6, 0.0, 0.8)
    assert detect_mirrored(det, [], [], cam) == []
    with pytest.raises(ValueError, match="gave 0 frames"):
        detect_mirrored(lambda frames, frame_indices=None, camera=None: [], [frame], [3], cam)
