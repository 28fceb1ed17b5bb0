"""Temporal optimisation: tracks -> one 3D articulation each (paper 4.2, spec 5). Frame: camera, metres.

Public API: :func:`articulate_video`, :class:`ArticulationOutput`, :class:`ArticulationConfig`;
``optimize`` is a deprecated shortcut for ``articulate_video(...).articulations``.
"""

from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.video import ArticulationOutput, articulate_video, optimize

__all__ = ["ArticulationConfig", "ArticulationOutput", "articulate_video", "optimize"]
