"""The flow stage: camera-compensated residuals (whole-map and point-wise), the background homography on images
warped by a known motion, a part moving on its own, pairing by time, and the pair cache."""

from __future__ import annotations

import logging
import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.flow import FlowConfig, PairFlow, VideoFlow, background_homography, dense_flow


def test_residual_magnitude_equals_the_pointwise_residual(rng: np.random.Generator) -> None:
    h, w, scale = 30, 40, 0.5
    hom = np.array([[1.01, 0.02, 3.0], [-0.01, 0.99, -2.0], [1e-4, -2e-4, 1.0]])
    pair = PairFlow(source=0, target=1, flow=rng.normal(size=(h, w, 2)).astype(np.float16), scale=scale,
                    homography=hom, background_inliers=50, texture=np.zeros((h, w), np.float16))
    rows, cols = np.mgrid[0:h, 0:w]
    pts = np.stack([cols.ravel(), rows.ravel()], axis=1) / scale  # the analysis pixel centres, working pixels
    # residual_px interpolates the flow bilinearly: at pixel centres that is the stored value
    expected = np.linalg.norm(pair.residual_px(pts), axis=1).reshape(h, w) * scale
    got = pair.residual_magnitude()
    assert got.shape == (h, w) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-5)  # float32 tolerance
    field = pair.residual_field()  # the residual's direction too, at the same pixel centres
    assert field.shape == (h, w, 2) and field.dtype == np.float32
    np.testing.assert_allclose(field, pair.residual_px(pts).reshape(h, w, 2) * scale, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.hypot(field[..., 0], field[..., 1]), got, rtol=1e-4, atol=1e-5)


# ------------------------------------------------------------------------------------ VideoFlow on real images
W, H = 320, 240
#: A whole-frame translation (working pixels).
SHIFT = np.array([[1.0, 0.0, 3.4], [0.0, 1.0, -2.2], [0.0, 0.0, 1.0]])


def _rotation_about_centre(deg: float, tx: float, ty: float) -> NDArray[np.float64]:
    """A camera roll of ``deg`` about the image centre followed by a shift (tx, ty), source -> target pixels."""
    a = math.radians(deg)
    centre = np.array([[1.0, 0.0, (W - 1) / 2], [0.0, 1.0, (H - 1) / 2], [0.0, 0.0, 1.0]])
    rot = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return np.array([[1.0, 0.0, tx], [0.0, 1.0, ty], [0.0, 0.0, 1.0]]) @ centre @ rot @ np.linalg.inv(centre)


#: A roll with a shift, and one with a little perspective on top.
ROLL = _rotation_about_centre(2.0, 2.5, 1.5)
TILT = _rotation_about_centre(1.0, 1.0, 1.0) @ np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2e-5, 1e-5, 1.0]])

#: Where the texture sits in frame 0 (texture pixels -> frame pixels): the frames are windows into a larger texture.
TEXTURE_TO_FRAME0 = np.array([[1.0, 0.0, -90.0], [0.0, 1.0, -80.0], [0.0, 0.0, 1.0]])

#: DIS on a well textured image matches a known motion to a few hundredths of a pixel (measured: <= 0.1 px for the
#: cases here); half a pixel leaves room for the texture's randomness without accepting a wrong motion.
FLOW_ATOL_PX = 0.5


def _texture(rng: np.random.Generator, h: int, w: int) -> NDArray[np.uint8]:
    """Blurred uniform noise stretched to a standard deviation of 45 grey levels: texture at every pixel."""
    noise = cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 2.0)
    return np.clip((noise - noise.mean()) / noise.std() * 45 + 128, 0, 255).astype(np.uint8)


def _warped(texture: NDArray[np.uint8], texture_to_frame: NDArray[np.float64]) -> NDArray[np.uint8]:
    return np.asarray(cv2.warpPerspective(texture, texture_to_frame, (W, H), flags=cv2.INTER_LINEAR,
                                          borderMode=cv2.BORDER_REFLECT), dtype=np.uint8)


