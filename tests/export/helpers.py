"""Small geometric checks shared by the exporter tests."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera

#: The exported outline comes from a pixel-centre mask contour: its points lie up to ~1 px inside the true
#: polygon edge (half a pixel from the centre convention plus the polygon simplification of 0.75 px).
OUTLINE_TOL_PX = 1.6
#: glTF stores float32: positions of metre-scale values keep ~1e-7 relative precision.
FLOAT32_ATOL_M = 2e-6


def distance_to_polygon_px(points_px: NDArray[np.float64], polygon_px: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance (N,) from each point to the nearest edge of a closed polygon (K, 2)."""
    a = polygon_px
    b = np.roll(polygon_px, -1, axis=0)
    ab = b - a
    ap = points_px[:, None, :] - a[None]
    t = np.clip(np.sum(ap * ab[None], axis=-1) / np.sum(ab * ab, axis=-1)[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(points_px[:, None, :] - nearest, axis=-1), axis=1)


def outline_error_px(points_m: NDArray[np.float64], corners_m: NDArray[np.float64], camera: Camera) -> float:
    """Largest image distance between projected points and the true part outline (projected corners)."""
    return float(distance_to_polygon_px(camera.project(points_m), camera.project(corners_m)).max())


def quaternion_matrix(q_xyzw: NDArray[np.float64]) -> NDArray[np.float64]:
    """3x3 rotation matrix of a unit quaternion (x, y, z, w) (glTF order), written out independently."""
    x, y, z, w = (float(v) for v in q_xyzw / np.linalg.norm(q_xyzw))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
