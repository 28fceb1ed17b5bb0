"""The detector on frames mirrored left-right, its answers mirrored back: a second look at the frames where
something moves and no detection holds it (``arti3d.pipeline``, ``RunConfig.flip_rescue``).

Frame: pixels (u, v) with integer values at pixel centres (``arti3d.conventions``); the mirror maps column u to
``W - 1 - u``. The mirrored frame is seen by the mirrored camera, principal point ``(W - 1 - cx, cy)``, and a
camera-frame vector (x, y, z) reads (-x, y, z) there: plane normals flip their x, plane offsets stay. A 2D axis
``(sin t, cos t[, offset_px])`` (``FrameDetection``: the line normal (cos t, sin t) and its signed offset from the
box centre) becomes ``(sin t, -cos t[, offset_px])`` about the mirrored box centre.

The detector's scores depend on the pixels' arrangement: on the real dev set a door scored 0.1-0.45 on its frames
scores otherwise on the same frames mirrored, across the run's threshold either way (benchmarks/RESULTS.md,
session 20), so the mirrored view finds some parts the first look missed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle
from arti3d.results import FrameDetection

__all__ = ["detect_mirrored", "mirrored_camera", "mirrored_detection"]


def mirrored_camera(camera: Camera) -> Camera:
    """The camera of the frame mirrored left-right (principal point column ``W - 1 - cx``)."""
    return dataclasses.replace(camera, cx=float(camera.width - 1) - float(camera.cx))


def mirrored_detection(det: FrameDetection, width: int) -> FrameDetection:
    """``det`` as it reads on its frame (``width`` columns) mirrored left-right; its own inverse."""
    x1, y1, x2, y2 = det.box_xyxy_px
    last = float(width - 1)
    n, r, t = det.plane_normal, det.rotation_axis, det.translation_axis
    return dataclasses.replace(
        det, box_xyxy_px=(last - x2, y1, last - x1, y2),
        mask=None if det.mask is None else mask_to_rle(np.ascontiguousarray(det.mask.decode()[:, ::-1])),
        plane_normal=None if n is None else (-n[0], n[1], n[2]),
        rotation_axis=None if r is None else (r[0], -r[1], r[2]),
        translation_axis=None if t is None else (t[0], -t[1]))


Detect = Callable[..., Any]  # (frames, frame_indices=..., camera=...) -> per frame a list of FrameDetection


def detect_mirrored(detector: Detect, frames: Sequence[NDArray[np.uint8]], frame_indices: Sequence[int],
                    camera: Camera) -> list[list[FrameDetection]]:
    """The detections of ``detector`` on ``frames`` (RGB, ``camera``'s size) mirrored left-right, read back on the
    frames themselves (:func:`mirrored_detection`)."""
    if not frames:
        return []
    flipped = [np.ascontiguousarray(f[:, ::-1]) for f in frames]
    found = detector(flipped, frame_indices=list(frame_indices), camera=mirrored_camera(camera))
    if len(found) != len(frames):
        raise ValueError(f"detect_mirrored: the detector gave {len(found)} frames of detections for {len(frames)}")
    return [[mirrored_detection(d, camera.width) for d in frame] for frame in found]