def _rgb(grey: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return np.repeat(grey[:, :, None], 3, axis=2)


def _camera_clip(rng: np.random.Generator, motions: list[NDArray[np.float64]]) -> list[NDArray[np.uint8]]:
    """Frame 0 and one frame per motion (source -> target homography from frame 0), same static scene."""
    big = _texture(rng, 400, 500)
    return [_rgb(_warped(big, m @ TEXTURE_TO_FRAME0)) for m in [np.eye(3), *motions]]


def _apply(hom: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    moved = np.concatenate([points, np.ones((points.shape[0], 1))], axis=1) @ hom.T
    return moved[:, :2] / moved[:, 2:]


def _grid(margin_px: float = 20.0) -> NDArray[np.float64]:
    """8 x 6 points spread over the frame, away from its border (where the flow is extrapolated)."""
    u, v = np.meshgrid(np.linspace(margin_px, W - 1 - margin_px, 8), np.linspace(margin_px, H - 1 - margin_px, 6))
    return np.stack([u.ravel(), v.ravel()], axis=1)


def _video_flow(frames: list[NDArray[np.uint8]], config: FlowConfig | None = None,
                exclude: NDArray[np.bool_] | None = None) -> VideoFlow:
    return VideoFlow(lambda i: frames[i], [k / 30 for k in range(len(frames))], config,
                     exclude=None if exclude is None else (lambda i: exclude))


@pytest.mark.parametrize("truth", [SHIFT, ROLL, TILT], ids=["shift", "roll", "tilt"])
def test_camera_motion_is_the_background_homography(truth: NDArray[np.float64], rng: np.random.Generator) -> None:
    pair = _video_flow(_camera_clip(rng, [truth])).pair(0, 1)
    assert (pair.source, pair.target, pair.scale) == (0, 1, 1.0)
    assert pair.background_inliers >= FlowConfig().min_background_inliers
    pts = _grid()
    np.testing.assert_allclose(_apply(pair.homography, pts), _apply(truth, pts), atol=FLOW_ATOL_PX)
    np.testing.assert_allclose(pair.camera_displacement_px(pts), _apply(truth, pts) - pts, atol=FLOW_ATOL_PX)
    # nothing moves relative to the room: no residual, point-wise or over the whole map (off the reflected border)
    np.testing.assert_allclose(pair.residual_px(pts), 0.0, atol=FLOW_ATOL_PX)
    assert float(np.quantile(pair.residual_magnitude()[20:-20, 20:-20], 0.99)) < FLOW_ATOL_PX


def test_flow_at_a_reduced_analysis_size_is_reported_in_working_pixels(rng: np.random.Generator) -> None:
    frames = _camera_clip(rng, [SHIFT])
    pair = _video_flow(frames, FlowConfig(analysis_side_px=160)).pair(0, 1)
    assert pair.scale == 0.5 and pair.flow.shape == (120, 160, 2) and pair.texture.shape == (120, 160)
    pts = _grid()
    np.testing.assert_allclose(pair.displacement_px(pts), np.broadcast_to([3.4, -2.2], pts.shape), atol=FLOW_ATOL_PX)
    np.testing.assert_allclose(_apply(pair.homography, pts), _apply(SHIFT, pts), atol=FLOW_ATOL_PX)
    # the map is at the analysis size, in analysis pixels: the residual of a pure camera motion is still ~0
    assert float(np.quantile(pair.residual_magnitude()[10:-10, 10:-10], 0.99)) < FLOW_ATOL_PX * pair.scale


#: A 70 x 60 px textured patch (columns 120-189, rows 80-139 in frame 0) that moves on its own.
PATCH = (120, 80, 190, 140)
CAMERA_SHIFT = (2.0, 1.0)
PATCH_SHIFT = (8.0, -3.0)


def _clip_with_moving_patch(rng: np.random.Generator) -> list[NDArray[np.uint8]]:
    """The camera shifts the room by CAMERA_SHIFT; a patch pasted on it moves by PATCH_SHIFT in the image."""
    big, patch = _texture(rng, 400, 500), _texture(rng, PATCH[3] - PATCH[1], PATCH[2] - PATCH[0])
    frames = []
    for (cx, cy), (px, py) in [((0.0, 0.0), (0.0, 0.0)), (CAMERA_SHIFT, PATCH_SHIFT)]:
        grey = _warped(big, np.array([[1.0, 0.0, cx], [0.0, 1.0, cy], [0.0, 0.0, 1.0]]) @ TEXTURE_TO_FRAME0)
        place = np.array([[1.0, 0.0, PATCH[0] + px], [0.0, 1.0, PATCH[1] + py]])
        warped = cv2.warpAffine(patch, place, (W, H), flags=cv2.INTER_LINEAR)
        inside = cv2.warpAffine(np.ones_like(patch), place, (W, H), flags=cv2.INTER_NEAREST) > 0
        frames.append(_rgb(np.where(inside, warped, grey)))
    return frames


@pytest.mark.parametrize("excluded", [False, True], ids=["robust", "excluded"])
def test_a_part_moving_on_its_own_keeps_its_relative_motion_as_residual(excluded: bool,
                                                                        rng: np.random.Generator) -> None:
    """The homography follows the room (RANSAC, or the patch kept out of it); the patch's residual is its shift
    minus the camera's."""
    exclude = np.zeros((H, W), dtype=bool)
    exclude[PATCH[1]:PATCH[3], PATCH[0]:PATCH[2]] = True
    pair = _video_flow(_clip_with_moving_patch(rng), exclude=exclude if excluded else None).pair(0, 1)
    pts = _grid()
    np.testing.assert_allclose(_apply(pair.homography, pts), pts + CAMERA_SHIFT, atol=FLOW_ATOL_PX)
    background = pts[~exclude[pts[:, 1].astype(int), pts[:, 0].astype(int)]]
    np.testing.assert_allclose(pair.residual_px(background), 0.0, atol=FLOW_ATOL_PX)
    # the patch's interior (8 px from its outline: DIS's patches straddling the edge mix both motions)
    u, v = np.meshgrid(np.arange(PATCH[0] + 8, PATCH[2] - 8, 4.0), np.arange(PATCH[1] + 8, PATCH[3] - 8, 4.0))
    inner = np.stack([u.ravel(), v.ravel()], axis=1)
    relative = np.subtract(PATCH_SHIFT, CAMERA_SHIFT)
    np.testing.assert_allclose(np.median(pair.residual_px(inner), axis=0), relative, atol=FLOW_ATOL_PX)
    magnitude = pair.residual_magnitude()
    assert float(np.median(magnitude[v.astype(int), u.astype(int)])) == pytest.approx(np.hypot(*relative),
                                                                                        abs=FLOW_ATOL_PX)


def test_texture_is_large_on_texture_and_zero_on_a_blank_wall(rng: np.random.Generator) -> None:
    grey = _texture(rng, H, W)
    grey[:, : W // 2] = 128  # the left half is a blank wall
    pair = _video_flow([_rgb(grey), _rgb(grey)]).pair(0, 1)
    left, right = pair.texture_at(np.array([[40.0, 120.0], [80.0, 60.0]])), pair.texture_at(np.array([[240.0, 120.0]]))
    np.testing.assert_array_equal(left, 0.0)
    assert right[0] > 20.0  # the flow track's "corner" level (flow_track.track_flow_samples corner_texture)
    # nearest analysis pixel: (240.4, 119.6) reads pixel (240, 120); points outside are clamped to the border
    assert pair.texture_at(np.array([[240.4, 119.6]]))[0] == right[0]
    np.testing.assert_array_equal(pair.texture_at(np.array([[-5.0, -5.0], [1e4, 1e4]])),
                                  [pair.texture[0, 0], pair.texture[-1, -1]])


# ------------------------------------------------------------------------------------ pairing and caching
def test_partner_is_the_frame_gap_s_later() -> None:
    times = [k / 30 for k in range(10)]
    flow = VideoFlow(lambda i: np.zeros((8, 8, 3), np.uint8), times)
    assert [flow.partner(i) for i in range(10)] == [3, 4, 5, 6, 7, 8, 9, 9, 9, None]
    assert len(flow) == 10 and flow.times_s[3] == pytest.approx(0.1)
    # at least the next frame, however short the gap
    short = VideoFlow(lambda i: np.zeros((8, 8, 3), np.uint8), times, FlowConfig(gap_s=0.001))
    assert [short.partner(i) for i in range(9)] == list(range(1, 10))
    # uneven timestamps (a stride, a dropped frame): the nearest in time, not the third next
    uneven = VideoFlow(lambda i: np.zeros((8, 8, 3), np.uint8), [0.0, 0.04, 0.2, 0.22, 0.3], FlowConfig(gap_s=0.1))
    assert [uneven.partner(i) for i in range(5)] == [1, 2, 4, 4, None]


def test_no_frame_is_paired_across_an_exposure_jump(rng: np.random.Generator,
                                                    caplog: pytest.LogCaptureFixture) -> None:
    # a still scene whose exposure jumps as a camera's settles at the start of a clip (the RBO clips' mean grey
    # 169 -> 82 -> 35 over 0.1 s), then climbs by 10 % a frame
    dim = (_texture(rng, H, W) // 2).astype(np.float64)  # mean grey 64
    gains = [1.0, 1.0, 2.4, 2.4, 1.0, 1.1, 1.21]
    frames = [_rgb(np.clip(dim * g, 0, 255).astype(np.uint8)) for g in gains]
    flow = _video_flow(frames, FlowConfig(gap_s=0.001))  # each frame's partner is the next
    with caplog.at_level(logging.DEBUG, logger="arti3d.flow"):
        assert [flow.partner(i) for i in range(7)] == [1, None, 3, None, 5, 6, None]
        flow.partner(1)  # asked again: logged once
    refused = [r.getMessage() for r in caplog.records if "not paired" in r.getMessage()]
    assert len(refused) == 2 and refused[0].startswith("analysed frames 1 and 2 not paired: mean grey 64 and 15")
    assert [flow.steady(0, k) for k in range(7)] == [True, True, False, False, True, True, True]
    # the last frame looks back, where that is steady; none does so across a jump
    assert flow.motion_partner(6) == 5 and flow.motion_partner(1) is None and flow.motion_partner(0) == 1
    jumped = _video_flow(frames[:3], FlowConfig(gap_s=0.001))
    assert jumped.motion_partner(2) is None and jumped.partner(0) == 1
    # inf pairs every frame
    always = _video_flow(frames, FlowConfig(gap_s=0.001, exposure_ratio_max=math.inf))
    assert [always.partner(i) for i in range(7)] == [1, 2, 3, 4, 5, 6, None] and always.motion_partner(6) == 5


def test_pairs_are_computed_once_and_counted(rng: np.random.Generator) -> None:
    flow = _video_flow(_camera_clip(rng, [SHIFT, SHIFT @ SHIFT]))
    first = flow.pair(0, 1)
    assert flow.stats.pairs == 1 and flow.stats.seconds > 0
    assert flow.pair(0, 1) is first and flow.stats.pairs == 1
    assert flow.pair(1, 2) is not first and flow.stats.pairs == 2
    assert flow.pair(0, 2) is not flow.pair(2, 0) and flow.stats.pairs == 4  # a pair is directed


def test_cache_cap_evicts_the_least_recently_used_pair(rng: np.random.Generator) -> None:
    frames = _camera_clip(rng, [SHIFT, SHIFT @ SHIFT, SHIFT @ SHIFT @ SHIFT])
    one_pair_mb = (H * W * 2 * 2 + H * W * 2) / 1e6  # float16 flow and texture
    flow = _video_flow(frames, FlowConfig(cache_mb=2.5 * one_pair_mb))  # room for two pairs
    a, b = flow.pair(0, 1), flow.pair(1, 2)
    assert flow.pair(0, 1) is a  # used again: (1, 2) is now the least recently used
    flow.pair(2, 3)
    assert flow.stats.pairs == 3
    assert flow.pair(0, 1) is a and flow.stats.pairs == 3
    assert flow.pair(1, 2) is not b and flow.stats.pairs == 4  # evicted, computed again
    # a cap of 0 still keeps the last pair
    none = _video_flow(frames, FlowConfig(cache_mb=0.0))
    c = none.pair(0, 1)
    assert none.pair(0, 1) is c
    none.pair(1, 2)
    assert none.pair(0, 1) is not c and none.stats.pairs == 3


# ------------------------------------------------------------------------------------ errors and edge cases
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"gap_s": 0.0}, "gap_s must be a positive"), ({"gap_s": math.nan}, "gap_s must be a positive"),
    ({"analysis_side_px": 16}, "analysis_side_px must be >= 32"), ({"preset": "slow"}, "preset must be one of"),
    ({"min_background_inliers": 3}, "min_background_inliers >= 4"), ({"background_step_px": 0}, "background_step_px"),
    ({"ransac_px": 0.0}, "ransac_px > 0"), ({"cache_mb": -1.0}, "cache_mb >= 0"),
    ({"exposure_ratio_max": 1.0}, "exposure_ratio_max must be > 1"),
    ({"exposure_ratio_max": math.nan}, "exposure_ratio_max must be > 1"),
])
def test_config_rejects_bad_values(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FlowConfig(**kwargs)  # type: ignore[arg-type]


def test_dense_flow_needs_frames_of_one_size() -> None:
    with pytest.raises(ValueError, match=r"same size. Got \(10, 12\) and \(10, 14\)"):
        dense_flow(np.zeros((10, 12), np.uint8), np.zeros((10, 14), np.uint8))


def test_background_homography_falls_back_to_the_identity() -> None:
    rng = np.random.default_rng(0)
    flow = rng.normal(size=(64, 64, 2)).astype(np.float32) * 20.0  # no consistent motion
    everything = np.ones((64, 64), dtype=bool)
    hom, inliers = background_homography(flow, everything, 8, 1.0, 40)  # no background pixel left
    np.testing.assert_array_equal(hom, np.eye(3))
    assert inliers == 0
    hom, inliers = background_homography(flow, None, 8, 1.0, 40)  # 64 samples, random flow: too few agree
    np.testing.assert_array_equal(hom, np.eye(3))
    assert inliers == 0
    shift = np.broadcast_to(np.array([1.5, -0.5], np.float32), (64, 64, 2)).copy()
    hom, inliers = background_homography(shift, None, 8, 1.0, 40)
    np.testing.assert_allclose(hom, [[1, 0, 1.5], [0, 1, -0.5], [0, 0, 1]], atol=1e-6)
    assert inliers == 64


def test_residual_magnitude_is_computed_once_and_read_only() -> None:
    rng = np.random.default_rng(3)
    pair = PairFlow(source=0, target=1, flow=rng.normal(size=(12, 16, 2)).astype(np.float16), scale=0.5,
                    homography=np.eye(3), background_inliers=0, texture=np.ones((12, 16), np.float16))
    first = pair.residual_magnitude()
    assert pair.residual_magnitude() is first  # the motion regions and the video scores share one map
    np.testing.assert_allclose(first, np.hypot(*pair.flow.astype(np.float32).transpose(2, 0, 1)), rtol=1e-6)
    with pytest.raises(ValueError):
        first[0, 0] = 1.0
