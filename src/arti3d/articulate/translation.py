"""Translation model: the segment slid by s along its motion direction. Frame: camera, metres.

X(s) = X + s d with d the hypothesis' unit direction; s = 0 is the reference state. The direction is
either inside the part's plane (sliding parts, the official choice) or along its normal (drawers), see
:mod:`arti3d.articulate.hypotheses`: both get the same 3D reprojection fit as rotations.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.hypotheses import Hypothesis
from arti3d.geometry.motion import translate_points

__all__ = ["translated_outlines", "translation_search_plan"]


def translated_outlines(hyp: Hypothesis, displacements_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """The hypothesis' 3D outline (V, 3) moved by each of N displacements (N,) metres: (N, V, 3)."""
    return translate_points(hyp.outline_m, hyp.axis.d, np.asarray(displacements_m, dtype=np.float64))


def translation_search_plan(config: ArticulationConfig) -> tuple[NDArray[np.float64], tuple[float, ...]]:
    """(grid, refinement steps) in metres."""
    return config.translation_grid_m, tuple(config.translation_refine_steps_m)
