"""Geometry self-check: a known 3D door swung about its hinge, pushed through every conversion.

Builds a 0.8 m x 2.0 m door 2.5 m in front of the default camera, rotates it 0 -> 60 degrees about its
vertical hinge over 30 frames, projects its masks, axes and depth with the default camera, and measures
the round-trip error of each conversion of the geometry core. ``arti3d selfcheck`` prints the report;
``make demo`` runs it until the full pipeline exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arti3d.conventions import camera_to_gltf, camera_to_official, gltf_to_camera, official_to_camera
from arti3d.geometry.axis2d import axis_line_in_image, decode_axis_official, encode_axis
from arti3d.geometry.axis3d import Axis3D, lift_axis_to_plane
from arti3d.geometry.boxes import box_center, mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle, polygon_to_mask, rle_to_mask
from arti3d.geometry.motion import rotate_points, rotation_matrices
from arti3d.geometry.plane import Plane, lift_mask_to_plane, plane_offset_from_depth

__all__ = ["CheckRow", "run_selfcheck"]


@dataclass(frozen=True, slots=True)
class CheckRow:
    """One line of the self-check report: the worst error of one conversion over all frames."""

    name: str
    max_error: float
    unit: str
    tolerance: float

    @property
    def ok(self) -> bool:
        """True when the error is within tolerance."""
        return self.max_error <= self.tolerance


def run_selfcheck(width: int = 640, height: int = 480, num_frames: int = 30) -> list[CheckRow]:
    """Run the door round trip and return one :class:`CheckRow` per conversion."""
    cam = Camera.default(width, height)
    hinge_point = np.array([-0.4, 0.0, 2.5])
    hinge_dir = np.array([0.0, -1.0, 0.0])  # up in the camera frame; positive angles open towards the camera
    corners = np.array([[-0.4, -1.0, 2.5], [0.4, -1.0, 2.5], [0.4, 1.0, 2.5], [-0.4, 1.0, 2.5]])
    angles = np.radians(np.linspace(0.0, 60.0, num_frames))
    moved = rotate_points(corners, hinge_point, hinge_dir, angles)
    rest_normal = np.array([0.0, 0.0, 1.0])
    normals = rotation_matrices(hinge_dir, angles) @ rest_normal
    errs: dict[str, float] = {k: 0.0 for k in ("lift", "offset", "axis_line", "axis_dir", "rle", "official",
                                                "rotation", "scaled", "box")}
    grid = cam.pixel_grid()
    hinge = Axis3D.from_point_direction(hinge_point, hinge_dir)
    hinge_ends = np.stack([hinge_point + hinge_dir * 1.0, hinge_point - hinge_dir * 1.0])
    for i in range(num_frames):
        plane = Plane.from_point_normal(moved[i, 0], normals[i])
        mask = polygon_to_mask(cam.project(moved[i]), height, width)
        # Analytic depth of the plane at every pixel (z of the ray/plane intersection).
        depth = plane.intersect_rays(cam.rays(grid))[..., 2]
        depth = np.where(np.isfinite(depth), depth, 0.0)
        d = plane_offset_from_depth(depth, mask, plane.normal, cam)
        errs["offset"] = max(errs["offset"], abs((d if d is not None else math.inf) - plane.offset_m))
        pts = lift_mask_to_plane(mask, plane, cam)
        v, u = np.nonzero(mask)
        errs["lift"] = max(errs["lift"], float(np.max(np.abs(cam.project(pts) - np.stack([u, v], -1)))))
        box = mask_to_box(mask)
        if box is None:
            raise RuntimeError(f"self-check frame {i}: the door left the image")
        errs["box"] = max(errs["box"], float(np.max(np.abs(np.array(box) - np.array(mask_to_box(rle_to_mask(
            mask_to_rle(mask))) or (0, 0, 0, 0))))))
        errs["rle"] = max(errs["rle"], float(np.sum(rle_to_mask(mask_to_rle(mask)) != mask)))
        seg = cam.project(hinge_ends).reshape(4)
        center = box_center(box)[0]
        s, c, q = encode_axis(seg, center)
        line = axis_line_in_image(s, c, q * 100.0, center, width, height)
        if line is None:
            raise RuntimeError(f"self-check frame {i}: the hinge left the image")
        # distance of both true projected hinge ends to the decoded line
        p0, p1 = line[:2], line[2:]
        nvec = np.array([-(p1 - p0)[1], (p1 - p0)[0]]) / np.linalg.norm(p1 - p0)
        errs["axis_line"] = max(errs["axis_line"], float(np.max(np.abs((seg.reshape(2, 2) - p0) @ nvec))))
        axis3d = lift_axis_to_plane(line, plane, cam)
        errs["axis_dir"] = max(errs["axis_dir"], axis3d.angle_to_deg(hinge))
        errs["official"] = max(errs["official"], float(np.max(np.abs(camera_to_official(official_to_camera(
            moved[i])) - moved[i]))), float(np.max(np.abs(gltf_to_camera(camera_to_gltf(moved[i])) - moved[i]))))
        rot = rotation_matrices(hinge_dir, [angles[i]])[0]
        inv = rotation_matrices(hinge_dir, [-angles[i]])[0]
        errs["rotation"] = max(errs["rotation"], float(np.max(np.abs(rot @ inv - np.eye(3)))))
    big = cam.scaled(2 * width, 2 * height).scaled(width, height)
    errs["scaled"] = float(np.max(np.abs(big.K - cam.K)))
    official = decode_axis_official(0.0302891, -0.9995412, 0.7496559, (200, 225))
    return [
        CheckRow("lift mask to plane -> project (px)", errs["lift"], "px", 1e-6),
        CheckRow("plane offset from depth (spec 3.2)", errs["offset"], "m", 1e-9),
        CheckRow("axis encode -> decode (line dist.)", errs["axis_line"], "px", 1e-6),
        CheckRow("2D axis -> 3D hinge direction", errs["axis_dir"], "deg", 1e-6),
        CheckRow("mask -> RLE -> mask (pixels)", errs["rle"], "px", 0.0),
        CheckRow("mask -> box -> RLE box", errs["box"], "px", 0.0),
        CheckRow("camera <-> official / glTF frames", errs["official"], "m", 1e-12),
        CheckRow("rotation R(a) R(-a) - I", errs["rotation"], "", 1e-12),
        CheckRow("camera scaled x2 then /2 (K entries)", errs["scaled"], "px", 1e-9),
        CheckRow("official decode vs spec 2.5 (118,0)-(132,479)",
                 float(np.max(np.abs(np.array(official) - np.array([118, 0, 132, 479])))), "px", 0.0),
    ]
