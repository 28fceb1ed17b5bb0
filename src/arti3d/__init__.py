"""arti3d: 3D articulation of planar parts in ordinary videos.

The public API grows with the pipeline; today it holds the geometry core and the result records.
Conventions (frames, units, pixels): :mod:`arti3d.conventions`.
"""

from arti3d.errors import Arti3dError
from arti3d.geometry.camera import Camera
from arti3d.results import Articulation, FrameDetection, Track, VideoResult

__version__ = "0.1.0"

__all__ = ["Arti3dError", "Articulation", "Camera", "FrameDetection", "Track", "VideoResult", "__version__"]
