"""The part polygon shared by the 3D exporters: lifting, reference state, triangulation."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.export.part_geometry import build_part_model, state_transforms, triangulate_polygon
from arti3d.geometry.masks import mask_to_rle
from arti3d.results import Track, VideoResult
from tests.export.helpers import OUTLINE_TOL_PX, outline_error_px
from tests.export.scenes import Scene, door_scene, drawer_scene


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


@pytest.mark.parametrize("make", [door_scene, drawer_scene])
@pytest.mark.parametrize("reference_position", [0, 8])
def test_part_model_is_the_reference_state_part(make: Callable[[], Scene], reference_position: int) -> None:
    """Whichever frame the outline comes from, the model is the part in the reference state (angle 0)."""
    scene = make()
    r = scene.result
    art = dataclasses.replace(r.articulations[0], reference_frame=r.video.frame_indices[reference_position])
    part = build_part_model(dataclasses.replace(r, articulations=(art,)), art)
    assert part is not None
    assert part.texture_position == reference_position
    np.testing.assert_allclose(art.plane.signed_distance(part.vertices_m), 0.0, atol=1e-9)
    assert outline_error_px(part.vertices_m, scene.corners_ref_m, r.camera) < OUTLINE_TOL_PX
    for j, corners in enumerate(scene.corners_m):
        assert outline_error_px(part.vertices_at(j), corners, r.camera) < OUTLINE_TOL_PX
    # UVs are the outline's pixels in the texture frame
    uv_px = part.uv * [r.camera.width, r.camera.height] - 0.5
    np.testing.assert_allclose(uv_px, part.outline_px, atol=1e-9)
    np.testing.assert_allclose(art.axis.distance_to(part.pivot_m[None]), 0.0, atol=1e-12)


def test_part_model_uses_best_detection_when_reference_frame_has_none() -> None:
    scene = door_scene()
    r = scene.result
    art = dataclasses.replace(r.articulations[0], reference_frame=r.video.frame_indices[5])  # the gap frame
    part = build_part_model(r, art)
    assert part is not None and part.texture_position != 5
    assert outline_error_px(part.vertices_m, scene.corners_ref_m, r.camera) < OUTLINE_TOL_PX


def test_part_model_none_without_track(caplog: pytest.LogCaptureFixture) -> None:
    r = door_scene().result
    orphan = VideoResult(video=r.video, camera=r.camera, detections=r.detections,
                         tracks=(Track(track_id=99, kind="rotation", frames=(0,), detection_indices=(0,)),),
                         articulations=r.articulations)
    assert build_part_model(orphan, orphan.articulations[0]) is None
    assert "no detection of its track" in caplog.text


def test_state_transforms_hand_values() -> None:
    art = door_scene().result.articulations[0]
    T = state_transforms(art)  # noqa: N806
    assert T.shape == (len(art.frames), 4, 4)
    np.testing.assert_allclose(T[0], np.eye(4), atol=1e-12)
    a = np.radians(55.0)  # last frame: 55 degrees about +y through (-0.4, 0, 2)
    hinge_to_free_edge = np.array([0.8, 0.0, 0.0])
    moved = T[-1, :3, :3] @ (np.array([-0.4, 0, 2]) + hinge_to_free_edge) + T[-1, :3, 3]
    np.testing.assert_allclose(moved, [-0.4 + 0.8 * np.cos(a), 0.0, 2.0 - 0.8 * np.sin(a)], atol=1e-12)


def test_triangulate_concave_polygon() -> None:
    ell = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)  # an L, area 6
    tris = triangulate_polygon(ell)
    assert tris.shape == (4, 3)
    total = sum(_area(ell[t]) for t in tris)
    assert total == pytest.approx(6.0)
    with pytest.raises(ValueError, match="K >= 3"):
        triangulate_polygon(ell[:2])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.3, 1.0), min_size=3, max_size=24), st.booleans())
def test_triangulate_star_polygons_cover_the_area(radii: list[float], clockwise: bool) -> None:
    k = len(radii)
    angles = np.linspace(0, 2 * np.pi, k, endpoint=False)
    poly = np.stack([np.cos(angles) * radii, np.sin(angles) * radii], axis=1)
    if clockwise:
        poly = poly[::-1]
    tris = triangulate_polygon(poly)
    assert tris.shape == (k - 2, 3)
    assert sum(_area(poly[t]) for t in tris) == pytest.approx(_area(poly), rel=1e-9)


def test_part_model_falls_back_to_the_box_for_a_mask_of_another_size(caplog: pytest.LogCaptureFixture) -> None:
    scene = door_scene()
    r = scene.result
    det = r.detections[0][0]
    small = mask_to_rle(np.zeros((60, 80), dtype=bool))
    dets = ((dataclasses.replace(det, mask=small),), *r.detections[1:])
    part = build_part_model(dataclasses.replace(r, detections=dets), r.articulations[0])
    assert part is not None and "mask size 80x60" in caplog.text
    x1, y1, x2, y2 = det.box_xyxy_px
    np.testing.assert_allclose(part.outline_px, [[x1, y1], [x2, y1], [x2, y2], [x1, y2]])
    # the box is the mask's pixel-edge extent: within a pixel of the true outline
    assert outline_error_px(part.vertices_m, scene.corners_ref_m, r.camera) < 1.5


def test_part_model_of_a_motion_track_comes_from_its_recorded_outline(caplog: pytest.LogCaptureFixture) -> None:
    """A motion-sourced articulation has no detections in the result; its ``part_outline_px`` (the part at the
    reference frame) is lifted instead, and gives the same part as the detections would."""
    scene = door_scene()
    r = scene.result
    art = r.articulations[0]
    j = art.frames.index(art.reference_frame)
    T_ref = state_transforms(art)[j]  # noqa: N806 - transform name
    corners = scene.corners_ref_m @ T_ref[:3, :3].T + T_ref[:3, 3]
    outline = tuple((float(u), float(v)) for u, v in r.camera.project(corners))
    motion = dataclasses.replace(art, track_id=42, source="motion", part_outline_px=outline)
    no_tracks = dataclasses.replace(r, tracks=(), articulations=(motion,))
    part = build_part_model(no_tracks, motion)
    assert part is not None and "no detection" not in caplog.text
    assert r.video.frame_indices[part.texture_position] == art.reference_frame
    assert outline_error_px(part.vertices_m, scene.corners_ref_m, r.camera) < OUTLINE_TOL_PX
    without = dataclasses.replace(motion, part_outline_px=None)
    assert build_part_model(dataclasses.replace(no_tracks, articulations=(without,)), without) is None
