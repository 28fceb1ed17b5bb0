"""viewer.html: offline (no external resource), parses as HTML, and holds the frames and the 3D data."""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import cv2
import numpy as np

from arti3d.conventions import gltf_to_camera
from arti3d.export.part_geometry import build_part_model
from arti3d.export.viewer_html import MAX_EMBEDDED_FRAMES, MAX_SIDE_PX, VIEWER_NAME, embedded_positions, write_viewer
from arti3d.geometry.camera import Camera
from arti3d.results import VideoInfo, VideoResult
from tests.export.helpers import OUTLINE_TOL_PX, outline_error_px
from tests.export.scenes import door_scene, negative_scene


class _Collector(HTMLParser):
    """Records every tag with its attributes, the open-tag stack depth, and the JSON data block."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.stack: list[str] = []
        self.data_json = ""
        self._in_data = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))
        if tag not in ("meta", "input", "img", "br"):
            self.stack.append(tag)
        self._in_data = dict(attrs).get("id") == "arti3d-data"

    def handle_endtag(self, tag: str) -> None:
        assert self.stack and self.stack[-1] == tag, f"unbalanced </{tag}> after {self.stack}"
        self.stack.pop()
        self._in_data = False

    def handle_data(self, data: str) -> None:
        if self._in_data:
            self.data_json += data


def _parse(path: Path) -> tuple[str, _Collector]:
    text = path.read_text(encoding="utf-8")
    parser = _Collector()
    parser.feed(text)
    parser.close()
    assert parser.stack == []
    return text, parser


def test_viewer_is_offline_and_holds_the_data(tmp_path: Path) -> None:
    scene = door_scene()
    r = scene.result
    assert write_viewer(r, tmp_path, scene.provider) == [tmp_path / VIEWER_NAME]
    text, parsed = _parse(tmp_path / VIEWER_NAME)
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.IGNORECASE)
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.IGNORECASE)
    assert not re.search(r"https?://", text)  # no URL at all: nothing to fetch
    assert [t for t, _ in parsed.tags].count("canvas") == 1
    data = json.loads(parsed.data_json)
    assert len(data["frames"]) == len(r.video.frame_indices)
    assert [f["index"] for f in data["frames"]] == list(r.video.frame_indices)
    for f in data["frames"]:
        head, b64 = f["image"].split(",", 1)
        assert head == "data:image/jpeg;base64"
        img = cv2.imdecode(np.frombuffer(base64.b64decode(b64), np.uint8), cv2.IMREAD_COLOR)
        assert img.shape == (r.video.height, r.video.width, 3)  # 160x120 is below the downscale limit
    (part,) = data["parts"]
    assert part["kind"] == "rotation" and part["colour"] == "#0082c8"
    assert part["labels"][-1] == "55.0 deg"
    model = build_part_model(r, r.articulations[0])
    for k, poly in enumerate(part["polygons"]):
        pts = gltf_to_camera(np.asarray(poly))
        np.testing.assert_allclose(pts, model.vertices_at(k), atol=1e-5)  # 5 decimals in the file
        assert outline_error_px(pts, scene.corners_m[k], r.camera) < OUTLINE_TOL_PX
    axis = gltf_to_camera(np.asarray(part["axis"]))
    np.testing.assert_allclose(r.articulations[0].axis.distance_to(axis), 0.0, atol=1e-5)
    assert (tmp_path / VIEWER_NAME).stat().st_size < 300_000
    (curve,) = data["curves"]  # the angle over time, as in motion.png
    art = r.articulations[0]
    assert curve["kind"] == "rotation" and curve["unit"] == "deg" and curve["colour"] == "#0082c8"
    np.testing.assert_allclose(curve["v"], art.angle_deg, atol=1e-5)
    assert len(curve["t"]) == len(art.frames) and curve["t"][0] == 0.0
    assert curve["moving"] is not None and curve["moving"][0] < curve["moving"][1]
    assert "drawCurves" in text


def test_viewer_caps_and_downscales_frames(tmp_path: Path, rng: np.random.Generator) -> None:
    n, w, h = 70, 640, 360
    video = VideoInfo(source="long.mp4", width=w, height=h, fps=10.0, frame_indices=tuple(range(n)),
                      timestamps_s=tuple(i / 10 for i in range(n)))
    result = VideoResult(video=video, camera=Camera.default(w, h), detections=((),) * n)
    frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    calls: list[int] = []

    def provider(i: int) -> np.ndarray:
        calls.append(i)
        return frame

    write_viewer(result, tmp_path, provider)
    _, parsed = _parse(tmp_path / VIEWER_NAME)
    data = json.loads(parsed.data_json)
    assert len(data["frames"]) == MAX_EMBEDDED_FRAMES
    assert sorted(calls) == embedded_positions(n)  # only the embedded frames are decoded
    b64 = data["frames"][0]["image"].split(",", 1)[1]
    img = cv2.imdecode(np.frombuffer(base64.b64decode(b64), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (MAX_SIDE_PX * h // w, MAX_SIDE_PX, 3)
    assert "No articulation" in data["message"] and data["parts"] == []


def test_embedded_positions_spread_evenly() -> None:
    assert embedded_positions(5) == [0, 1, 2, 3, 4]
    pos = embedded_positions(1000)
    assert len(pos) == MAX_EMBEDDED_FRAMES and pos[0] == 0 and pos[-1] == 999
    assert max(np.diff(pos)) - min(np.diff(pos)) <= 1


def test_viewer_for_result_without_articulation(tmp_path: Path) -> None:
    scene = negative_scene()
    write_viewer(scene.result, tmp_path, scene.provider)
    text, parsed = _parse(tmp_path / VIEWER_NAME)
    data = json.loads(parsed.data_json)
    assert data["parts"] == [] and data["curves"] == [] and len(data["frames"]) == len(scene.frames)
    assert "No articulation was found" in data["message"]
    assert "</script" not in parsed.data_json
