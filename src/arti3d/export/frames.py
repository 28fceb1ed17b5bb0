"""The exporters' calling convention, shared by every writer. Frame: the video's own pixels, RGB uint8.

A :data:`FrameProvider` returns the RGB frame (H, W, 3) uint8 at POSITION ``i`` of
``VideoResult.video.frame_indices`` (not the frame index itself), at the video's own size. A :data:`Writer`
writes one output format into a folder and returns the paths it wrote (``[]`` when it skipped, with a
logged reason).

:func:`export_times_s` is the one clock of the time-based exports (overlay video, glTF animation, URDF
speed limits, viewer): the real timestamps relative to the first analysed frame.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from arti3d.results import VideoInfo, VideoResult

__all__ = ["STILLS_FPS", "FrameProvider", "Writer", "export_times_s"]

_LOG = logging.getLogger(__name__)

FrameProvider = Callable[[int], NDArray[np.uint8]]
Writer = Callable[[VideoResult, Path, FrameProvider], list[Path]]

#: Display rate for frames without usable timestamps (e.g. a folder of images), frames per second.
STILLS_FPS = 5.0


def export_times_s(video: VideoInfo) -> NDArray[np.float64]:
    """(N,) seconds of each analysed frame: ``timestamps_s - timestamps_s[0]``.

    When the timestamps do not strictly increase (stills, or a broken container), the frames are spaced
    evenly instead, at ``video.fps`` when known and :data:`STILLS_FPS` otherwise (logged), so that the
    exports stay playable.
    """
    ts = np.asarray(video.timestamps_s, dtype=np.float64)
    if ts.size == 0:
        return ts
    if ts.size == 1 or bool(np.all(np.diff(ts) > 0)):
        return ts - ts[0]
    fps = video.fps if video.fps > 0 else STILLS_FPS
    _LOG.info("%s: timestamps do not increase; exports space the frames at %.3g fps", video.source, fps)
    return np.arange(ts.size, dtype=np.float64) / fps
