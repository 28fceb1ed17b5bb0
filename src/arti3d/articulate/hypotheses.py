"""3D hypotheses lifted from one reference detection (paper 4.2, spec 5.2 1b). Frame: camera, metres, pixels.

A hypothesis is the part's plane segment in 3D, as the convex outline of the reference mask lifted onto
the reference plane, plus a 3D axis: the hinge (rotation) lifted from the 2D rotation axis onto the same
plane, or a motion direction (translation). Planar articulated parts (doors, lids, drawer fronts) are
convex, so the outline is the convex hull of the mask; this also fills holes that an occluder bites
into the reference mask.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.axis3d import Axis3D, lift_axis_to_plane
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane, lift_pixels_to_plane
from arti3d.results import FrameDetection, MotionType

__all__ = ["DirectionSource", "Hypothesis", "build_hypotheses", "mask_outline_px", "rebuild_with_normal"]

#: How a translation direction was obtained: lifted into the part's plane (official, sliding parts) or
#: along the plane normal towards the camera (drawers).
DirectionSource = Literal["hinge", "in_plane", "normal"]

#: Outline simplification tolerance in pixels (the hull of a digitised edge has many near-collinear vertices).
_OUTLINE_TOLERANCE_PX = 0.35


@dataclass(frozen=True, slots=True, eq=False)
class Hypothesis:
    """One explanation of a track: a 3D plane segment and an axis at the reference state.

    Attributes:
        kind: "rotation" or "translation".
        reference_position: position (analysed frame) of the reference detection.
        plane: the reference plane (camera frame).
        axis: rotation: the hinge line (right-hand rule about ``axis.direction``); translation: the line
            through the segment's centroid along the unit motion direction.
        outline_px: (V, 2) convex outline of the reference mask in pixels (kept to rebuild the hypothesis).
        outline_m: (V, 3) that outline lifted onto ``plane``.
        axis_px: (2, 2) two image points of the 2D axis the 3D axis was lifted from.
        direction_source: how ``axis.direction`` was obtained.
    """

    kind: MotionType
    reference_position: int
    plane: Plane
    axis: Axis3D
    outline_px: NDArray[np.float64]
    outline_m: NDArray[np.float64]
    axis_px: NDArray[np.float64]
    direction_source: DirectionSource

    @property
    def centroid_m(self) -> NDArray[np.float64]:
        """Mean of the outline's 3D vertices (metres)."""
        return self.outline_m.mean(axis=0)


def mask_outline_px(mask: NDArray[np.bool_], origin_px: tuple[int, int] = (0, 0)) -> NDArray[np.float64] | None:
    """Convex outline (V, 2) of a bool mask in image pixels, placed on the pixels' outer edges.

    Each row's leftmost and rightmost pixels contribute the points half a pixel outside them (the
    expected position of the true edge between a pixel centre inside and one outside), the top and
    bottom rows are also moved half a pixel out, and the convex hull of these points is simplified by
    0.35 px. Rasterised again by pixel centres, the outline reproduces a convex mask.

    Args:
        mask: (h, w) bool.
        origin_px: (col0, row0) of the mask's top-left pixel in the image.

    Returns:
        (V, 2) float (u, v) vertices, or None for a mask with fewer than 2 pixels.
    """
    m = np.asarray(mask, dtype=bool)
    rows = np.flatnonzero(m.any(axis=1))
    if rows.size == 0 or m.sum() < 2:
        return None
    sub = m[rows]
    left = sub.argmax(axis=1).astype(np.float64) - 0.5
    right = (m.shape[1] - 1 - sub[:, ::-1].argmax(axis=1)).astype(np.float64) + 0.5
    v = rows.astype(np.float64)
    pts = [np.stack([left, v], 1), np.stack([right, v], 1),
           [[left[0], v[0] - 0.5], [right[0], v[0] - 0.5], [left[-1], v[-1] + 0.5], [right[-1], v[-1] + 0.5]]]
    all_pts = np.concatenate([np.asarray(p, dtype=np.float64) for p in pts])
    all_pts += np.asarray(origin_px, dtype=np.float64)
    hull = cv2.convexHull(all_pts.astype(np.float32))
    simple = cv2.approxPolyDP(hull, _OUTLINE_TOLERANCE_PX, True).reshape(-1, 2).astype(np.float64)
    if simple.shape[0] < 3:
        simple = hull.reshape(-1, 2).astype(np.float64)
    return simple if simple.shape[0] >= 3 else None


