"""Rigid motions: Rodrigues vs scipy, composition and inverse, batching, 4x4 forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from arti3d.geometry.motion import (
    rotate_points,
    rotation_4x4,
    rotation_matrices,
    rotation_rt,
    translate_points,
    translation_4x4,
)

dirs = arrays(np.float64, 3, elements=st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 0.1)
angles = st.floats(-2 * np.pi, 2 * np.pi)


@given(dirs, angles)
def test_matches_scipy_rotvec(direction: np.ndarray, a: float) -> None:
    k = direction / np.linalg.norm(direction)
    np.testing.assert_allclose(rotation_matrices(k, [a])[0], Rotation.from_rotvec(k * a).as_matrix(), atol=1e-12)


@given(dirs, angles, angles)
def test_composition_and_inverse(direction: np.ndarray, a: float, b: float) -> None:
    ra, rb, rab = rotation_matrices(direction, [a, b, a + b])
    np.testing.assert_allclose(ra @ rb, rab, atol=1e-12)
    np.testing.assert_allclose(ra @ rotation_matrices(direction, [-a])[0], np.eye(3), atol=1e-12)


def test_right_hand_rule_hand_computed() -> None:
    # +90 deg about +z takes +x to +y.
    np.testing.assert_allclose(rotation_matrices([0, 0, 1], [np.pi / 2])[0] @ [1, 0, 0], [0, 1, 0], atol=1e-15)


@given(dirs, arrays(np.float64, 3, elements=st.floats(-5, 5)), arrays(np.float64, 4, elements=angles))
def test_axis_points_are_fixed_and_batching(direction: np.ndarray, point: np.ndarray, a: np.ndarray) -> None:
    on_axis = np.stack([point, point + 2.0 * direction])
    out = rotate_points(on_axis, point, direction, a)
    assert out.shape == (4, 2, 3)
    np.testing.assert_allclose(out, np.broadcast_to(on_axis, out.shape), atol=1e-9)
    rot, t = rotation_rt(point, direction, a)
    h = rotation_4x4(point, direction, a)
    np.testing.assert_allclose(h[:, :3, :3], rot)
    np.testing.assert_allclose(h[:, :3, 3], t)
    # a 4x4 and its inverse
    np.testing.assert_allclose(h[1] @ np.linalg.inv(h[1]), np.eye(4), atol=1e-9)


def test_translation() -> None:
    pts = np.zeros((3, 3))
    out = translate_points(pts, [0, 0, 2], [0.0, 0.5, -1.0])
    np.testing.assert_allclose(out[:, 0, 2], [0.0, 0.5, -1.0])
    h = translation_4x4([1, 0, 0], [0.25])
    np.testing.assert_allclose(h[0, :3, 3], [0.25, 0, 0])
    with pytest.raises(ValueError, match="non-zero"):
        translation_4x4([0, 0, 0], [1.0])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        translate_points(np.zeros(3), [1, 0, 0], [1.0])


@pytest.mark.parametrize(("old", "new"), [("rotation_about_axis", "rotation_rt"), ("rotation_about_axis_4x4",
                                          "rotation_4x4"), ("rotate_about_axis", "rotate_points"),
                                         ("translate_along", "translate_points")])
def test_old_motion_names_are_deprecated_aliases(old: str, new: str) -> None:
    import arti3d.geometry
    from arti3d.geometry import motion

    with pytest.warns(DeprecationWarning, match=new):
        assert getattr(motion, old) is getattr(motion, new)
    with pytest.warns(DeprecationWarning, match=new):
        assert getattr(arti3d.geometry, old) is getattr(motion, new)
