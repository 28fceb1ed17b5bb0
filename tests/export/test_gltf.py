"""articulation.glb: structural reload with pygltflib and the animation checked against the known geometry."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import cv2
import numpy as np
import pygltflib as gl
import pytest

from arti3d.conventions import camera_to_gltf, gltf_to_camera
from arti3d.export.gltf import GLB_NAME, level_rotation_xyzw, write_glb
from arti3d.geometry.motion import rotate_points, translate_points
from tests.export.helpers import FLOAT32_ATOL_M, OUTLINE_TOL_PX, outline_error_px, quaternion_matrix
from tests.export.scenes import Scene, door_scene, drawer_scene, negative_scene

_COMPONENTS = {gl.FLOAT: (np.float32, 4), gl.UNSIGNED_INT: (np.uint32, 4)}
_WIDTH = {gl.SCALAR: 1, gl.VEC2: 2, gl.VEC3: 3, gl.VEC4: 4}


def _read(doc: gl.GLTF2, index: int) -> np.ndarray:
    acc = doc.accessors[index]
    view = doc.bufferViews[acc.bufferView]
    dtype, _ = _COMPONENTS[acc.componentType]
    start = view.byteOffset + (acc.byteOffset or 0)
    n = acc.count * _WIDTH[acc.type]
    arr = np.frombuffer(doc.binary_blob(), dtype=dtype, count=n, offset=start)
    return arr.reshape(acc.count, -1) if _WIDTH[acc.type] > 1 else arr


@pytest.fixture(params=["door", "drawer"])
def exported(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[Scene, gl.GLTF2]:
    scene = door_scene() if request.param == "door" else drawer_scene()
    paths = write_glb(scene.result, tmp_path, scene.provider)
    assert paths == [tmp_path / GLB_NAME]
    return scene, gl.GLTF2.load(str(paths[0]))


def test_glb_reloads_structurally(exported: tuple[Scene, gl.GLTF2]) -> None:
    _, doc = exported
    blob = doc.binary_blob()
    assert doc.asset.version == "2.0"
    assert len(doc.buffers) == 1 and doc.buffers[0].byteLength == len(blob)
    for view in doc.bufferViews:
        assert view.buffer == 0 and 0 <= view.byteOffset and view.byteOffset + view.byteLength <= len(blob)
    for i, acc in enumerate(doc.accessors):
        view = doc.bufferViews[acc.bufferView]
        _, size = _COMPONENTS[acc.componentType]
        assert acc.count * _WIDTH[acc.type] * size <= view.byteLength
        assert view.byteOffset % size == 0
        data = _read(doc, i).reshape(acc.count, -1)
        assert acc.min is not None and acc.max is not None
        np.testing.assert_allclose(acc.min, data.min(axis=0), rtol=1e-6)
        np.testing.assert_allclose(acc.max, data.max(axis=0), rtol=1e-6)
    for mesh in doc.meshes:
        for prim in mesh.primitives:
            n_vertices = doc.accessors[prim.attributes.POSITION].count
            if prim.indices is not None:
                assert doc.accessors[prim.indices].max[0] < n_vertices
            if prim.attributes.TEXCOORD_0 is not None:
                assert doc.accessors[prim.attributes.TEXCOORD_0].count == n_vertices
                uv = _read(doc, prim.attributes.TEXCOORD_0)
                assert uv.min() >= 0.0 and uv.max() <= 1.0
    for tex in doc.textures:
        image = doc.images[tex.source]
        assert image.mimeType == "image/jpeg" and image.bufferView is not None
    assert len(doc.animations) == 1
    anim = doc.animations[0]
    for ch in anim.channels:
        sampler = anim.samplers[ch.sampler]
        assert doc.accessors[sampler.input].count == doc.accessors[sampler.output].count
        times = _read(doc, sampler.input)
        assert times[0] >= 0.0 and np.all(np.diff(times) > 0)
        assert ch.target.path in ("rotation", "translation")
    (root,) = doc.scenes[0].nodes  # one "room" node holds every other node
    assert doc.nodes[root].name == "room" and set(doc.nodes[root].children) == set(range(len(doc.nodes))) - {root}


def _animated_vertices(doc: gl.GLTF2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times (A,), animated world vertices (A, K, 3) in the camera frame, reference vertices (K, 3))."""
    anim = doc.animations[0]
    ch = anim.channels[0]
    node = doc.nodes[ch.target.node]
    local = _read(doc, doc.meshes[node.mesh].primitives[0].attributes.POSITION).astype(np.float64)
    times = _read(doc, anim.samplers[ch.sampler].input).astype(np.float64)
    values = _read(doc, anim.samplers[ch.sampler].output).astype(np.float64)
    pivot = np.asarray(node.translation, dtype=np.float64)
    if ch.target.path == "rotation":
        world = np.stack([pivot + local @ quaternion_matrix(q).T for q in values])
    else:
        world = values[:, None, :] + local[None]
    reference = pivot + local  # joint value 0: no rotation about the pivot / the pivot itself
    return times, gltf_to_camera(world), gltf_to_camera(reference)