def _axis_points_px(det: FrameDetection, kind: MotionType) -> NDArray[np.float64] | None:
    """Two image points (2, 2) of the detection's 2D axis, about one box diagonal apart, near the box."""
    x1, y1, x2, y2 = det.box_xyxy_px
    half = 0.5 * max(math.hypot(x2 - x1, y2 - y1), 2.0)
    centre = det.center_px
    if kind == "rotation":
        if det.rotation_axis is None:
            return None
        s, c, p = det.rotation_axis
        norm = math.hypot(s, c)
        if norm == 0.0:
            return None
        s, c = s / norm, c / norm
        foot = centre + p * np.array([c, s])
    else:
        if det.translation_axis is None:
            return None
        s, c = det.translation_axis
        norm = math.hypot(s, c)
        if norm == 0.0:
            return None
        s, c = s / norm, c / norm
        foot = centre
    direction = np.array([-s, c])
    return np.stack([foot - half * direction, foot + half * direction])


def _hypothesis(kind: MotionType, position: int, plane: Plane, outline_px: NDArray[np.float64],
              axis_px: NDArray[np.float64], source: DirectionSource, camera: Camera) -> Hypothesis | None:
    outline_m = lift_pixels_to_plane(outline_px, plane, camera)
    if not np.all(np.isfinite(outline_m)):
        return None
    try:
        lifted = lift_axis_to_plane(axis_px.reshape(4), plane, camera)
    except ValueError:
        return None
    centroid = outline_m.mean(axis=0)
    if source == "hinge":
        axis = Axis3D(tuple(lifted.closest_point_to(centroid)), lifted.direction)
    elif source == "in_plane":
        axis = Axis3D(tuple(centroid), lifted.direction)
    else:
        axis = Axis3D.from_point_direction(centroid, -plane.n)
    return Hypothesis(kind=kind, reference_position=position, plane=plane, axis=axis, outline_px=outline_px,
                      outline_m=outline_m, axis_px=axis_px, direction_source=source)


def build_hypotheses(det: FrameDetection, position: int, mask: NDArray[np.bool_], origin_px: tuple[int, int],
                     camera: Camera) -> list[Hypothesis]:
    """Hypotheses lifted from one reference detection (empty when it lacks a plane, an axis or a mask).

    A rotation detection gives one hypothesis (the hinge). A translation detection gives two: the 2D
    translation line lifted into the part's plane (the official choice, right for sliding parts) and
    the plane normal pointing to the camera (right for drawers, whose fronts move along their normal).
    """
    plane = det.plane
    axis_px = _axis_points_px(det, det.kind)
    outline = mask_outline_px(mask, origin_px)
    if plane is None or axis_px is None or outline is None:
        return []
    sources: tuple[DirectionSource, ...] = ("hinge",) if det.kind == "rotation" else ("in_plane", "normal")
    out = [_hypothesis(det.kind, position, plane, outline, axis_px, s, camera) for s in sources]
    return [h for h in out if h is not None]


def rebuild_with_normal(hyp: Hypothesis, normal: NDArray[np.float64], camera: Camera) -> Hypothesis | None:
    """The same hypothesis on a plane with a new ``normal`` through the old segment's centroid."""
    plane = Plane.from_point_normal(hyp.centroid_m, normal)
    return _hypothesis(hyp.kind, hyp.reference_position, plane, hyp.outline_px, hyp.axis_px,
                     hyp.direction_source, camera)
