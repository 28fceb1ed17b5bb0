"""The Flow+Normal baseline on rendered frames whose flow is real (DIS on a moving textured rectangle)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.articulate.flow_normal import (
    FITTED_BIAS,
    FITTED_WEIGHTS,
    FlowNormalConfig,
    fit_recognition_weights,
    flow_normal_detections,
    frame_flow_map,
    recognition_features,
    recognition_score,
)
from arti3d.flow import VideoFlow
from arti3d.geometry.boxes import box_iou
from arti3d.geometry.masks import rle_to_mask
from arti3d.results import FrameDetection

from .flow_scenes import X0, X1, Y0, Y1, H, N, W, render_frames, slide, static, swing


def _flow(frames: list[NDArray[np.uint8]], exclude: NDArray[np.bool_] | None = None) -> VideoFlow:
    return VideoFlow(lambda i: frames[i], [k / 30 for k in range(N)],
                     exclude=None if exclude is None else (lambda i: exclude))


def _run(motion: Callable[[int], NDArray[np.float64]], **kwargs: object) -> list[list[FrameDetection]]:
    return flow_normal_detections(_flow(render_frames(motion)), list(range(N)), W, H, **kwargs)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------- smoke / shape
def test_one_detection_per_frame_in_working_pixels() -> None:
    out = _run(slide)
    assert len(out) == N
    for k, frame in enumerate(out):
        assert len(frame) == 1
        det = frame[0]
        assert det.frame_index == k and 0.0 <= det.score <= 1.0
        x1, y1, x2, y2 = det.box_xyxy_px
        assert 0 <= x1 < x2 <= W and 0 <= y1 < y2 <= H
        assert det.mask is not None and rle_to_mask(det.mask).shape == (H, W)
        assert det.plane_normal is None  # no detector detections were given


def test_static_video_gives_no_detection() -> None:
    assert all(frame == [] for frame in _run(static))


def test_single_frame_video_gives_no_detection() -> None:
    frames = render_frames(slide)[:1]
    flow = VideoFlow(lambda i: frames[i], [0.0])
    assert flow_normal_detections(flow, [0], W, H) == [[]]


# --------------------------------------------------------------------------------------------- values
def test_sliding_rectangle_is_a_translation_along_its_motion() -> None:
    for k, frame in enumerate(_run(slide)[:-1]):  # the last frame is compared with an earlier one
        det = frame[0]
        truth = (X0 + 3.0 * k, Y0, X1 + 3.0 * k, Y1)
        assert box_iou(np.array([det.box_xyxy_px]), np.array([truth]))[0, 0] > 0.7
        assert det.kind == "translation"
        d = det.translation_direction()
        assert d is not None
        # DIS on a 4-px-blurred texture: within 10 degrees of the true motion (sign-free)
        assert math.degrees(math.acos(min(1.0, abs(float(d[0]))))) < 10.0


def test_closing_door_is_a_rotation_about_its_hinge() -> None:
    for frame in _run(swing)[:4]:
        det = frame[0]
        assert det.kind == "rotation"
        line = det.rotation_axis_line(W, H)
        assert line is not None
        x1, y1, x2, y2 = line
        # vertical (within 10 deg) and within 8 px (10 % of the door's width) of the hinge column x = X0
        assert abs(math.degrees(math.atan2(x2 - x1, y2 - y1))) % 180 < 10 or \
            abs(math.degrees(math.atan2(x2 - x1, y2 - y1))) % 180 > 170
        assert abs((x1 + x2) / 2 - X0) < 8.0


def test_person_mask_over_the_part_removes_it() -> None:
    person = np.zeros((H, W), dtype=bool)
    person[:, 60:220] = True  # covers every position of the sliding rectangle
    frames = render_frames(slide)
    flow = _flow(frames, exclude=person)
    out = flow_normal_detections(flow, list(range(N)), W, H, occluders=[person] * N)
    assert all(frame == [] for frame in out)


def test_normal_is_the_score_and_iou_weighted_mean_of_overlapping_detections() -> None:
    def det(box: tuple[float, float, float, float], score: float, n: tuple[float, float, float]) -> FrameDetection:
        return FrameDetection(frame_index=0, box_xyxy_px=box, score=score, kind="rotation", plane_normal=n)

    s = math.sqrt(0.5)
    far = det((0, 0, 10, 10), 0.9, (1.0, 0.0, 0.0))  # does not overlap: ignored
    near = [det((X0, Y0, X1, Y1), 0.8, (0.0, 0.0, 1.0)), det((X0, Y0, X1, Y1), 0.8, (s, 0.0, s))]
    out = _run(slide, detections=[[far, *near]] * N)
    n = out[0][0].plane_normal
    assert n is not None
    expected = np.array([s, 0.0, 1.0 + s]) / np.linalg.norm([s, 0.0, 1.0 + s])  # equal weights: the bisector
    np.testing.assert_allclose(n, expected, atol=1e-9)


def test_features_are_fractions_above_thresholds() -> None:
    frames = render_frames(slide)
    fmap = frame_flow_map(_flow(frames), 0, W, H, None, FlowNormalConfig())
    assert fmap is not None
    fmap = dataclasses.replace(fmap, magnitude=np.array([[0.0, 1.0], [2.0, 3.0]], np.float32),
                               valid=np.array([[True, True], [True, False]]))
    np.testing.assert_allclose(recognition_features(fmap, (0.5, 1.5, 5.0)), [2 / 3, 1 / 3, 0.0])
    fmap = dataclasses.replace(fmap, valid=np.zeros((2, 2), bool))
    np.testing.assert_allclose(recognition_features(fmap, (0.5,)), [0.0])


def test_magnitude_is_in_reference_pixels_per_gap() -> None:
    frames = render_frames(slide)
    fmap = frame_flow_map(_flow(frames), 2, W, H, None, FlowNormalConfig())
    assert fmap is not None
    inside = fmap.magnitude[Y0 + 20:Y1 - 20, X0 + 26:X1 - 10]
    # 3 px per frame at 30 fps over the 3-frame (0.1 s) pair is 9 px; the 240-px frame is scaled to 480: 18
    assert abs(float(np.median(inside)) - 18.0) < 1.0


def test_recognition_score_hand_computed() -> None:
    assert recognition_score([0.0], [1.0], 0.0) == 0.5
    assert recognition_score([1.0, 2.0], [1.0, -0.25], math.log(3.0) - 0.5) == pytest.approx(0.75)
    assert recognition_score([1e6], [1.0], 0.0) == 1.0 and recognition_score([-1e6], [1.0], 0.0) == 0.0


def test_fit_recognition_weights_is_a_stationary_point(rng: np.random.Generator) -> None:
    x = rng.uniform(0, 0.2, (400, 3))
    y = (rng.uniform(size=400) < 1 / (1 + np.exp(-(30 * x[:, 0] - 10 * x[:, 2] - 1)))).astype(float)
    l2 = 1e-3
    w, b = fit_recognition_weights(x, y, l2=l2)
    p = np.array([recognition_score(row, w, b) for row in x])
    std = x.std(axis=0)
    # the gradient of the penalised log-loss in the standardised coordinates vanishes at the optimum
    grad_w = (x - x.mean(axis=0)).T @ (p - y) / std + l2 * len(y) * np.asarray(w) * std
    np.testing.assert_allclose(grad_w, 0.0, atol=1e-6)
    assert abs(float(np.sum(p - y))) < 1e-6
    assert w[0] > 0 > w[2]


def test_fitted_weights_match_the_default_thresholds() -> None:
    cfg = FlowNormalConfig()
    assert cfg.weights == FITTED_WEIGHTS and cfg.bias == FITTED_BIAS
    assert len(FITTED_WEIGHTS) == len(cfg.thresholds_px)


# --------------------------------------------------------------------------------------------- exceptions
@pytest.mark.parametrize(("field", "value", "match"), [
    ("thresholds_px", (), "thresholds_px"), ("weights", (1.0,), "one weight per threshold"),
    ("box_threshold_px", 0.0, "box_threshold_px"), ("max_boxes", 0, "max_boxes"),
    ("min_box_area", 1.0, "min_box_area"), ("person_margin", -0.1, "person_margin")])
def test_config_rejects_bad_values(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FlowNormalConfig(**{field: value})  # type: ignore[arg-type]


def test_fit_rejects_one_class() -> None:
    with pytest.raises(ValueError, match="both classes"):
        fit_recognition_weights(np.zeros((4, 2)), np.ones(4))
    with pytest.raises(ValueError, match=r"\(N, K\)"):
        fit_recognition_weights(np.zeros((4, 2)), np.ones(3))


def test_wrong_lengths_are_rejected() -> None:
    frames = render_frames(slide)
    with pytest.raises(ValueError, match="occluders must have one entry per analysed frame"):
        flow_normal_detections(_flow(frames), list(range(N)), W, H, occluders=[None])
