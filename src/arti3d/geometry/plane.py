"""Planes n . X = d. Frame: OpenCV camera frame, metres (see ``arti3d.conventions``).

A plane is a unit normal ``n`` and an offset ``d`` (metres) with n . X = d for points X on it; we keep
d > 0 so that n points from the camera towards the plane (official spec section 0.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from arti3d.geometry.camera import Camera

__all__ = [
    "Plane",
    "lift_mask_to_plane",
    "lift_pixels_to_plane",
    "plane_offset_from_depth",
]

_EPS = 1e-12


@dataclass(frozen=True, slots=True)
class Plane:
    """A plane in the camera frame.

    Attributes:
        normal: unit normal (3,) as a tuple, camera frame.
        offset_m: offset d in metres, n . X = d.
    """

    normal: tuple[float, float, float]
    offset_m: float

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=np.float64)
        if n.shape != (3,) or not np.all(np.isfinite(n)):
            raise ValueError(f"Plane.normal must be 3 finite numbers. Got {self.normal!r}")
        if abs(float(np.linalg.norm(n)) - 1.0) > 1e-6:
            raise ValueError(f"Plane.normal must be a unit vector. Got norm {np.linalg.norm(n)}")
        if not math.isfinite(self.offset_m):
            raise ValueError(f"Plane.offset_m must be finite. Got {self.offset_m}")

    @classmethod
    def from_normal_offset(cls, normal: ArrayLike, offset_m: float) -> Plane:
        """Normalise ``normal`` and flip (n, d) so that d >= 0."""
        n = np.asarray(normal, dtype=np.float64)
        norm = float(np.linalg.norm(n))
        if n.shape != (3,) or norm < _EPS:
            raise ValueError(f"normal must be a non-zero 3-vector. Got {normal!r}")
        n = n / norm
        d = float(offset_m) / norm
        if d < 0:
            n, d = -n, -d
        return cls(tuple(float(x) for x in n), d)  # type: ignore[arg-type]

    @classmethod
    def from_point_normal(cls, point: ArrayLike, normal: ArrayLike) -> Plane:
        """Plane through ``point`` with normal ``normal`` (any length, any sign)."""
        n = np.asarray(normal, dtype=np.float64)
        return cls.from_normal_offset(n, float(np.dot(n, np.asarray(point, dtype=np.float64))))

    @classmethod
    def from_vector(cls, vector: ArrayLike) -> Plane:
        """From the official single 3-vector pi = n * d (camera frame)."""
        v = np.asarray(vector, dtype=np.float64)
        d = float(np.linalg.norm(v))
        if d < _EPS:
            raise ValueError(f"plane vector must be non-zero. Got {vector!r}")
        return cls.from_normal_offset(v / d, d)

    @property
    def n(self) -> NDArray[np.float64]:
        """The normal as a (3,) array."""
        return np.asarray(self.normal, dtype=np.float64)

    @property
    def vector(self) -> NDArray[np.float64]:
        """The official single-vector form pi = n * d."""
        return self.n * self.offset_m

    def signed_distance(self, points: ArrayLike) -> NDArray[np.float64]:
        """n . X - d for points (*, 3), metres."""
        return np.asarray(points, dtype=np.float64) @ self.n - self.offset_m

    def intersect_rays(self, rays: ArrayLike) -> NDArray[np.float64]:
        """Points where rays from the camera centre (*, 3) meet the plane.

        Rays parallel to the plane or pointing away from it (n . r <= 0 with d > 0) give NaN: unlike
        the official code, points at infinity or behind the camera are never returned.
        """
        r = np.asarray(rays, dtype=np.float64)
        denom = r @ self.n
        ok = denom * self.offset_m > _EPS
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(ok, self.offset_m / np.where(ok, denom, 1.0), np.nan)
        return r * lam[..., None]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"normal": list(self.normal), "offset_m": self.offset_m}

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Plane:
        """Inverse of :meth:`to_dict`."""
        normal = cast("list[float]", data["normal"])  # checked by __post_init__
        offset = float(cast(float, data["offset_m"]))
        return cls(cast("tuple[float, float, float]", tuple(float(x) for x in normal)), offset)


def plane_offset_from_depth(depth_m: ArrayLike, mask: ArrayLike, normal: ArrayLike, camera: Camera) -> float | None:
    """Plane offset d (metres) from a depth map, a mask and a normal, exactly as spec section 3.2.

    Every mask pixel (u, v) is back-projected to P = D(u, v) K^-1 [u, v, 1]^T and d is the mean of
    n . P over the mask, with n the normalised ``normal`` (camera frame; norm clamped at 1e-8).

    Args:
        depth_m: (H, W) z-depth in metres.
        mask: (H, W) bool.
        normal: (3,) plane normal in the camera frame.
        camera: intrinsics of the depth map (the official code uses ``Camera.default(640, 480)``).

    Returns:
        d in metres, or None for an empty mask (the official code then keeps the unit normal).
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    if depth.shape != m.shape or depth.shape != (camera.height, camera.width):
        raise ValueError(
            f"depth {depth.shape} and mask {m.shape} must both be (H, W) = {(camera.height, camera.width)}")
    n = np.asarray(normal, dtype=np.float64)
    n = n / max(float(np.linalg.norm(n)), 1e-8)
    v, u = np.nonzero(m)
    if u.size == 0:
        return None
    rays = camera.rays(np.stack([u, v], axis=-1).astype(np.float64))
    points = rays * depth[v, u][:, None]
    return float(np.mean(points @ n))


def lift_pixels_to_plane(uv: ArrayLike, plane: Plane, camera: Camera) -> NDArray[np.float64]:
    """3D points (*, 3) where the rays through pixels ``uv`` (*, 2) meet ``plane`` (NaN if they do not)."""
    return plane.intersect_rays(camera.rays(uv))


def lift_mask_to_plane(mask: ArrayLike, plane: Plane, camera: Camera) -> NDArray[np.float64]:
    """Lift every pixel centre of a bool (H, W) mask onto ``plane``: (N, 3) points in row-major order."""
    m = np.asarray(mask, dtype=bool)
    v, u = np.nonzero(m)
    return lift_pixels_to_plane(np.stack([u, v], axis=-1).astype(np.float64), plane, camera)
