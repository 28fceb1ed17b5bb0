"""Frame converters: each axis mapping of conventions.py, and round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from arti3d.conventions import (
    camera_to_gltf,
    camera_to_official,
    gltf_to_camera,
    official_annotation_normal_to_camera,
    official_to_camera,
)

vecs = arrays(np.float64, (5, 3), elements=st.floats(-1e3, 1e3))


def test_official_axes_spelled_out() -> None:
    # S-frame: x right, y forward, z up.  Camera: x right, y down, z forward.
    np.testing.assert_array_equal(official_to_camera([1, 0, 0]), [1, 0, 0])  # right stays right
    np.testing.assert_array_equal(official_to_camera([0, 1, 0]), [0, 0, 1])  # forward -> +z
    np.testing.assert_array_equal(official_to_camera([0, 0, 1]), [0, -1, 0])  # up -> -y
    # a fronto-parallel wall: (0, 1, 0) in S is (0, 0, 1) in the camera frame (spec 3.1)
    np.testing.assert_array_equal(camera_to_official([0, 0, 1]), [0, 1, 0])


def test_official_annotated_normals_spelled_out() -> None:
    # The authors' evaluator negates component 1 and keeps the length (no renormalisation).
    np.testing.assert_array_equal(official_annotation_normal_to_camera([0.1, 0.2, 0.3]), [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(official_annotation_normal_to_camera([[0, 2, 0]]), [[0, -2, 0]])
    with pytest.raises(ValueError, match=r"normals must have shape \(\*, 3\). Got \(2,\)"):
        official_annotation_normal_to_camera([0, 1])


def test_gltf_axes_spelled_out() -> None:
    np.testing.assert_array_equal(camera_to_gltf([0, 1, 0]), [0, -1, 0])  # down -> -y (glTF +y is up)
    np.testing.assert_array_equal(camera_to_gltf([0, 0, 1]), [0, 0, -1])  # forward -> -z


@given(vecs)
def test_round_trips(v: np.ndarray) -> None:
    np.testing.assert_array_equal(camera_to_official(official_to_camera(v)), v)
    np.testing.assert_array_equal(official_to_camera(camera_to_official(v)), v)
    np.testing.assert_array_equal(gltf_to_camera(camera_to_gltf(v)), v)


def test_conversions_are_rotations() -> None:
    m = official_to_camera(np.eye(3))
    np.testing.assert_allclose(m @ m.T, np.eye(3))
    assert np.isclose(np.linalg.det(m), 1.0)


def test_bad_shape_raises() -> None:
    with pytest.raises(ValueError, match=r"\(\*, 3\)"):
        official_to_camera([1.0, 2.0])
