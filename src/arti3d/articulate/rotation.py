"""Rotation model: the segment turned by alpha about its hinge. Frame: camera, metres; angles in radians.

X(alpha) = R(alpha) (X - p) + p with R the right-hand-rule rotation about the hinge direction
(``arti3d.geometry.motion``); alpha = 0 is the reference state. Unlike the official code (spec 5.2 1d,
which rotates by -alpha) the sign follows the stored axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.hypotheses import Hypothesis
from arti3d.geometry.motion import rotate_points

__all__ = ["rotated_outlines", "rotation_search_plan"]


def rotated_outlines(hyp: Hypothesis, angles_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """The hypothesis' 3D outline (V, 3) turned by each of N angles (N,): (N, V, 3) metres."""
    return rotate_points(hyp.outline_m, hyp.axis.p, hyp.axis.d, np.asarray(angles_rad, dtype=np.float64))


def rotation_search_plan(config: ArticulationConfig) -> tuple[NDArray[np.float64], tuple[float, ...]]:
    """(grid, refinement steps) in radians."""
    return config.rotation_grid_rad, config.rotation_refine_steps_rad
