"""Hinges beyond a part whose plane is not seen, each on that plane turned about it. Frame: camera, metres.

A motion region (``arti3d.articulate.motion_tracks``) has no detected plane: it borrows an overlapping
detection's, or one facing the camera at a default depth. Where it is the fast-moving share of a door (its free
edge; the detector lost the door), its flow runs alike across the view, and on the borrowed plane only a slide
explains that: a turn about a hinge in a plane facing the camera moves the pixels in depth. The door's hinge lies
beyond the region, and its plane is turned about that hinge, tens of degrees from facing the camera.
:func:`hinges_beyond` lays out those hinges (each direction given, offsets along the plane across it, both sides
of the region, and turns of the plane about each), for one least-squares sweep to score them all
(``flow_fit.best_hinge``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.motion import rotation_matrices
from arti3d.geometry.plane import Plane

#: a turned plane the part's outline rays meet within this angle is edge-on: its lift is ill-conditioned
EDGE_ON_DEG = 10.0


def hinges_beyond(plane: Plane, centroid_m: NDArray[np.float64], radius_m: float, direction: NDArray[np.float64],
                  reach: float, steps: int, tilts_rad: Sequence[float], rays: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(points, directions, normals, tilts): every hinge of the unit ``direction`` (in ``plane``) through
    ``centroid_m + s * (n x d)`` for ``steps`` offsets s from ``-reach`` to ``+reach`` times ``radius_m``, with the
    plane turned about it by each of ``tilts_rad`` (0: the plane itself), as (C, 3), (C, 3), (C, 3) and (C,)
    arrays. Only the hinges whose turned plane every ray of ``rays`` (K, 3; the part's outline) meets in front of
    the camera at more than ``EDGE_ON_DEG`` are kept."""
    n = np.asarray(plane.n, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    unit_rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    offsets = np.linspace(-reach, reach, steps) * radius_m
    p = np.asarray(centroid_m, dtype=np.float64)[None] + offsets[:, None] * np.cross(n, d)[None]  # (S, 3)
    points, normals, tilts = [], [], []
    for tilt, normal in zip(tilts_rad, rotation_matrices(d, list(tilts_rad)) @ n, strict=True):
        cos = unit_rays @ normal  # (K,)
        if float(np.min(np.abs(cos))) < math.sin(math.radians(EDGE_ON_DEG)) or np.ptp(np.sign(cos)) > 0:
            continue  # edge-on, or the outline straddles the plane's horizon
        facing = normal * float(np.sign(cos[0]))  # oriented so that n' . x = offset > 0 ahead of the camera
        ahead = p @ facing > 1e-3  # the hinge's turned plane lies in front of the camera
        points.append(p[ahead])
        normals.append(np.broadcast_to(facing, (int(np.count_nonzero(ahead)), 3)))
        tilts.append(np.full(int(np.count_nonzero(ahead)), float(tilt)))
    if not points:
        empty = np.zeros((0, 3))
        return empty, empty, empty, np.zeros(0)
    stacked = np.concatenate(points)
    return stacked, np.broadcast_to(d, stacked.shape).copy(), np.concatenate(normals), np.concatenate(tilts)
