"""The exporters' calling convention (contract 6). Frame: the video's own pixels, RGB uint8.

A :data:`FrameProvider` returns the RGB frame (H, W, 3) uint8 at POSITION ``i`` of
``VideoResult.video.frame_indices`` (not the frame index itself), at the video's own size. A :data:`Writer`
writes one output format into a folder and returns the paths it wrote (``[]`` when it skipped, with a
logged reason).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from arti3d.results import VideoResult

__all__ = ["FrameProvider", "Writer"]

FrameProvider = Callable[[int], NDArray[np.uint8]]
Writer = Callable[[VideoResult, Path, FrameProvider], list[Path]]
