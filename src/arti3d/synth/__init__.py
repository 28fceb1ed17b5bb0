"""Synthetic videos of people opening and closing planar parts, with exact 3D ground truth.

Frames: world frame of the scene (x right, y up, z into the room) for building, then the OpenCV camera
frame of each video frame for every record (metres, pixel centres; ``arti3d.conventions``).

Entry points: :func:`generate_clip` (one clip from a seed, used by ``make demo``), :func:`generate_dataset`
(many clips in parallel plus the official ``cached_set_<split>.json`` files), :func:`write_preview`
(a contact sheet), and :func:`simulate_clip` (render in memory, no files).
"""

from arti3d.synth.clip import SimulatedClip, SynthError, simulate_clip
from arti3d.synth.config import CATEGORIES, GENERATOR_VERSION, SynthConfig
from arti3d.synth.preview import write_preview
from arti3d.synth.writer import ClipSummary, clip_seed, generate_clip, generate_dataset

__all__ = [
    "CATEGORIES",
    "GENERATOR_VERSION",
    "ClipSummary",
    "SimulatedClip",
    "SynthConfig",
    "SynthError",
    "clip_seed",
    "generate_clip",
    "generate_dataset",
    "simulate_clip",
    "write_preview",
]
