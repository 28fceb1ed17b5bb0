"""3D articulation axes. Frame: OpenCV camera frame, metres (see ``arti3d.conventions``).

An axis is a line (point, unit direction). Rotation follows the right-hand rule about ``direction``;
a translation axis uses only ``direction``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from arti3d.geometry.axis2d import axis_line_in_image
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane, lift_pixels_to_plane

__all__ = ["Axis3D", "lift_axis_to_plane", "lift_translation_to_plane"]


@dataclass(frozen=True, slots=True)
class Axis3D:
    """A 3D line in the camera frame.

    Attributes:
        point_m: a point on the line (3,), metres.
        direction: unit direction (3,).
    """

    point_m: tuple[float, float, float]
    direction: tuple[float, float, float]

    def __post_init__(self) -> None:
        p = np.asarray(self.point_m, dtype=np.float64)
        d = np.asarray(self.direction, dtype=np.float64)
        if p.shape != (3,) or d.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(d))):
            raise ValueError(f"Axis3D needs finite 3-vectors. Got point {self.point_m!r}, direction {self.direction!r}")
        if abs(float(np.linalg.norm(d)) - 1.0) > 1e-6:
            raise ValueError(f"Axis3D.direction must be a unit vector. Got norm {np.linalg.norm(d)}")

    @classmethod
    def from_points(cls, a: ArrayLike, b: ArrayLike) -> Axis3D:
        """The line through two distinct points, directed from ``a`` to ``b``, anchored at ``a``."""
        pa = np.asarray(a, dtype=np.float64)
        pb = np.asarray(b, dtype=np.float64)
        d = pb - pa
        norm = float(np.linalg.norm(d))
        if not np.isfinite(norm) or norm < 1e-12:
            raise ValueError(f"Axis3D.from_points needs two distinct finite points. Got {a!r}, {b!r}")
        return cls(_tup(pa), _tup(d / norm))

    @classmethod
    def from_point_direction(cls, point: ArrayLike, direction: ArrayLike) -> Axis3D:
        """Normalise ``direction``."""
        d = np.asarray(direction, dtype=np.float64)
        norm = float(np.linalg.norm(d))
        if norm < 1e-12:
            raise ValueError(f"direction must be non-zero. Got {direction!r}")
        return cls(_tup(np.asarray(point, dtype=np.float64)), _tup(d / norm))

    @property
    def p(self) -> NDArray[np.float64]:
        """Point as a (3,) array."""
        return np.asarray(self.point_m, dtype=np.float64)

    @property
    def d(self) -> NDArray[np.float64]:
        """Direction as a (3,) array."""
        return np.asarray(self.direction, dtype=np.float64)

    def closest_point_to(self, point: ArrayLike) -> NDArray[np.float64]:
        """The point of the line closest to ``point`` (3,)."""
        q = np.asarray(point, dtype=np.float64)
        return self.p + float(np.dot(q - self.p, self.d)) * self.d

    def distance_to(self, points: ArrayLike) -> NDArray[np.float64]:
        """Distance in metres from points (*, 3) to the line."""
        q = np.asarray(points, dtype=np.float64) - self.p
        return np.linalg.norm(q - (q @ self.d)[..., None] * self.d, axis=-1)

    def angle_to_deg(self, other: Axis3D) -> float:
        """Angle in degrees between the two lines' directions, sign-invariant (in [0, 90])."""
        c = abs(float(np.dot(self.d, other.d)))
        return math.degrees(math.acos(min(1.0, c)))

    def canonical(self) -> Axis3D:
        """Same line anchored at its point closest to the camera centre (the origin)."""
        return Axis3D(_tup(self.closest_point_to(np.zeros(3))), self.direction)

    def reversed(self) -> Axis3D:
        """Same line, opposite direction (a rotation by +a about it is one by -a about the original)."""
        return Axis3D(self.point_m, _tup(-self.d))

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready dict."""
        return {"point_m": list(self.point_m), "direction": list(self.direction)}

    @classmethod
    def from_dict(cls, data: dict[str, list[float]]) -> Axis3D:
        """Inverse of :meth:`to_dict`."""
        return cls(_tup(data["point_m"]), _tup(data["direction"]))


def _tup(x: ArrayLike) -> tuple[float, float, float]:
    a = np.asarray(x, dtype=np.float64).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


def lift_axis_to_plane(line_px: ArrayLike, plane: Plane, camera: Camera) -> Axis3D:
    """Lift a 2D axis line (x1, y1, x2, y2) in pixels onto ``plane``: the 3D axis through both lifted ends.

    Spec section 3.3 with one camera (``camera``) instead of the official 517.97 px one. The direction
    goes from the lifted first endpoint to the lifted second one, anchored at the first.

    Raises:
        ValueError: if an endpoint's ray does not meet the plane in front of the camera.
    """
    ends = np.asarray(line_px, dtype=np.float64).reshape(2, 2)
    pts = lift_pixels_to_plane(ends, plane, camera)
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"axis endpoints {ends.tolist()} do not lift onto the plane {plane} in front of the camera")
    return Axis3D.from_points(pts[0], pts[1])


def lift_translation_to_plane(center_px: ArrayLike, direction_px: ArrayLike, plane: Plane, camera: Camera) -> Axis3D:
    """Lift a translation axis (image direction through the box centre) to a 3D direction in ``plane``.

    The line through ``center_px`` along ``direction_px`` is clipped to the image, its ends are lifted
    onto the plane, and the 3D direction is oriented like the image direction.
    """
    c = np.asarray(center_px, dtype=np.float64).reshape(2)
    dvec = np.asarray(direction_px, dtype=np.float64).reshape(2)
    sin_t, cos_t = -dvec[0], dvec[1]  # normal (cos t, sin t) of a line with direction (-sin t, cos t)
    line = axis_line_in_image(float(sin_t), float(cos_t), 0.0, c, camera.width, camera.height)
    if line is None:
        raise ValueError(f"translation axis through {c.tolist()} misses the image")
    return lift_axis_to_plane(line, plane, camera)
