"""The analytic planar renderer, textures, motion timelines and the generator's configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import polygon_to_mask
from arti3d.synth.config import SynthConfig
from arti3d.synth.effects import motion_kernel
from arti3d.synth.motion import camera_shake, sample_timeline, static_timeline
from arti3d.synth.render import MipTexture, clip_near, render_surfaces
from arti3d.synth.shapes import LABEL_FRONT, Sampler, rect
from arti3d.synth.textures import MATERIALS, Texture, make_material

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def _flat(value: int = 200) -> MipTexture:
    return MipTexture(Texture(image=np.full((32, 32, 3), value, np.uint8), tile_m=1.0, wrap=True, name="flat"))


def test_quad_depth_is_exact_ray_plane_depth():
    cam = Camera.default(160, 120)
    tilt = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    ey = np.cross(tilt, X)
    quad = rect([-0.5, -0.4, 2.0], X, ey, 1.0, 0.8, texture=0, label=LABEL_FRONT)
    frame = render_surfaces([quad], [_flat()], cam, exact_labels=frozenset({LABEL_FRONT}))
    v, u = np.nonzero(frame.index == 0)
    assert u.size > 1000
    pts = cam.unproject(np.stack([u, v], -1).astype(float), frame.depth_m[v, u])
    n = quad.normal
    assert np.max(np.abs(pts @ n - n @ quad.origin)) < 1e-5
    expected = polygon_to_mask(cam.project(quad.vertices), 120, 160)
    assert np.array_equal(frame.index == 0, expected)


def test_nearer_surface_wins_the_z_test():
    cam = Camera.default(160, 120)
    far = rect([-4.0, -4.0, 5.0], X, Y, 8.0, 8.0, texture=0)
    near = rect([-0.3, -0.3, 2.0], X, Y, 0.6, 0.6, texture=1)
    frame = render_surfaces([far, near], [_flat(50), _flat(250)], cam)
    centre = frame.index[60, 80]
    assert centre == 1 and frame.albedo[60, 80, 0] == 250
    assert frame.index[2, 2] == 0 and abs(frame.depth_m[60, 80] - 2.0) < 1e-6


def test_clip_near_keeps_the_part_in_front():
    poly = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    out = clip_near(poly, 0.1)
    assert out[:, 2].min() >= 0.1 - 1e-12 and len(out) == 4
    assert len(clip_near(poly - [0, 0, 5], 0.1)) == 0


@pytest.mark.parametrize("name", sorted(MATERIALS))
def test_materials_are_rgb_and_seeded(name):
    a = make_material(np.random.default_rng(3), name)
    b = make_material(np.random.default_rng(3), name)
    assert a.image.dtype == np.uint8 and a.image.ndim == 3 and a.image.shape[2] == 3
    assert np.array_equal(a.image, b.image) and a.tile_m == b.tile_m > 0
    assert a.image.std() > 0.5  # not a flat colour


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 120))
def test_timeline_starts_closed_or_partial_and_moves_with_varying_speed(seed, frames):
    tl = sample_timeline(Sampler(np.random.default_rng(seed)), frames, math.radians(90.0))
    v = tl.values
    assert v.shape == (frames,) and np.all(v >= -1e-12) and np.all(v <= math.radians(90.0) + 1e-12)
    speed = np.abs(np.diff(v))
    assert speed.max() > 0 or frames < 4
    moving = speed[speed > 1e-9]
    if moving.size >= 8:  # a few steps can be alike by chance: seed 79 over 8 frames, two strokes of two equal steps
        assert moving.std() > 0.05 * moving.mean()  # never a constant velocity
    assert tl.reach.min() >= 0 and tl.reach.max() <= 1 and np.all(tl.reach[tl.holding] == 1.0)


def test_static_timeline_never_moves():
    tl = static_timeline(Sampler(np.random.default_rng(1)), 40)
    assert np.all(tl.values == 0.0) and tl.pattern == "static"


def test_camera_shake_starts_at_identity_and_stays_small():
    rots, trans = camera_shake(Sampler(np.random.default_rng(4)), 90, 30.0, 1.0)
    assert np.allclose(rots[0], np.eye(3)) and np.allclose(trans[0], 0.0)
    angles = np.degrees(np.arccos(np.clip((np.trace(rots, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert angles.max() < 3.0 and np.abs(trans).max() < 0.03
    rots0, trans0 = camera_shake(Sampler(np.random.default_rng(4)), 90, 30.0, 0.0)
    assert np.allclose(rots0, np.eye(3)) and np.all(trans0 == 0)


def test_motion_kernel_is_normalised_line():
    assert motion_kernel(np.array([0.3, 0.2])) is None
    k = motion_kernel(np.array([5.0, 0.0]))
    assert k is not None and abs(k.sum() - 1.0) < 1e-6 and np.count_nonzero(k.sum(axis=1)) == 1


@pytest.mark.parametrize(("field", "value", "match"), [
    ("width", 33, "even"), ("num_frames", 1, "num_frames"), ("negative_fraction", 1.5, "negative_fraction"),
    ("categories", ("toaster",), "categories"), ("depth_frames", "some", "depth_frames"),
    ("render_frames", "odd", "render_frames"), ("shake", -1.0, "shake"), ("fps", 0.0, "fps"),
])
def test_config_rejects_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        SynthConfig(**{field: value})


def test_config_round_trips_and_keyframes_follow_the_spec():
    cfg = SynthConfig()
    assert cfg.keyframes == (5, 15, 25, 35, 45, 55, 65, 75, 85)
    assert SynthConfig.from_dict(cfg.to_dict()) == cfg
