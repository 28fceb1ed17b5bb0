"""Motion evidence on the shared optical flow, and the video-level score it drives."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import arti3d.motion_evidence as me
from arti3d.flow import VideoFlow
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.plane import Plane
from arti3d.motion_evidence import (
    MotionEvidenceConfig,
    VideoScoreConfig,
    detection_motion,
    flow_pair,
    frame_motion,
    motion_level,
    video_score,
    video_scores,
    with_video_scores,
)
from arti3d.results import Articulation, FitStats, FrameDetection, Track

W, H = 320, 240
DOOR = (60.0, 60.0, 140.0, 200.0)  # the part that moves (x shifts by 6 px a frame relative to the room)
FRONT = (200.0, 60.0, 280.0, 200.0)  # a static front
TIMES = [0.0, 0.1, 0.2]


def _scene(frame: int, camera_shift_px: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(3)
    room = cv2.GaussianBlur(rng.integers(0, 255, (H + 40, W + 40, 3), dtype=np.uint8), (0, 0), 2.0)
    m = np.float32([[1, 0, -20 + camera_shift_px * frame], [0, 1, -20]])
    img = cv2.warpAffine(room, m, (W, H), borderMode=cv2.BORDER_REFLECT)
    stripes = (np.indices((140, 80)).sum(0) // 6 % 2 * 200 + 30).astype(np.uint8)
    x = round(60 + (6 + camera_shift_px) * frame)  # 6 px a frame relative to the room
    img[60:200, x:x + 80] = stripes[..., None]
    return img


def _det(box, frame=0, score=0.8):
    return FrameDetection(frame_index=frame, kind="rotation", score=score, box_xyxy_px=box)


def _flow(camera_shift_px: float = 0.0) -> VideoFlow:
    frames = [_scene(i, camera_shift_px) for i in range(len(TIMES))]
    return VideoFlow(lambda i: frames[i], TIMES)


def _articulation(frames: tuple[int, ...], moving: tuple[int, int] | None) -> Articulation:
    n = len(frames)
    return Articulation(
        track_id=0, kind="rotation", axis=Axis3D.from_point_direction([0.0, 0.0, 2.0], [0.0, 1.0, 0.0]),
        plane=Plane.from_normal_offset([0.0, 0.0, 1.0], 2.0), reference_frame=frames[0], frames=frames,
        angle_deg=tuple(float(i) for i in range(n)), interpolated=(False,) * n, inliers=(True,) * n, iou=(0.9,) * n,
        axis_lines_px=(None,) * n, moving_frames=moving,
        fit=FitStats(r2=0.9, slope=1.0, slope_unit="deg/s", inlier_fraction=1.0, mean_iou=0.9, score=0.8),
        confidence=0.8, method="flow")


# --------------------------------------------------------------------------------------------- evidence
def test_moving_part_has_evidence_and_static_front_none() -> None:
    flow = _flow()
    cfg = MotionEvidenceConfig()
    door, front = frame_motion([_det(DOOR), _det(FRONT)], flow.pair(0, 1), 0.1)
    assert door is not None and front is not None
    # 6 px in 0.1 s over a box diagonal of 161 px: 0.37 part sizes per second; the flow's median over the
    # stripes is a little less (DIS smooths at the box's edges)
    assert door > cfg.moving_rate_per_s
    assert front < cfg.static_rate_per_s


def test_camera_motion_is_removed() -> None:
    flow = _flow(camera_shift_px=5.0)
    pair = flow.pair(0, 1)
    door, front = frame_motion([_det(DOOR), _det(FRONT)], pair, 0.1)
    assert front is not None and front < MotionEvidenceConfig().static_rate_per_s
    assert door is not None and door > MotionEvidenceConfig().moving_rate_per_s
    raw = np.linalg.norm(pair.flow.astype(np.float32), axis=2)
    assert float(np.median(raw)) > 3.0  # without the homography the static front would move


def test_people_and_masks_choose_the_pixels() -> None:
    flow = _flow()
    people = np.zeros((H, W), bool)
    people[:, :150] = True  # a person in front of the door hides all of it
    assert frame_motion([_det(DOOR)], flow.pair(0, 1), 0.1, people)[0] is None
    from arti3d.geometry.masks import mask_to_rle

    mask = np.zeros((H, W), bool)
    mask[60:200, 200:280] = True
    # the door's box, but a mask on the static front: the mask's pixels decide
    det = FrameDetection(frame_index=0, kind="rotation", score=0.8, box_xyxy_px=(60.0, 60.0, 280.0, 200.0),
                         mask=mask_to_rle(mask))
    rate = frame_motion([det], flow.pair(0, 1), 0.1)[0]
    assert rate is not None and rate < MotionEvidenceConfig().static_rate_per_s


def test_the_last_frame_is_measured_against_an_earlier_one() -> None:
    flow = _flow()
    assert flow_pair(flow, 0) == 1 and flow_pair(flow, 2) == 1
    one = VideoFlow(lambda i: _scene(0), [0.0])
    assert flow_pair(one, 0) is None
    rates = detection_motion([[_det(DOOR, f)] for f in range(3)], flow)
    assert all(r[0] is not None and r[0] > MotionEvidenceConfig().moving_rate_per_s for r in rates)
    assert detection_motion([[_det(DOOR)]], one) == [[None]]
    with pytest.raises(ValueError, match="one list of detections per analysed frame"):
        detection_motion([[]], flow)


def test_motion_level_is_linear_between_the_rates() -> None:
    cfg = MotionEvidenceConfig(static_rate_per_s=0.1, moving_rate_per_s=0.3)
    assert motion_level(-1.0, cfg) == 0.0
    assert motion_level(0.2, cfg) == pytest.approx(0.5)
    assert motion_level(5.0, cfg) == 1.0
    with pytest.raises(ValueError, match="static_rate_per_s < moving_rate_per_s"):
        MotionEvidenceConfig(static_rate_per_s=0.3, moving_rate_per_s=0.3)
    with pytest.raises(ValueError, match="up_logit"):
        VideoScoreConfig(up_logit=-1.0)


# --------------------------------------------------------------------------------------------- video score
def _sigmoid(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z))


def test_video_score_hand_computed() -> None:
    cfg = VideoScoreConfig(up_logit=2.0, static_logit=2.0, unexplained_logit=1.0)
    assert video_score(0.5, True, True, 1.0, cfg) == pytest.approx(_sigmoid(2.0))  # explained, moving: up
    assert video_score(0.5, True, False, 1.0, cfg) == pytest.approx(0.5)  # moving outside its window: as is
    assert video_score(0.5, True, True, 0.0, cfg) == pytest.approx(_sigmoid(-2.0))  # static: down
    assert video_score(0.5, False, False, 1.0, cfg) == pytest.approx(_sigmoid(-1.0))  # unexplained: down
    assert video_score(0.5, False, False, 0.0, cfg) == pytest.approx(_sigmoid(-3.0))  # both
    assert video_score(0.8, True, True, 0.5, cfg) == pytest.approx(_sigmoid(math.log(4.0) + 1.0 - 1.0))
    assert video_score(0.5, False, False, None, cfg) == pytest.approx(_sigmoid(-1.0))  # motion unknown
    assert 0.0 < video_score(0.0, False, False, 0.0, cfg) < video_score(1.0, True, True, 1.0, cfg) < 1.0


def test_explained_moving_part_goes_up_and_static_unexplained_front_down() -> None:
    flow = _flow()
    dets = [[_det(DOOR, f), _det(FRONT, f)] for f in range(3)]
    track = Track(track_id=0, kind="rotation", frames=(0, 1, 2), detection_indices=(0, 0, 0))
    scores = video_scores(dets, [track], [_articulation((0, 1, 2), (0, 2))], flow)
    for door, front in scores:
        assert door > 0.8 + 0.1
        assert front < 0.8 - 0.4
    # without the articulation the door is unexplained: down, but it still moves, so above the front
    plain = video_scores(dets, [track], [], flow)
    for (door, front), (door_up, _) in zip(plain, scores, strict=True):
        assert front < door < 0.8 < door_up


def test_explained_static_part_goes_down() -> None:
    flow = _flow()
    dets = [[_det(FRONT, f)] for f in range(3)]
    track = Track(track_id=0, kind="rotation", frames=(0, 1, 2), detection_indices=(0, 0, 0))
    scores = video_scores(dets, [track], [_articulation((0, 1, 2), (0, 2))], flow)
    assert all(s[0] < 0.8 - 0.4 for s in scores)


def test_with_video_scores_keeps_the_score() -> None:
    dets = [[_det(DOOR)], []]
    out = with_video_scores(dets, [[0.25], []])
    assert out[0][0].video_score == 0.25 and out[0][0].score == 0.8 and out[1] == ()
    with pytest.raises(ValueError, match="one score per detection"):
        with_video_scores(dets, [[0.25, 0.5], []])


# --------------------------------------------------------------------------------------------- deprecated
def test_old_rescoring_warns_and_still_lowers_the_static_front() -> None:
    frames = [_scene(i) for i in range(3)]
    dets = [[_det(DOOR, f), _det(FRONT, f)] for f in range(3)]
    with pytest.warns(DeprecationWarning, match="video_scores"):
        out = me.rescore_by_motion(dets, lambda i: frames[i], TIMES)
    door, front = out[1]
    assert door.score == pytest.approx(0.8)
    assert front.score == pytest.approx(0.8 * 0.35)
    with pytest.warns(DeprecationWarning):
        one = me.rescore_frame([_det(FRONT)], frames[0], [frames[1]])
    assert one[0].score == pytest.approx(0.8 * 0.35)
    with pytest.warns(DeprecationWarning):
        assert me.rescore_by_motion([[_det(DOOR)]], lambda i: frames[i], [0.0])[0][0].score == 0.8  # one frame
    with pytest.warns(DeprecationWarning, match="VideoFlow.partner"):
        assert me.neighbour_positions([0.0, 1 / 30, 2 / 30, 3 / 30, 4 / 30], 3, 0.1) == [0, 4]
    with pytest.warns(DeprecationWarning, match="motion_level"):
        assert me.motion_factor(10.0) == pytest.approx(1.0)


def test_removed_names_say_what_replaced_them() -> None:
    with pytest.raises(AttributeError, match="residual_magnitude"):
        me.residual_map  # noqa: B018
    with pytest.raises(AttributeError, match="frame_motion"):
        me.box_evidence  # noqa: B018
