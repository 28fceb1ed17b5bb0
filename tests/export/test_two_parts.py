"""Two articulations in one result (a door and a drawer): every 3D format carries and moves both."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pygltflib as gl
import yourdfpy

from arti3d.conventions import gltf_to_camera, official_to_camera
from arti3d.export import WRITERS, draw_overlay
from arti3d.export.frames import export_times_s
from arti3d.results import VideoInfo
from tests.export.helpers import OUTLINE_TOL_PX, outline_error_px, quaternion_matrix
from tests.export.scenes import two_part_scene
from tests.export.test_gltf import _read
from tests.export.test_viewer_html import _parse


def test_two_parts_in_glb_urdf_html_and_overlay(tmp_path: Path) -> None:
    door, drawer, result = two_part_scene()
    for fn in WRITERS.values():
        fn(result, tmp_path, door.provider)
    truth = {7: door, 8: drawer}
    doc = gl.GLTF2.load(str(tmp_path / "articulation.glb"))
    anim = doc.animations[0]
    assert len(anim.channels) == 2
    for ch in anim.channels:
        node = doc.nodes[ch.target.node]
        scene = truth[int(node.name.split("_")[1])]
        local = _read(doc, doc.meshes[node.mesh].primitives[0].attributes.POSITION).astype(float)
        values = _read(doc, anim.samplers[ch.sampler].output).astype(float)
        for k, corners in enumerate(scene.corners_m):
            if ch.target.path == "rotation":
                world = np.asarray(node.translation) + local @ quaternion_matrix(values[k]).T
            else:
                world = values[k] + local
            assert outline_error_px(gltf_to_camera(world), corners, result.camera) < OUTLINE_TOL_PX
    robot = yourdfpy.URDF.load(str(tmp_path / "articulation.urdf"))
    assert {j.name: j.type for j in robot.robot.joints} == {"joint_7": "revolute", "joint_8": "prismatic"}
    for track_id, scene in truth.items():
        art = scene.result.articulations[0]
        local = np.asarray([line.split()[1:4] for line in (tmp_path / f"meshes/part_{track_id}.obj").read_text()
                            .splitlines() if line.startswith("v ")], dtype=float)
        values = art.angles_rad if art.kind == "rotation" else np.asarray(art.values_deg_or_m)
        for k in (0, 6, 11):
            robot.update_cfg({f"joint_{track_id}": float(values[k])})
            T = robot.get_transform(f"part_{track_id}", "base")  # noqa: N806
            world = official_to_camera(local @ T[:3, :3].T + T[:3, 3])
            assert outline_error_px(world, scene.corners_m[k], result.camera) < OUTLINE_TOL_PX
    _, parsed = _parse(tmp_path / "viewer.html")
    data = json.loads(parsed.data_json)
    assert [(p["track_id"], p["kind"]) for p in data["parts"]] == [(7, "rotation"), (8, "translation")]
    # the overlay's legend has one row per articulation (bottom-left), each in its class colour
    img = draw_overlay(door.frames[3], result, 3).astype(float)
    legend = img[-40:, :80].reshape(-1, 3)
    for rgb in ((0, 130, 200), (230, 25, 75)):
        assert np.sum(np.linalg.norm(legend - rgb, axis=1) < 40) > 10


def test_export_clock_spaces_stills_evenly() -> None:
    real = VideoInfo(source="a.mp4", width=4, height=4, fps=30.0, frame_indices=(3, 4, 6),
                     timestamps_s=(10.0, 10.04, 10.1))
    np.testing.assert_allclose(export_times_s(real), [0.0, 0.04, 0.1])
    stills = VideoInfo(source="dir", width=4, height=4, fps=0.0, frame_indices=(0, 1, 2), timestamps_s=(0.0,) * 3)
    np.testing.assert_allclose(export_times_s(stills), [0.0, 0.2, 0.4])  # STILLS_FPS = 5
    stuck = VideoInfo(source="b.mp4", width=4, height=4, fps=25.0, frame_indices=(0, 1), timestamps_s=(1.0, 1.0))
    np.testing.assert_allclose(export_times_s(stuck), [0.0, 0.04])
