"""Settings of the tracker (spec section 5.1). Frame: pixels of the video's own frames; time: analysed frames."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["TrackerConfig"]


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackerConfig:
    """How per-frame detections are chained into tracks.

    Attributes:
        iou_min: a detection joins a track only if its box IoU with the track's last box is strictly
            greater than this (spec section 5.1 and the paper: 0.5).
        max_frame_step: largest step, in analysed frames (positions in the detection list), between
            two consecutive detections of a track; a track whose last detection is further back is
            closed. 5 as in spec section 5.1 (``idx - latest_frame > 5`` closes it), i.e. up to 4
            missing frames are bridged.
        min_track_frames: tracks with fewer detections than this are dropped (spec section 5.1: 10).
        matching: ``"best"`` (default): in each frame, pairs (open track, detection) are matched greedily by
            decreasing box IoU, at most one detection per track and frame (the paper's argmax rule).
            ``"official"``: the authors' first-match rule (the first open track in creation order with
            IoU > ``iou_min`` takes the detection; a second detection of the same frame may overwrite it).
        separate_kinds: keep rotation and translation detections in separate tracks (as the official code).
    """

    iou_min: float = 0.5
    max_frame_step: int = 5
    min_track_frames: int = 10
    matching: Literal["best", "official"] = "best"
    separate_kinds: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.iou_min < 1.0:
            raise ValueError(f"TrackerConfig.iou_min must be in [0, 1). Got {self.iou_min}")
        if self.max_frame_step < 1:
            raise ValueError(f"TrackerConfig.max_frame_step must be >= 1 analysed frame. Got {self.max_frame_step}")
        if self.min_track_frames < 1:
            raise ValueError(f"TrackerConfig.min_track_frames must be >= 1. Got {self.min_track_frames}")
        if self.matching not in ("best", "official"):
            raise ValueError(f"TrackerConfig.matching must be 'best' or 'official'. Got {self.matching!r}")
