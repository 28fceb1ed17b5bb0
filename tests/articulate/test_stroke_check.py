"""``articulate.stroke_check``: one direct look at whether an articulation's part really moved (rendered door clips of
``test_flow_video``, their real DIS flow)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from arti3d.articulate import ArticulationConfig, articulate_video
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
    assert seen.observed_px == pytest.approx(seen.predicted_px, rel=0.35)
    assert seen.observed_frac > ArticulationConfig().flow.min_stroke_frac


def test_a_still_door_given_a_turning_fit_is_seen_not_to_move(camera: Camera, turning) -> None:
    art, mask = turning
    frames, detections = _clip(camera, 0.0)
    seen = observed_stroke(art, mask, _video_flow(frames, detections), camera, np.arange(len(TIMES)))
    assert seen is not None and seen.predicted_px > 10.0
    assert seen.observed_px < 1.0 and seen.observed_frac < ArticulationConfig().flow.min_stroke_frac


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
