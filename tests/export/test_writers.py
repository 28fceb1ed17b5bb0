"""WRITERS: the contract-6 dict, every format end to end on one result, determinism, and other readers."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import trimesh

from arti3d.export import WRITERS, skip_reasons
from arti3d.results import VideoResult
from tests.export.scenes import door_scene, negative_scene


def test_writers_dict_and_signature() -> None:
    assert list(WRITERS) == ["json", "overlay", "motion", "glb", "urdf", "html"]
    for writer in WRITERS.values():
        assert list(inspect.signature(writer).parameters) == ["result", "outdir", "frames"]


def test_all_writers_on_one_result(tmp_path: Path) -> None:
    scene = door_scene()
    written = {name: fn(scene.result, tmp_path, scene.provider) for name, fn in WRITERS.items()}
    names = {name: sorted(p.relative_to(tmp_path).as_posix() for p in paths) for name, paths in written.items()}
    assert names["json"] == ["result.json"]
    assert names["overlay"] == ["overlay.mp4"]
    assert names["glb"] == ["articulation.glb"]
    assert names["motion"] == ["motion.png"]
    assert names["html"] == ["viewer.html"]
    assert names["urdf"] == ["articulation.urdf", "meshes/background_0.jpg", "meshes/base.mtl", "meshes/base.obj",
                             "meshes/frame_0.jpg", "meshes/part_7.mtl", "meshes/part_7.obj"]
    on_disk = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert on_disk == sorted(sum(names.values(), []))  # nothing else, in particular no temporary files
    assert VideoResult.load(tmp_path / "result.json") == scene.result
    # a second reader of the GLB (trimesh, as used by many viewers' pipelines) sees the textured meshes
    loaded = trimesh.load(tmp_path / "articulation.glb")
    assert {"background", "part_7"} <= set(loaded.geometry)
    assert loaded.geometry["part_7"].visual.uv.shape == (len(loaded.geometry["part_7"].vertices), 2)


@pytest.mark.parametrize("name", ["json", "motion", "glb", "urdf", "html"])
def test_writers_are_deterministic(name: str, tmp_path: Path) -> None:
    scene = door_scene()
    a = WRITERS[name](scene.result, tmp_path / "a", scene.provider)
    b = WRITERS[name](scene.result, tmp_path / "b", scene.provider)
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_writers_on_result_without_articulation(tmp_path: Path) -> None:
    scene = negative_scene()
    written = {name: fn(scene.result, tmp_path, scene.provider) for name, fn in WRITERS.items()}
    assert written["glb"] == [] and written["urdf"] == [] and written["motion"] == []
    assert skip_reasons(scene.result, list(WRITERS)) == {name: "no articulation was found"
                                                          for name in ("motion", "glb", "urdf")}
    assert [p.name for p in written["json"] + written["overlay"] + written["html"]] == [
        "result.json", "overlay.mp4", "viewer.html"]


def test_skip_reasons_of_a_result_with_an_articulation() -> None:
    scene = door_scene()
    assert skip_reasons(scene.result, list(WRITERS)) == {}
    assert skip_reasons(scene.result, ["json"]) == {}
