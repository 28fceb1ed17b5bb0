"""Synthetic tracks from known 3D motion, built with the geometry core (camera frame, metres, pixels).

A part is a 3D rectangle moved by a rotation about a hinge or a translation; each frame's detection
holds the projected quad's mask (``polygon_to_mask``), its box, the plane (normal away from the
camera, offset), and the 2D axis encoded from the projected 3D axis. Ground truth directions follow
the optimiser's sign rule: positive values move the part towards the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.axis2d import encode_translation_axis, line_params_from_points
from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle, polygon_to_mask
from arti3d.geometry.motion import rotate_points, rotation_matrices, translate_points
from arti3d.geometry.plane import Plane
from arti3d.results import FrameDetection, MotionType


@dataclass(frozen=True)
class Scene:
    """A part and its motion: corners at value 0, axis, per-frame values (rad or m)."""

    kind: MotionType
    corners_m: NDArray[np.float64]  # (4, 3)
    axis_point_m: NDArray[np.float64]
    axis_direction: NDArray[np.float64]
    values: NDArray[np.float64]  # (F,)

    def corners_at(self, value: float) -> NDArray[np.float64]:
        if self.kind == "rotation":
            return rotate_points(self.corners_m, self.axis_point_m, self.axis_direction, [value])[0]
        return translate_points(self.corners_m, self.axis_direction, [value])[0]


@dataclass
class Noise:
    """Corruptions of the clean detections (fractions, degrees)."""

    mask_area_frac: float = 0.0
    missing_frac: float = 0.0
    normal_deg: float = 0.0
    occluded_frac: float = 0.0  # fraction of frames with an occluder
    occluder_cover: float = 0.25  # fraction of the part's mask it covers


def _rect(centre: NDArray[np.float64], u: NDArray[np.float64], v: NDArray[np.float64],
          half_u: float, half_v: float) -> NDArray[np.float64]:
    return np.array([centre - half_u * u - half_v * v, centre + half_u * u - half_v * v,
                     centre + half_u * u + half_v * v, centre - half_u * u + half_v * v])


def _yaw_pitch(yaw_deg: float, pitch_deg: float) -> NDArray[np.float64]:
    """Rotation: yaw about the camera's y axis, then pitch about its x axis."""
    ry = rotation_matrices([0.0, 1.0, 0.0], [math.radians(yaw_deg)])[0]
    rx = rotation_matrices([1.0, 0.0, 0.0], [math.radians(pitch_deg)])[0]
    return rx @ ry


def door_scene(frames: int = 90, opening_deg: float = 70.0, static_deg: float | None = None) -> Scene:
    """A 0.5 x 0.8 m door 2.2 m away, turned 25 degrees away at rest, vertical hinge on its left edge."""
    rot = _yaw_pitch(-25.0, -10.0)
    right, down = rot @ np.array([1.0, 0, 0]), rot @ np.array([0, 1.0, 0])
    hinge = np.array([-0.3, 0.05, 2.2])
    corners = np.array([hinge - 0.4 * down, hinge - 0.4 * down + 0.5 * right,
                        hinge + 0.4 * down + 0.5 * right, hinge + 0.4 * down])
    values = (np.full(frames, math.radians(static_deg)) if static_deg is not None
              else np.radians(np.linspace(0.0, opening_deg, frames)))
    return _towards_camera(Scene("rotation", corners, hinge, down, values))


def lid_scene(frames: int = 90, start_deg: float = 40.0, opening_deg: float = 70.0) -> Scene:
    """A 0.6 x 0.4 m laptop-like lid 1.9 m ahead, seen from 25 degrees above, hinged along its back edge.

    Values are the lid's angle above the horizontal, from ``start_deg`` (its inner face already turned
    to the camera, away from the edge-on view at 25 degrees) opening by ``opening_deg``.
    """
    rot = _yaw_pitch(15.0, 25.0)
    right, back = rot @ np.array([1.0, 0, 0]), rot @ np.array([0, 0, 1.0])
    hinge = np.array([0.0, 0.1, 2.0])
    corners = np.array([hinge - 0.3 * right, hinge + 0.3 * right,
                        hinge + 0.3 * right - 0.4 * back, hinge - 0.3 * right - 0.4 * back])
    up = rot @ np.array([0, -1.0, 0])
    front = corners[2] - hinge
    direction = right if np.cross(right, front) @ up > 0 else -right  # positive angles lift the front edge
    values = np.radians(start_deg + np.linspace(0.0, opening_deg, frames))
    return Scene("rotation", corners, hinge, direction, values)


def drawer_scene(frames: int = 90, travel_m: float = 0.35) -> Scene:
    """A 0.45 x 0.2 m drawer front 1.9 m away, below eye level, pulled out along its normal."""
    rot = _yaw_pitch(-20.0, 25.0)
    right, down = rot @ np.array([1.0, 0, 0]), rot @ np.array([0, 1.0, 0])
    centre = np.array([0.1, 0.35, 1.9])
    corners = _rect(centre, right, down, 0.225, 0.1)
    normal = np.cross(right, down)
    values = np.linspace(0.0, travel_m, frames)
    return _towards_camera(Scene("translation", corners, centre, normal, values))


