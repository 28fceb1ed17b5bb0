"""Motion evidence: camera motion removed, a moving part found, scores rescored between static_factor and 1."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from arti3d.motion_evidence import (
    MotionEvidenceConfig,
    box_evidence,
    motion_factor,
    neighbour_positions,
    rescore_by_motion,
    residual_map,
)
from arti3d.results import FrameDetection

W, H = 320, 240
DOOR = (60.0, 60.0, 140.0, 200.0)  # the part that moves (x shifts by 6 px a frame)
FRONT = (200.0, 60.0, 280.0, 200.0)  # a static front


def _scene(frame: int, camera_shift_px: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(3)
    room = cv2.GaussianBlur(rng.integers(0, 255, (H + 40, W + 40, 3), dtype=np.uint8), (0, 0), 2.0)
    m = np.float32([[1, 0, -20 + camera_shift_px * frame], [0, 1, -20]])
    img = cv2.warpAffine(room, m, (W, H), borderMode=cv2.BORDER_REFLECT)
    stripes = (np.indices((140, 80)).sum(0) // 6 % 2 * 200 + 30).astype(np.uint8)
    x = 60 + 6 * frame
    img[60:200, x:x + 80] = stripes[..., None]
    return img


def _det(box, score=0.8):
    return FrameDetection(frame_index=0, kind="rotation", score=score, box_xyxy_px=box)


def test_moving_part_has_evidence_and_static_front_none():
    res = residual_map(_scene(1), _scene(0), exclude_boxes_xyxy_px=[DOOR, FRONT])
    assert box_evidence(res, DOOR, (W, H)) > MotionEvidenceConfig().moving_grey
    assert abs(box_evidence(res, FRONT, (W, H))) < MotionEvidenceConfig().static_grey


def test_camera_motion_is_removed_by_the_homography():
    res = residual_map(_scene(1, camera_shift_px=5.0), _scene(0, camera_shift_px=5.0),
                       exclude_boxes_xyxy_px=[DOOR])
    assert abs(box_evidence(res, FRONT, (W, H))) < 2.0
    assert box_evidence(res, DOOR, (W, H)) > MotionEvidenceConfig().moving_grey
    plain = cv2.absdiff(cv2.cvtColor(_scene(1, 5.0), cv2.COLOR_RGB2GRAY), cv2.cvtColor(_scene(0, 5.0),
                                                                                       cv2.COLOR_RGB2GRAY))
    assert plain[70:190, 210:270].mean() > 4.0  # without the warp the static front would look like motion


def test_motion_factor_is_linear_between_the_thresholds():
    cfg = MotionEvidenceConfig(static_grey=1.0, moving_grey=5.0, static_factor=0.4)
    assert motion_factor(-3.0, cfg) == pytest.approx(0.4)
    assert motion_factor(3.0, cfg) == pytest.approx(0.7)
    assert motion_factor(50.0, cfg) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="static_grey < moving_grey"):
        MotionEvidenceConfig(static_grey=5.0, moving_grey=5.0)


def test_neighbours_are_chosen_by_time():
    times = [0.0, 1 / 30, 2 / 30, 3 / 30, 4 / 30, 5 / 30, 6 / 30]
    assert neighbour_positions(times, 3, 0.1) == [0, 6]
    assert neighbour_positions(times, 0, 0.1) == [3]
    assert neighbour_positions(times, 6, 0.1) == [3]


def test_rescore_lowers_the_static_front_only():
    frames = [_scene(i) for i in range(3)]
    dets = [[_det(DOOR), _det(FRONT)] for _ in frames]
    out = rescore_by_motion(dets, lambda i: frames[i], [0.0, 0.1, 0.2])
    cfg = MotionEvidenceConfig()
    door, front = out[1]
    assert door.score == pytest.approx(0.8)
    assert front.score == pytest.approx(0.8 * cfg.static_factor)
    assert rescore_by_motion([[_det(DOOR)]], lambda i: frames[i], [0.0])[0][0].score == 0.8  # one frame: as is
