"""articulation.urdf: parsed with yourdfpy; joint type, axis, limits and motion against the known geometry."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from arti3d.conventions import official_to_camera
from arti3d.export.urdf import URDF_NAME, camera_to_urdf, write_urdf
from arti3d.geometry.motion import rotate_points, translate_points
from tests.export.helpers import OUTLINE_TOL_PX, outline_error_px
from tests.export.scenes import Scene, door_scene, drawer_scene, negative_scene


def _obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


@pytest.fixture(params=["door", "drawer"])
def exported(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[Scene, list[Path], yourdfpy.URDF]:
    scene = door_scene() if request.param == "door" else drawer_scene()
    paths = write_urdf(scene.result, tmp_path, scene.provider)
    robot = yourdfpy.URDF.load(str(tmp_path / URDF_NAME), build_scene_graph=True, load_meshes=True)
    return scene, paths, robot


def test_urdf_parses_and_validates(exported: tuple[Scene, list[Path], yourdfpy.URDF]) -> None:
    _, paths, robot = exported
    assert paths[-1].name == URDF_NAME
    assert all(p.is_file() and p.stat().st_size > 0 for p in paths)
    assert not [p for p in paths[-1].parent.rglob(".*")]  # no temporary files left behind
    assert robot.validate()
    assert robot.link_map.keys() == {"base", "part_7"}
    assert set(robot.scene.geometry) == {"base.obj", "part_7.obj"}  # yourdfpy (trimesh) loaded both meshes


def test_urdf_joint_matches_articulation(exported: tuple[Scene, list[Path], yourdfpy.URDF]) -> None:
    scene, _, robot = exported
    art = scene.result.articulations[0]
    joint = robot.joint_map["joint_7"]
    assert joint.parent == "base" and joint.child == "part_7"
    assert joint.type == ("revolute" if art.kind == "rotation" else "prismatic")
    np.testing.assert_allclose(official_to_camera(joint.axis), art.axis.d, atol=1e-12)
    values = art.angles_rad if art.kind == "rotation" else np.asarray(art.displacement_m)
    assert joint.limit.lower == pytest.approx(values.min(), abs=1e-12)
    assert joint.limit.upper == pytest.approx(values.max(), abs=1e-12)
    if art.kind == "rotation":
        assert joint.limit.upper == pytest.approx(np.radians(55.0))  # radians, not degrees
        origin_cam = official_to_camera(joint.origin[:3, 3])
        np.testing.assert_allclose(art.axis.distance_to(origin_cam[None]), 0.0, atol=1e-12)  # origin on the axis
    else:
        assert joint.limit.upper == pytest.approx(0.3)  # metres
    np.testing.assert_allclose(joint.origin[:3, :3], np.eye(3))


def test_urdf_joint_moves_part_like_the_articulation(exported: tuple[Scene, list[Path], yourdfpy.URDF]) -> None:
    scene, paths, robot = exported
    art = scene.result.articulations[0]
    local = _obj_vertices(next(p for p in paths if p.name == "part_7.obj"))
    values = art.angles_rad if art.kind == "rotation" else np.asarray(art.displacement_m)

    def world_at(q: float) -> np.ndarray:
        robot.update_cfg({"joint_7": q})
        T = robot.get_transform("part_7", "base")  # noqa: N806
        return official_to_camera(local @ T[:3, :3].T + T[:3, 3])

    reference = world_at(0.0)
    assert outline_error_px(reference, scene.corners_ref_m, scene.result.camera) < OUTLINE_TOL_PX
    for k, corners in enumerate(scene.corners_m):
        moved = world_at(float(values[k]))
        if art.kind == "rotation":
            expected = rotate_points(reference, art.axis.p, art.axis.d, values[k])[0]
        else:
            expected = translate_points(reference, art.axis.d, values[k])[0]
        np.testing.assert_allclose(moved, expected, atol=1e-9)
        assert outline_error_px(moved, corners, scene.result.camera) < OUTLINE_TOL_PX


def test_urdf_frame_is_z_up() -> None:
    # camera y points down, so camera "up" (0, -1, 0) is URDF +z; the viewing direction is URDF +y
    np.testing.assert_allclose(camera_to_urdf(np.array([0.0, -1.0, 0.0])), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(camera_to_urdf(np.array([0.0, 0.0, 1.0])), [0.0, 1.0, 0.0])


def test_urdf_world_stands_on_the_rooms_up_direction(tmp_path: Path) -> None:
    # the door scene's hinge is the camera's vertical; told that the room's up leans 53 deg from the camera's -y
    # (a camera pitched down onto the door), the world's z follows the room: the same hinge is now 53 deg off z
    # in the URDF, and the up direction itself is +z
    up = np.array([0.0, -0.6, -0.8])
    np.testing.assert_allclose(camera_to_urdf(up, up), [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(camera_to_urdf(np.array([0.0, 0.0, 1.0]), up), [0.0, 0.6, -0.8], atol=1e-12)
    scene = door_scene()
    art = scene.result.articulations[0]
    tilted = dataclasses.replace(scene.result, articulations=(dataclasses.replace(
        art, up_direction=(0.0, -0.6, -0.8)),))
    write_urdf(tilted, tmp_path, scene.provider)
    robot = yourdfpy.URDF.load(str(tmp_path / URDF_NAME), build_scene_graph=False, load_meshes=False)
    axis = np.asarray(robot.joint_map["joint_7"].axis)
    np.testing.assert_allclose(axis, camera_to_urdf(np.asarray(art.axis.d), up), atol=1e-12)
    assert abs(float(axis[2])) == pytest.approx(abs(float(np.asarray(art.axis.d) @ up)), abs=1e-12)
    assert "z along the room vertical" in (tmp_path / URDF_NAME).read_text(encoding="utf-8")


def test_urdf_skipped_without_articulation(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    scene = negative_scene()
    with caplog.at_level(logging.INFO, logger="arti3d.export.urdf"):
        assert write_urdf(scene.result, tmp_path, scene.provider) == []
    assert "no articulation" in caplog.text
    assert list(tmp_path.iterdir()) == []
