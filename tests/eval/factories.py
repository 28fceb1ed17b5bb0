"""Builders of ground truth and predictions for the evaluation tests (VideoResults and official JSON)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from arti3d.geometry.axis2d import encode_axis
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane
from arti3d.results import Articulation, FitStats, FrameDetection, MotionType, Track, VideoInfo, VideoResult

W, H = 640, 480


def det(frame: int = 5, box: tuple[float, float, float, float] = (100, 50, 300, 400), *, kind: MotionType = "rotation",
        score: float = 1.0, rot: tuple[float, float, float] | None = None, tra: tuple[float, float] | None = None,
        normal: tuple[float, float, float] | None = (0.0, 0.0, 1.0), offset_m: float | None = 2.0) -> FrameDetection:
    """A detection; by default a rotation part with the spec 2.5 axis and a fronto-parallel normal."""
    if kind == "rotation" and rot is None:
        s, c, q = encode_axis((120, 60, 130, 390), ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2))
        rot = (s, c, 100 * q)
    if kind == "translation" and tra is None:
        tra = (0.0, 1.0)  # line normal (1, 0): a vertical line through the box centre
    return FrameDetection(frame_index=frame, box_xyxy_px=tuple(float(v) for v in box), score=score,  # type: ignore[arg-type]
                          kind=kind, plane_normal=normal, plane_offset_m=offset_m, rotation_axis=rot,
                          translation_axis=tra)


def video(source: str, frames: list[list[FrameDetection]], frame_indices: list[int] | None = None, *,
          width: int = W, height: int = H, tracks: tuple[Track, ...] = (),
          articulations: tuple[Articulation, ...] = ()) -> VideoResult:
    """A VideoResult over ``frame_indices`` (default 0..N-1); detections get their frame's index."""
    idx = list(range(len(frames))) if frame_indices is None else frame_indices
    dets = tuple(tuple(dataclasses.replace(d, frame_index=f) for d in ds)
                 for f, ds in zip(idx, frames, strict=True))
    return VideoResult(video=VideoInfo(source=source, width=width, height=height, fps=30.0,
                                       frame_indices=tuple(idx), timestamps_s=tuple(i / 30.0 for i in idx)),
                       camera=Camera.default(width, height), detections=dets, tracks=tracks,
                       articulations=articulations)


def save_predictions(root: Path, results: dict[str, VideoResult]) -> Path:
    """Write each result as ``root/<clip>/result.json``."""
    for clip, result in results.items():
        result.save(root / clip / "result.json")
    return root


def save_synthetic(root: Path, results: dict[str, VideoResult]) -> Path:
    """Write ground truth as ``root/clips/<clip>/gt.json`` (the layout of ``arti3d synth``)."""
    for clip, result in results.items():
        result.save(root / "clips" / clip / "gt.json")
    return root


def official_record(clip: str, offset: int, anns: list[dict[str, Any]], image_id: int = 0) -> dict[str, Any]:
    """One record of cached_set_<split>.json (spec 7.2)."""
    return {"file_name": f"/data/frames/{clip}_{offset}.png", "image_id": image_id, "height": H, "width": W,
            "annotations": anns}


def official_ann(box: tuple[float, float, float, float] = (100, 50, 300, 400), *, category_id: int = 0,
                 rot_axis: list[int] | None = (120, 60, 130, 390), tran_axis: list[int] | None = None,  # type: ignore[assignment]
                 normal: list[float] | None = None, **extra: Any) -> dict[str, Any]:
    """One official annotation (bbox xyxy, bbox_mode 0)."""
    ann = {"bbox": list(box), "bbox_mode": 0, "category_id": category_id,
           "rot_axis": None if rot_axis is None else list(rot_axis),
           "tran_axis": None if tran_axis is None else list(tran_axis), **extra}
    if normal is not None:
        ann["normal"] = list(normal)
    return ann


def write_cached_set(path: Path, records: list[dict[str, Any]]) -> Path:
    """Write an official-format JSON."""
    doc = {"info": {"description": "test"}, "categories": [{"id": 0, "name": "arti_rot"},
                                                           {"id": 1, "name": "arti_tran"}], "data": records}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def articulation(kind: MotionType, axis: Axis3D, frames: list[int], values: list[float], *, track_id: int = 0,
                 moving: tuple[int, int] | None = None, plane: Plane | None = None, confidence: float = 1.0
                 ) -> Articulation:
    """An articulation record over ``frames``."""
    n = len(frames)
    return Articulation(
        track_id=track_id, kind=kind, axis=axis, plane=plane or Plane.from_normal_offset((0, 0, -1.0), -2.0),
        reference_frame=frames[0], frames=tuple(frames),
        angle_deg=tuple(values) if kind == "rotation" else None,
        displacement_m=tuple(values) if kind == "translation" else None,
        interpolated=(False,) * n, inliers=(True,) * n, iou=(1.0,) * n, axis_lines_px=(None,) * n,
        moving_frames=moving, fit=FitStats(r2=1.0, slope=1.0, slope_unit="deg/s", inlier_fraction=1.0,
                                           mean_iou=1.0, score=1.0), confidence=confidence)


def random_dataset(rng: np.random.Generator, n_pos: int = 30, n_neg: int = 20, frames: int = 6
                   ) -> dict[str, VideoResult]:
    """Synthetic ground truth: positive clips with one part (random type, box, axis, normal) per frame,
    negative clips with none."""
    out = {}
    for i in range(n_pos):
        kind: MotionType = "rotation" if i % 2 == 0 else "translation"
        per_frame = []
        for _ in range(frames):
            x1, y1 = rng.uniform(20, 300), rng.uniform(20, 200)
            box = (x1, y1, x1 + rng.uniform(80, 300), y1 + rng.uniform(80, 260))
            t = rng.uniform(0, 2 * math.pi)
            n = rng.normal(size=3)
            n[2] = abs(n[2]) + 1.0
            n /= np.linalg.norm(n)
            per_frame.append([det(0, box, kind=kind, score=1.0,
                                  rot=(math.sin(t), math.cos(t), float(rng.uniform(0, 60))) if kind == "rotation"
                                  else None,
                                  tra=(math.sin(t), math.cos(t)) if kind == "translation" else None,
                                  normal=tuple(float(v) for v in n))])  # type: ignore[arg-type]
        out[f"pos{i:03d}"] = video(f"/clips/pos{i:03d}.mp4", per_frame)
    for i in range(n_neg):
        out[f"neg{i:03d}"] = video(f"/clips/neg{i:03d}.mp4", [[] for _ in range(frames)])
    return out
