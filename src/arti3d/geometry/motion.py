"""Rigid motions of articulated parts. Frame: OpenCV camera frame, metres, radians (``arti3d.conventions``).

Rotation by angle a (radians, right-hand rule) about an axis line through ``point`` with unit
``direction``, and translation by s metres along a unit direction. Everything is batched over an array
of A motions and N points; column-vector convention X' = R X + t. Names say what comes back: matrices
(``rotation_matrices``), (R, t) pairs (``rotation_rt``), 4x4 transforms (``rotation_4x4``, ``translation_4x4``)
or moved points (``rotate_points``, ``translate_points``).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "rotate_points",
    "rotation_rt",
    "rotation_4x4",
    "rotation_matrices",
    "translate_points",
    "translation_4x4",
]


def _unit(direction: ArrayLike) -> NDArray[np.float64]:
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    norm = float(np.linalg.norm(d))
    if norm < 1e-12:
        raise ValueError(f"direction must be non-zero. Got {direction!r}")
    return d / norm


def rotation_matrices(direction: ArrayLike, angles_rad: ArrayLike) -> NDArray[np.float64]:
    """Rodrigues rotation matrices (A, 3, 3) about ``direction`` for angles (A,) in radians.

    R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2, right-hand rule.
    """
    k = _unit(direction)
    a = np.atleast_1d(np.asarray(angles_rad, dtype=np.float64))
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    kx2 = kx @ kx
    s = np.sin(a)[:, None, None]
    c = np.cos(a)[:, None, None]
    return np.eye(3)[None] + s * kx[None] + (1.0 - c) * kx2[None]


def rotation_rt(point: ArrayLike, direction: ArrayLike,
                        angles_rad: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R, t) with R (A, 3, 3), t (A, 3): rotation about the line through ``point``; X' = R X + t."""
    p = np.asarray(point, dtype=np.float64).reshape(3)
    rot = rotation_matrices(direction, angles_rad)
    t = p[None] - rot @ p
    return rot, t


def rotation_4x4(point: ArrayLike, direction: ArrayLike, angles_rad: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous (A, 4, 4) transforms of :func:`rotation_rt`."""
    rot, t = rotation_rt(point, direction, angles_rad)
    out = np.zeros((rot.shape[0], 4, 4))
    out[:, :3, :3] = rot
    out[:, :3, 3] = t
    out[:, 3, 3] = 1.0
    return out


def translation_4x4(direction: ArrayLike, displacements_m: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous (A, 4, 4) translations by s (A,) metres along ``direction``."""
    d = _unit(direction)
    s = np.atleast_1d(np.asarray(displacements_m, dtype=np.float64))
    out = np.tile(np.eye(4), (s.shape[0], 1, 1))
    out[:, :3, 3] = s[:, None] * d[None]
    return out


def rotate_points(points: ArrayLike, point: ArrayLike, direction: ArrayLike,
                      angles_rad: ArrayLike) -> NDArray[np.float64]:
    """Rotate points (N, 3) about the axis line for each angle (A,): returns (A, N, 3)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3). Got {pts.shape}")
    rot, t = rotation_rt(point, direction, angles_rad)
    return np.einsum("aij,nj->ani", rot, pts) + t[:, None, :]


def translate_points(points: ArrayLike, direction: ArrayLike, displacements_m: ArrayLike) -> NDArray[np.float64]:
    """Translate points (N, 3) by each displacement (A,) metres along ``direction``: returns (A, N, 3)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3). Got {pts.shape}")
    d = _unit(direction)
    s = np.atleast_1d(np.asarray(displacements_m, dtype=np.float64))
    return pts[None] + s[:, None, None] * d[None, None, :]


#: Names before the rename, kept one release: old -> new.
DEPRECATED_NAMES = {"rotation_about_axis": "rotation_rt", "rotation_about_axis_4x4": "rotation_4x4",
                    "rotate_about_axis": "rotate_points", "translate_along": "translate_points"}


def __getattr__(name: str) -> Any:
    if name in DEPRECATED_NAMES:
        new = DEPRECATED_NAMES[name]
        warnings.warn(f"arti3d.geometry.motion.{name} is deprecated; use {new}", DeprecationWarning, stacklevel=2)
        return globals()[new]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
