"""Camera intrinsics and placement for a clip. Frames: world (``arti3d.synth.scene``) -> OpenCV camera.

Intrinsics are drawn around ``Camera.default`` (focal length x 0.8 to 1.25, principal point within 1 %
of the centre, square pixels). The camera stands inside the room, looks at the articulated part from
an azimuth of up to +-45 degrees and an elevation of -5 to 35 degrees, at a distance that makes the part
fill 30 to 90 % of the image height, with a small aim error and roll. X_cam = R_cw X_world + t_cw.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.geometry.motion import rotation_matrices
from arti3d.synth.shapes import Sampler

__all__ = ["look_at", "sample_intrinsics", "sample_pose"]


def sample_intrinsics(sampler: Sampler, width: int, height: int) -> Camera:
    """Intrinsics around the default camera of a ``width`` x ``height`` image."""
    base = Camera.default(width, height)
    f = base.fx * sampler.uniform("focal_scale", 0.8, 1.25)
    cx = base.cx + sampler.uniform("cx_offset", -0.01, 0.01) * width
    cy = base.cy + sampler.uniform("cy_offset", -0.01, 0.01) * height
    return Camera(fx=f, fy=f, cx=cx, cy=cy, width=width, height=height)


def look_at(position: NDArray[np.float64], target: NDArray[np.float64], roll_rad: float
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R_cw, t_cw) of a camera at ``position`` looking at ``target`` with world +y up, rolled by ``roll_rad``."""
    fwd = target - position
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.array([0.0, 1.0, 0.0]))
    if np.linalg.norm(right) < 1e-6:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    rot = np.stack([right, down, fwd])
    roll = rotation_matrices([0.0, 0.0, 1.0], [roll_rad])[0]
    rot = roll @ rot
    return rot, -rot @ position


def sample_pose(sampler: Sampler, camera: Camera, target: NDArray[np.float64], size_m: float,
                bounds: tuple[float, float, float, float]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R_cw, t_cw) looking at ``target`` (world) so that an object of ``size_m`` fills part of the view."""
    vfov = 2.0 * math.atan(camera.height / 2.0 / camera.fy)
    frac = sampler.uniform("fill_fraction", 0.3, 0.9)
    dist = size_m / (frac * 2.0 * math.tan(vfov / 2.0))
    # Small parts (laptops, microwaves) are filmed from further away so a person fits in between.
    dist = float(np.clip(dist, 1.0 if size_m > 0.5 else 1.5, 4.5))
    az = math.radians(sampler.uniform("azimuth_deg", -45.0, 45.0))
    el = math.radians(sampler.uniform("elevation_deg", -5.0, 35.0))
    pos = target + dist * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    x0, x1, z1, hgt = bounds
    pos[0] = np.clip(pos[0], x0 + 0.2, x1 - 0.2)
    pos[1] = np.clip(pos[1], 0.4, hgt - 0.3)
    pos[2] = np.clip(pos[2], 0.5, z1 - 0.15)
    jitter = np.array([sampler.uniform("aim_dx", -0.1, 0.1), sampler.uniform("aim_dy", -0.1, 0.1), 0.0]) * size_m
    roll = math.radians(sampler.uniform("roll_deg", -4.0, 4.0))
    return look_at(pos, target + jitter, roll)
