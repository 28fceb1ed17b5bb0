"""``arti3d run`` with the shipped model on every real video of ../shared/data/video (skipped when absent).

Only a short stretch of each video is analysed here (the suite's time budget); full-length runs are
``benchmarks/run_shared_videos.py``. What is checked: the run completes and every output is valid.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import av
import numpy as np
import pygltflib
import pytest
import yourdfpy
from numpy.typing import NDArray

from arti3d.detect import DEFAULT_MODEL, Detector
from arti3d.geometry.axis2d import line_params_from_points
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle, polygon_to_mask
from arti3d.geometry.motion import rotate_points
from arti3d.geometry.plane import Plane
from arti3d.pipeline import RunConfig, analyze
from arti3d.results import FrameDetection, VideoResult, validate_result_dict


@pytest.fixture(scope="module")
def detector() -> Detector:
    return Detector.load(DEFAULT_MODEL)


def _videos(root: Path) -> list[Path]:
    return sorted(p for p in (root / "video").iterdir() if p.suffix.lower() in {".mp4", ".avi", ".mov", ".mkv"})


def test_every_shared_video_gives_valid_outputs(shared_data: Path, detector: Detector, tmp_path: Path) -> None:
    videos = _videos(shared_data)
    assert videos, "no videos in shared data"
    for video in videos:
        out = tmp_path / video.stem
        cfg = RunConfig(start=0, end=12, stride=3, person_mask=False)
        result = analyze(video, out, cfg, detector=detector, progress=False)
        validate_result_dict(json.loads((out / "result.json").read_text()))
        assert VideoResult.load(out / "result.json") == result
        with av.open(str(out / "overlay.mp4")) as container:
            n = sum(1 for _ in container.decode(container.streams.video[0]))
        assert n == len(result.video.frame_indices) == 4
        with av.open(str(video)) as container:
            stream = container.streams.video[0]
            native = (stream.codec_context.width, stream.codec_context.height)
        assert (result.video.width, result.video.height) in (native, native[::-1])  # results in the video's pixels
        _check_3d_outputs(out, result)
        assert (out / "viewer.html").is_file()


def _check_3d_outputs(out: Path, result: VideoResult) -> None:
    if result.articulations:
        gltf = pygltflib.GLTF2().load(str(out / "articulation.glb"))
        assert gltf.animations and gltf.images  # the part is textured from the video's frames
        urdf = yourdfpy.URDF.load(str(out / "articulation.urdf"), build_scene_graph=False, load_meshes=False)
        assert [j.type for j in urdf.robot.joints] == ["revolute" if result.articulations[0].kind == "rotation"
                                                       else "prismatic"]
    else:  # the documented skip: no articulation, no glb and no urdf
        assert not (out / "articulation.glb").exists() and not (out / "articulation.urdf").exists()


class DoorOnFrames:
    """Stands in for the network on real frames: a 0.8 x 1.0 m door 2 m away, hinged on its left edge, opening
    by 1.5 degrees a frame index, projected with the run's default camera (exact mask, box, plane and axis)."""

    def __call__(self, frames: Sequence[NDArray[np.uint8]],
                 frame_indices: Sequence[int] | None = None, camera: object = None) -> list[list[FrameDetection]]:
        idx = list(frame_indices) if frame_indices is not None else list(range(len(frames)))
        h, w = frames[0].shape[:2]
        camera = Camera.default(w, h)
        hinge = Axis3D.from_point_direction([-0.4, 0.0, 2.0], [0.0, 1.0, 0.0])
        closed = np.array([[-0.4, -0.5, 2.0], [0.4, -0.5, 2.0], [0.4, 0.5, 2.0], [-0.4, 0.5, 2.0]])
        out = []
        for f in idx:
            angle = np.radians([1.5 * f])
            corners = rotate_points(closed, hinge.p, hinge.d, angle)[0]
            normal = rotate_points(np.array([[0.0, 0.0, 1.0]]), np.zeros(3), hinge.d, angle)[0, 0]
            mask = polygon_to_mask(camera.project(corners), h, w)
            box = mask_to_box(mask)
            assert box is not None
            plane = Plane.from_point_normal(corners[0], normal)
            a, b = camera.project(np.stack([hinge.p, hinge.p + 0.3 * hinge.d]))
            center = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
            out.append([FrameDetection(frame_index=f, box_xyxy_px=box, score=0.9, kind="rotation",
                                       mask=mask_to_rle(mask), plane_normal=plane.normal,
                                       plane_offset_m=plane.offset_m,
                                       rotation_axis=line_params_from_points(a, b, center))])
        return out


def test_a_real_video_with_an_articulation_gives_valid_3d_outputs(shared_data: Path, tmp_path: Path) -> None:
    # The shipped model finds no articulation in the short stretches above, so the glb/urdf branch is reached
    # here: the real frames of one video with exact detections of a door (the exporters texture it from them).
    video = _videos(shared_data)[0]
    # the door is drawn into the detections only, not into the pixels: explained by its masks, not by the flow
    cfg = RunConfig(start=0, end=36, stride=3, person_mask=False, method="masks")  # 12 frames: tracks need 10
    result = analyze(video, tmp_path, cfg, detector=DoorOnFrames(), progress=False)  # type: ignore[arg-type]
    assert len(result.articulations) == 1 and result.articulations[0].kind == "rotation"
    validate_result_dict(json.loads((tmp_path / "result.json").read_text()))
    _check_3d_outputs(tmp_path, result)
