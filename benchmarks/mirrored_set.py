"""A left-right mirrored copy of the real dev set (``bench_video_real.py --mirror DIR``).

Every video is flipped about its vertical centre line and written losslessly (FFV1 in AVI), and every annotated
box, axis and polygon is mirrored with it: a pixel centre ``u`` goes to ``W - 1 - u`` (the pixel-centre
convention of ``arti3d.conventions``), a box's ``(x1, y1, x2, y2)`` to ``(W - 1 - x2, y1, W - 1 - x1, y2)``.
Frame indices, windows, types and notes stay as they are. A mirrored video is as physical as the original (a
door hinged on its other side, a room seen in a mirror), so a method that generalises scores about alike on
both copies; one fitted to the originals' particulars does not. The detector is trained with horizontal flips
and finds the annotated parts on the mirrored frames about as often (benchmarks/RESULTS.md, session 20).

The copy is built once into ``DIR`` (``DIR/realvideo_dev.json``, ``DIR/video/NAME.avi``) and reused while the
source annotation file is unchanged (its SHA-256 is recorded in the copy).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import cv2

__all__ = ["mirrored_set"]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _mirror_frame(frame: dict[str, Any], width: int) -> dict[str, Any]:
    out = dict(frame)
    last = width - 1
    if out.get("box"):
        x1, y1, x2, y2 = out["box"]
        out["box"] = [last - x2, y1, last - x1, y2]
    if out.get("axis"):
        a = out["axis"]
        out["axis"] = [last - a[0], a[1], last - a[2], a[3]]
    if out.get("polygon"):
        out["polygon"] = [[last - p[0], p[1]] for p in out["polygon"]]
    return out


def _mirror_video(source: Path, target: Path) -> int:
    """Write ``source`` flipped left-right to ``target`` (FFV1, lossless; via a temporary file); frames written."""
    cap = cv2.VideoCapture(str(source))
    if not cap.isOpened():
        raise ValueError(f"{source}: cannot be opened as a video")
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    partial = target.with_name(target.stem + ".partial.avi")
    writer = None
    count = 0
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            frame = cv2.flip(frame, 1)
            if writer is None:
                writer = cv2.VideoWriter(str(partial), cv2.VideoWriter_fourcc(*"FFV1"), fps,
                                         (frame.shape[1], frame.shape[0]))
                if not writer.isOpened():
                    raise ValueError(f"{partial}: OpenCV cannot write FFV1 video here")
            writer.write(frame)
            count += 1
    finally:
        cap.release()
        if writer is not None:
            writer.release()
    if count == 0:
        partial.unlink(missing_ok=True)
        raise ValueError(f"{source}: no frame decoded")
    os.replace(partial, target)
    return count


def mirrored_set(annotations: Path, folder: Path) -> Path:
    """The mirrored copy of the set ``annotations`` describes, built in ``folder`` unless it is there already for
    this very annotation file; returns the copy's annotation file."""
    target = folder / "realvideo_dev.json"
    digest = _sha256(annotations)
    if target.is_file() and json.loads(target.read_text(encoding="utf-8")).get("mirrored_from_sha256") == digest:
        return target
    doc = json.loads(annotations.read_text(encoding="utf-8"))
    out = copy.deepcopy(doc)
    (folder / "video").mkdir(parents=True, exist_ok=True)
    for video in out["videos"]:
        name = Path(video["file"]).stem
        frames = _mirror_video(annotations.parent / video["file"], folder / "video" / f"{name}.avi")
        if frames != int(video["frame_count"]):
            raise ValueError(f"{video['file']}: {frames} frames decoded, the annotation says {video['frame_count']}")
        video["file"] = f"video/{name}.avi"
        video["frames"] = [_mirror_frame(f, int(video["width"])) for f in video["frames"]]
    out["mirrored_from_sha256"] = digest
    out["note"] = f"Left-right mirrored copy of {annotations.name} (benchmarks/mirrored_set.py). " + str(
        doc.get("note", ""))
    partial = target.with_name(target.name + ".partial")
    partial.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    os.replace(partial, target)
    return target