def slide_scene(frames: int = 60, travel_m: float = 0.3) -> Scene:
    """A 0.4 x 0.7 m sliding panel 2.4 m away, turned 30 degrees, sliding 0.3 m along its own plane."""
    rot = _yaw_pitch(-30.0, 5.0)
    right, down = rot @ np.array([1.0, 0, 0]), rot @ np.array([0, 1.0, 0])
    centre = np.array([-0.25, 0.0, 2.4])
    return Scene("translation", _rect(centre, right, down, 0.2, 0.35), centre, right,
                 np.linspace(0.0, travel_m, frames))


def _towards_camera(scene: Scene) -> Scene:
    """Flip the axis direction (and keep the motion) so that positive values move towards the camera."""
    c = scene.corners_m.mean(axis=0)
    n = Plane.from_point_normal(c, np.cross(scene.corners_m[1] - scene.corners_m[0],
                                            scene.corners_m[3] - scene.corners_m[0])).n
    d = scene.axis_direction / np.linalg.norm(scene.axis_direction)
    velocity = np.cross(d, c - scene.axis_point_m) if scene.kind == "rotation" else d
    if velocity @ n > 0:
        d = -d
    return Scene(scene.kind, scene.corners_m, scene.axis_point_m, d, scene.values)


def _noisy_mask(mask: NDArray[np.bool_], frac: float) -> NDArray[np.bool_]:
    area = float(mask.sum())
    perimeter = float(cv2.arcLength(cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                                     cv2.CHAIN_APPROX_NONE)[0][0], True))
    radius = int(round(abs(frac) * area / max(perimeter, 1.0)))
    if radius == 0:
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    op = cv2.dilate if frac > 0 else cv2.erode
    return op(mask.astype(np.uint8), kernel).astype(bool)


def _perturb(normal: NDArray[np.float64], deg: float, rng: np.random.Generator) -> NDArray[np.float64]:
    if deg == 0:
        return normal
    axis = np.cross(normal, rng.normal(size=3))
    return rotation_matrices(axis, [math.radians(deg)])[0] @ normal


def _occluder(mask: NDArray[np.bool_], cover: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    """A full-height vertical band (a person) covering about ``cover`` of the mask."""
    cols = mask.sum(axis=0).astype(np.float64)
    cum = np.cumsum(cols) / cols.sum()
    start = rng.uniform(0.1, 0.9 - cover)
    lo, hi = int(np.searchsorted(cum, start)), int(np.searchsorted(cum, start + cover))
    occ = np.zeros_like(mask)
    occ[:, lo:hi + 1] = True
    return occ


def render(scene: Scene, camera: Camera, noise: Noise | None = None, seed: int = 0
           ) -> tuple[list[list[FrameDetection]], list[NDArray[np.bool_] | None]]:
    """Per-frame detections (one per frame, or none when dropped) and occluder masks."""
    nz = noise or Noise()
    rng = np.random.default_rng(seed)
    dets: list[list[FrameDetection]] = []
    occs: list[NDArray[np.bool_] | None] = []
    for f, value in enumerate(scene.values):
        corners = scene.corners_at(float(value))
        mask = polygon_to_mask(camera.project(corners), camera.height, camera.width)
        occ = None
        if nz.occluded_frac and rng.uniform() < nz.occluded_frac:
            occ = _occluder(mask, nz.occluder_cover, rng)
        if nz.mask_area_frac:
            mask = _noisy_mask(mask, rng.uniform(-nz.mask_area_frac, nz.mask_area_frac))
        if occ is not None:
            mask = mask & ~occ
        drop = nz.missing_frac and 0 < f < len(scene.values) - 1 and rng.uniform() < nz.missing_frac
        occs.append(occ)
        if drop or not mask.any():
            dets.append([])
            continue
        dets.append([_detection(scene, camera, f, corners, mask, nz, rng)])
    return dets, occs


def _detection(scene: Scene, camera: Camera, f: int, corners: NDArray[np.float64], mask: NDArray[np.bool_],
               nz: Noise, rng: np.random.Generator) -> FrameDetection:
    box = mask_to_box(mask)
    assert box is not None
    centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    c3 = corners.mean(axis=0)
    true_plane = Plane.from_point_normal(c3, np.cross(corners[1] - corners[0], corners[3] - corners[0]))
    normal = _perturb(true_plane.n, nz.normal_deg, rng)
    plane = Plane.from_normal_offset(normal, float(normal @ c3))
    rot_axis = trans_axis = None
    if scene.kind == "rotation":
        ends = camera.project(np.stack([scene.axis_point_m - 0.4 * scene.axis_direction,
                                        scene.axis_point_m + 0.4 * scene.axis_direction]))
        rot_axis = line_params_from_points(ends[0], ends[1], centre)
    else:
        ends = camera.project(np.stack([c3, c3 + 0.1 * scene.axis_direction]))
        trans_axis = encode_translation_axis(ends.reshape(4), centre)
    return FrameDetection(frame_index=f, box_xyxy_px=box, score=1.0, kind=scene.kind, mask=mask_to_rle(mask),
                          plane_normal=plane.normal, plane_offset_m=plane.offset_m,
                          rotation_axis=rot_axis, translation_axis=trans_axis)


def angle_between_deg(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Angle in degrees between two directions (sign-sensitive)."""
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(np.clip(c, -1.0, 1.0)))