def test_glb_animation_moves_part_by_the_articulation(exported: tuple[Scene, gl.GLTF2]) -> None:
    scene, doc = exported
    art = scene.result.articulations[0]
    times, world, reference = _animated_vertices(doc)
    ts = np.asarray(scene.result.video.timestamps_s)
    np.testing.assert_allclose(times, ts - ts[0], atol=1e-6)  # real timestamps from the first analysed frame
    if art.kind == "rotation":
        expected = rotate_points(reference, art.axis.p, art.axis.d, art.angles_rad)
    else:
        expected = translate_points(reference, art.axis.d, np.asarray(art.values_deg_or_m))
    np.testing.assert_allclose(world, expected, atol=FLOAT32_ATOL_M)
    # Independent truth: in every frame (the gap frame too) the animated part outlines the real part.
    for k, corners in enumerate(scene.corners_m):
        assert outline_error_px(world[k], corners, scene.result.camera) < OUTLINE_TOL_PX
    # The reference state lies on the articulation's plane.
    np.testing.assert_allclose(art.plane.signed_distance(reference), 0.0, atol=1e-5)


def test_glb_static_pose_is_the_first_key_and_texture_is_the_frame(exported: tuple[Scene, gl.GLTF2]) -> None:
    scene, doc = exported
    anim = doc.animations[0]
    ch = anim.channels[0]
    node = doc.nodes[ch.target.node]
    first = _read(doc, anim.samplers[ch.sampler].output)[0]
    static = node.rotation if ch.target.path == "rotation" else node.translation
    np.testing.assert_allclose(static, first, atol=1e-6)
    image = doc.images[doc.textures[doc.materials[doc.meshes[node.mesh].primitives[0].material]
                                    .pbrMetallicRoughness.baseColorTexture.index].source]
    view = doc.bufferViews[image.bufferView]
    jpeg = np.frombuffer(doc.binary_blob()[view.byteOffset:view.byteOffset + view.byteLength], dtype=np.uint8)
    rgb = cv2.cvtColor(cv2.imdecode(jpeg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    ref_pos = scene.result.video.frame_indices.index(scene.result.articulations[0].reference_frame)
    assert float(np.mean(np.abs(rgb.astype(float) - scene.frames[ref_pos]))) < 4.0


def test_glb_camera_and_axis_line(exported: tuple[Scene, gl.GLTF2]) -> None:
    scene, doc = exported
    cam = scene.result.camera
    assert doc.cameras[0].perspective.yfov == pytest.approx(2 * np.arctan(cam.height / 2 / cam.fy))
    axis_node = next(n for n in doc.nodes if n.name == "axis_7")
    line = gltf_to_camera(_read(doc, doc.meshes[axis_node.mesh].primitives[0].attributes.POSITION).astype(float))
    art = scene.result.articulations[0]
    direction = (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
    np.testing.assert_allclose(direction, art.axis.d, atol=1e-6)
    if art.kind == "rotation":
        np.testing.assert_allclose(art.axis.distance_to(line), 0.0, atol=FLOAT32_ATOL_M)
    colour = doc.materials[doc.meshes[axis_node.mesh].primitives[0].material].pbrMetallicRoughness.baseColorFactor
    expected = (0, 130, 200) if art.kind == "rotation" else (230, 25, 75)
    np.testing.assert_allclose(np.asarray(colour[:3]) * 255, expected, atol=1e-6)
    # the backdrop lies behind every state of the part
    bg = next(n for n in doc.nodes if n.name == "background")
    quad = gltf_to_camera(_read(doc, doc.meshes[bg.mesh].primitives[0].attributes.POSITION).astype(float))
    assert quad[:, 2].min() > max(c[:, 2].max() for c in scene.corners_m)
    np.testing.assert_allclose(camera_to_gltf(np.array([0.0, 1.0, 2.0])), [0.0, -1.0, -2.0])


def test_glb_backdrop_has_the_part_painted_out(exported: tuple[Scene, gl.GLTF2]) -> None:
    scene, doc = exported
    bg = next(n for n in doc.nodes if n.name == "background")
    material = doc.materials[doc.meshes[bg.mesh].primitives[0].material]
    image = doc.images[doc.textures[material.pbrMetallicRoughness.baseColorTexture.index].source]
    view = doc.bufferViews[image.bufferView]
    jpeg = np.frombuffer(doc.binary_blob()[view.byteOffset:view.byteOffset + view.byteLength], dtype=np.uint8)
    rgb = cv2.cvtColor(cv2.imdecode(jpeg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB).astype(float)
    frame = scene.frames[0].astype(float)
    mask = scene.result.detections[0][0].mask.decode()
    far = cv2.dilate(mask.astype(np.uint8), np.ones((15, 15), np.uint8)) == 0
    assert float(np.mean(np.abs(rgb[far] - frame[far]))) < 4.0  # the rest of the frame is kept
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert float(np.mean(np.abs(rgb[inner] - frame[inner]))) > 30.0  # the checkerboard part is gone
    assert rgb[inner].std(axis=0).max() < 0.5 * frame[inner].std(axis=0).max()


def test_glb_skipped_without_articulation(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    scene = negative_scene()
    with caplog.at_level(logging.INFO, logger="arti3d.export.gltf"):
        assert write_glb(scene.result, tmp_path, scene.provider) == []
    assert "no articulation" in caplog.text
    assert list(tmp_path.iterdir()) == []


def test_glb_room_stands_on_the_rooms_up_direction(tmp_path: Path) -> None:
    # without an up direction the room node is the identity (the camera held level); told that the room's up leans
    # 53 deg from the camera's -y (a camera pitched down), the room node takes that up to glTF's +Y, and the door's
    # vertical hinge (the camera's y) leans by as much
    up = np.array([0.0, -0.6, -0.8])
    np.testing.assert_allclose(level_rotation_xyzw(None), [0.0, 0.0, 0.0, 1.0])
    rot = quaternion_matrix(level_rotation_xyzw(up))
    np.testing.assert_allclose(rot @ camera_to_gltf(up), [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rot @ camera_to_gltf(np.array([1.0, 0.0, 0.0])), [1.0, 0.0, 0.0], atol=1e-12)
    scene = door_scene()
    art = scene.result.articulations[0]
    tilted = dataclasses.replace(scene.result, articulations=(dataclasses.replace(art, up_direction=tuple(up)),))
    doc = gl.GLTF2.load(str(write_glb(tilted, tmp_path, scene.provider)[0]))
    room = doc.nodes[doc.scenes[0].nodes[0]]
    np.testing.assert_allclose(room.rotation, level_rotation_xyzw(up), atol=1e-7)
    hinge = quaternion_matrix(np.asarray(room.rotation)) @ camera_to_gltf(np.asarray(art.axis.d))
    assert abs(float(hinge[1])) == pytest.approx(abs(float(np.asarray(art.axis.d) @ up)), abs=1e-6)
