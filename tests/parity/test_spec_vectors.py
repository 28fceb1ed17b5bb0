"""Parity with the official code: the worked example of spec section 2.5 and the vectors of section 10."""

from __future__ import annotations

import numpy as np

from arti3d.geometry.axis2d import decode_axis_official, encode_axis
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane, plane_offset_from_depth
from tests.tolerances import SPEC_PRINTED_ATOL


def test_encode_worked_example_spec_2_5() -> None:
    # GT box (100, 50, 300, 400) -> centre (200, 225); axis (120, 60)-(130, 390).
    center = ((100 + 300) / 2, (50 + 400) / 2)
    target = encode_axis((120, 60, 130, 390), center)
    np.testing.assert_allclose(target, [0.0302891, -0.9995412, 0.7496559], atol=SPEC_PRINTED_ATOL)
    theta_deg = np.degrees(np.arctan2(target[0], target[1])) % 360
    np.testing.assert_allclose(theta_deg, 178.264, atol=5e-4)
    np.testing.assert_allclose(target[2] * 100, 74.97, atol=5e-3)


def test_decode_worked_example_spec_2_5() -> None:
    target = encode_axis((120, 60, 130, 390), (200, 225))
    assert decode_axis_official(*target, (200, 225)) == (118, 0, 132, 479)


def test_decode_prediction_example_spec_2_5() -> None:
    t = np.radians(178.0)
    assert decode_axis_official(np.sin(t), np.cos(t), 0.70, (200, 225)) == (122, 0, 138, 479)


def test_decode_official_degenerate_cases() -> None:
    # sin == 0 -> vertical line through the foot point; cos == 0 -> horizontal line.
    assert decode_axis_official(0.0, 1.0, 0.5, (200, 225)) == (250, 0, 250, 479)
    assert decode_axis_official(1.0, 0.0, 0.25, (200, 225)) == (0, 250, 639, 250)
    # Translation GT [0, 0] with offset 0 decodes to a vertical line through the centre (spec 2.4 quirk).
    assert decode_axis_official(0.0, 0.0, 0.0, (200.7, 225)) == (200, 0, 200, 479)
    # A line entirely outside the image -> the official fallback (0, 0, 1, 1).
    s, c = np.sin(np.radians(30.0)), np.cos(np.radians(30.0))
    assert decode_axis_official(s, c, 20.0, (320, 240)) == (0, 0, 1, 1)


def test_plane_offset_recovered_exactly_from_synthetic_depth_spec_10_3() -> None:
    # K = 571.623718 / (319.5, 239.5): the default camera at 640x480.
    cam = Camera.default(640, 480)
    np.testing.assert_array_equal(cam.K, [[571.623718, 0, 319.5], [0, 571.623718, 239.5], [0, 0, 1]])
    plane = Plane.from_normal_offset([0.2, -0.3, 0.93], 1.7)
    depth = plane.intersect_rays(cam.rays(cam.pixel_grid()))[..., 2]
    mask = np.zeros((480, 640), dtype=bool)
    mask[100:300, 200:500] = True
    d = plane_offset_from_depth(depth, mask, plane.normal, cam)
    assert d is not None
    np.testing.assert_allclose(d, plane.offset_m, rtol=0, atol=1e-12)
