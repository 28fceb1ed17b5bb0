"""The mirrored copy of the real dev set (``benchmarks/mirrored_set.py``): frames flipped losslessly, every
annotated coordinate mirrored about the pixel-centre line, built once per annotation file."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from tests.benchmarks.test_detection_cache import _module


def _video(path: Path, frames: list[np.ndarray], fps: float = 10.0) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (frames[0].shape[1], frames[0].shape[0]))
    for f in frames:
        writer.write(f)
    writer.release()


def _read(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            return out
        out.append(f)


def test_the_mirrored_set_flips_frames_and_coordinates(tmp_path) -> None:
    mod = _module("mirrored_set")
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (24, 40, 3), dtype=np.uint8) for _ in range(5)]
    (tmp_path / "src" / "video").mkdir(parents=True)
    _video(tmp_path / "src" / "video" / "clip.avi", frames)
    doc = {"version": 1, "coords": "original pixels", "note": "test", "videos": [{
        "file": "video/clip.avi", "width": 40, "height": 24, "fps": 10.0, "frame_count": 5, "motion_window": [1, 3],
        "type": "rotation", "frames": [
            {"index": 2, "positive": True, "box": [5, 2, 15, 20], "axis": [5.0, 2.0, 6.0, 20.0],
             "polygon": [[5, 2], [15, 3], [15, 20], [6, 20]]},
            {"index": 4, "positive": False}]}]}
    src = tmp_path / "src" / "realvideo_dev.json"
    src.write_text(json.dumps(doc))
    target = mod.mirrored_set(src, tmp_path / "mirror")
    out = json.loads(target.read_text())
    video = out["videos"][0]
    assert video["file"] == "video/clip.avi" and video["motion_window"] == [1, 3] and video["type"] == "rotation"
    first = video["frames"][0]
    assert first["box"] == [24, 2, 34, 20]  # x -> 39 - x, the box's sides swapped
    assert first["axis"] == [34.0, 2.0, 33.0, 20.0]
    assert first["polygon"] == [[34, 2], [24, 3], [24, 20], [33, 20]]
    assert video["frames"][1] == {"index": 4, "positive": False}
    mirrored = _read(target.parent / video["file"])
    assert len(mirrored) == 5 and all(np.array_equal(m, f[:, ::-1]) for m, f in zip(mirrored, frames, strict=True))

    stamp = (target.parent / video["file"]).stat().st_mtime_ns
    assert mod.mirrored_set(src, tmp_path / "mirror") == target  # built once for this annotation file ...
    assert (target.parent / video["file"]).stat().st_mtime_ns == stamp
    doc["videos"][0]["type"] = "translation"  # ... and again for another
    src.write_text(json.dumps(doc))
    assert json.loads(mod.mirrored_set(src, tmp_path / "mirror").read_text())["videos"][0]["type"] == "translation"
