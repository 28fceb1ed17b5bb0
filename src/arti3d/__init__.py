"""arti3d: 3D articulation of planar parts in ordinary videos.

Public API: :func:`analyze` (the main job), :class:`VideoResult` and its records, :class:`Detector`,
:class:`Camera`. Conventions (frames, units, pixels): :mod:`arti3d.conventions`.

``analyze`` and ``Detector`` pull in torch; they are imported on first use so that ``import arti3d``
stays light for code that only reads results.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from arti3d.errors import Arti3dError
from arti3d.geometry.camera import Camera
from arti3d.results import Articulation, FrameDetection, Track, VideoResult

if TYPE_CHECKING:
    from arti3d.detect import Detector
    from arti3d.pipeline import RunConfig, analyze

__version__ = "0.1.0"

__all__ = ["Arti3dError", "Articulation", "Camera", "Detector", "FrameDetection", "RunConfig", "Track",
           "VideoResult", "__version__", "analyze"]


def __dir__() -> list[str]:
    """The public API only (``dir(arti3d)`` lists no ``Any``, ``TYPE_CHECKING`` or ``annotations``)."""
    return sorted(__all__)


def __getattr__(name: str) -> Any:
    if name in ("analyze", "RunConfig"):
        from arti3d import pipeline

        return getattr(pipeline, name)
    if name == "Detector":
        from arti3d.detect import Detector

        return Detector
    raise AttributeError(f"module 'arti3d' has no attribute {name!r}")
