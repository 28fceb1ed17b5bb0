"""``articulate.stroke_check``: one direct look at whether an articulation's part really moved (rendered door clips of
``test_flow_video``, their real DIS flow)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from arti3d.articulate import ArticulationConfig, articulate_video
from arti3d.articulate.flow_fit import FlowTrackConfig
from arti3d.articulate.stroke_check import observed_stroke, patch_difference, stroke_pixels
from arti3d.geometry.camera import Camera
from arti3d.results import Articulation
from tests.articulate.test_flow_video import OPENING_DEG, TIMES, _clip, _video_flow

W, H = 320, 240


@pytest.fixture(scope="module")
def camera() -> Camera:
    return Camera.default(W, H)


@pytest.fixture(scope="module")
def turning(camera: Camera) -> tuple[Articulation, np.ndarray]:
    """The turning door's articulation (fitted with the check off) and its mask at the reference frame."""
    frames, detections = _clip(camera, OPENING_DEG)
    cfg = ArticulationConfig()
    off = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, min_stroke_frac=0.0),
                              motion_tracks=dataclasses.replace(cfg.motion_tracks, enabled=False))
    (art,) = articulate_video(detections, camera, off, timestamps_s=TIMES,
                              flow=_video_flow(frames, detections)).articulations
    mask = detections[art.frames.index(art.reference_frame)][0].mask.decode()
    return art, mask


def test_a_turning_doors_stroke_is_seen_where_the_fit_puts_it(camera: Camera, turning) -> None:
    art, mask = turning
    frames, detections = _clip(camera, OPENING_DEG)
    seen = observed_stroke(art, mask, _video_flow(frames, detections), camera, np.arange(len(TIMES)))
    assert seen is not None and seen.first_frame < seen.last_frame
    # the direct pair over the whole stroke loses this fine texture (1.0 px); the chain of short pairs matches the
    # door's patches better and is taken: measured 13.0 px of the fit's 17.3
    assert seen.predicted_px > 10.0
    assert seen.decisive and seen.chained_error < seen.direct_error and seen.observed_px == seen.chained_px
    assert seen.observed_px == pytest.approx(seen.predicted_px, rel=0.35)
    assert seen.observed_frac > ArticulationConfig().flow.min_stroke_frac


def test_no_stroke_is_checked_across_an_exposure_jump(camera: Camera, turning) -> None:
    # the same clip with the camera's exposure doubled from the stroke's last frame on: its one direct pair would
    # be tens of pixels of nothing, so there is no check (and nothing is dropped on it)
    art, mask = turning
    frames, detections = _clip(camera, OPENING_DEG)
    seen = observed_stroke(art, mask, _video_flow(frames, detections), camera, np.arange(len(TIMES)))
    assert seen is not None
    bright = [f if k < seen.last_frame else np.clip(f.astype(np.int32) * 2, 0, 255).astype(np.uint8)
              for k, f in enumerate(frames)]
    flow = _video_flow(bright, detections)
    assert not flow.steady(seen.first_frame, seen.last_frame)
    assert observed_stroke(art, mask, flow, camera, np.arange(len(TIMES))) is None


def test_a_still_door_given_a_turning_fit_is_seen_not_to_move(camera: Camera, turning) -> None:
    art, mask = turning
    frames, detections = _clip(camera, 0.0)
    seen = observed_stroke(art, mask, _video_flow(frames, detections), camera, np.arange(len(TIMES)))
    assert seen is not None and seen.predicted_px > 10.0
    assert max(seen.direct_px, seen.chained_px) < 1.0  # both looks see it stay, decisive or not
    assert seen.observed_px < 1.0 and seen.observed_frac < ArticulationConfig().flow.min_stroke_frac


class _Plain:
    """A flow source whose grey images are one flat level (a part with no texture at all): its flow pairs are the
    wrapped source's."""

    def __init__(self, flow) -> None:
        self._flow = flow

    def partner(self, i: int) -> int | None:
        return self._flow.partner(i)

    def pair(self, i: int, j: int):
        return self._flow.pair(i, j)

    def grey(self, i: int) -> tuple[np.ndarray, float]:
        grey, scale = self._flow.grey(i)
        return np.full_like(grey, 128), scale

    def steady(self, i: int, j: int) -> bool:
        return bool(self._flow.steady(i, j))


def test_where_the_patches_cannot_tell_the_estimates_apart_the_larger_stands(camera: Camera, turning) -> None:
    art, mask = turning
    frames, detections = _clip(camera, OPENING_DEG)
    flow = _video_flow(frames, detections)
    textured = observed_stroke(art, mask, flow, camera, np.arange(len(TIMES)))
    plain = observed_stroke(art, mask, _Plain(flow), camera, np.arange(len(TIMES)))
    assert textured is not None and plain is not None
    # the same two estimates: the direct pair loses the stroke, the chain follows it
    assert plain.direct_px == pytest.approx(textured.direct_px)
    assert plain.chained_px == pytest.approx(textured.chained_px)
    assert plain.direct_px < 0.5 * plain.chained_px
    assert plain.contrast == 0.0 and not plain.decisive
    assert plain.observed_px == pytest.approx(max(plain.direct_px, plain.chained_px))
    # with the patches made the judge whatever they show (the check before stroke_contrast_min), the tie goes to
    # the direct pair
    judged = observed_stroke(art, mask, _Plain(flow), camera, np.arange(len(TIMES)), contrast_min=0.0)
    assert judged is not None and judged.decisive and judged.observed_px == pytest.approx(judged.direct_px)


def test_stroke_pixels_move_by_the_fitted_values(camera: Camera, turning) -> None:
    art, mask = turning
    reference = float(art.values_deg_or_m[art.frames.index(art.reference_frame)])
    pixels = stroke_pixels(art, mask, camera, reference, reference)
    assert pixels is not None
    at_first, at_last = pixels
    assert np.allclose(at_first, at_last)  # no change of value, no motion
    rows, cols = np.nonzero(mask)
    assert mask[np.clip(np.rint(at_first[:, 1]).astype(int), 0, H - 1),
                np.clip(np.rint(at_first[:, 0]).astype(int), 0, W - 1)].mean() > 0.99  # the reference pixels
    moved = stroke_pixels(art, mask, camera, reference, reference + 20.0)
    assert moved is not None and float(np.median(np.linalg.norm(moved[1] - moved[0], axis=1))) > 3.0
    assert stroke_pixels(art, np.zeros_like(mask), camera, 0.0, 1.0) is None


def test_patch_difference_is_zero_on_the_same_patch_and_grows_off_it() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (40, 40)).astype(np.uint8)
    at = np.array([[20.0, 20.0], [10.5, 12.25]])
    assert np.allclose(patch_difference(image, image, at, at), 0.0)
    shifted = np.roll(image, 3, axis=1)  # the target moved 3 px to the right
    assert np.allclose(patch_difference(image, shifted, at, at + [3.0, 0.0]), 0.0, atol=1e-4)
    assert np.all(patch_difference(image, shifted, at, at) > 20.0)


def test_stroke_contrast_min_must_be_a_non_negative_share() -> None:
    assert FlowTrackConfig(stroke_contrast_min=0.0).stroke_contrast_min == 0.0
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="stroke_contrast_min"):
            FlowTrackConfig(stroke_contrast_min=bad)
