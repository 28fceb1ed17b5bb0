"""Tracking stage: per-frame detections -> tracks (spec section 5.1). Frame: pixels; time: analysed frames."""

from arti3d.track.associate import build_tracks, detection_frame_indices
from arti3d.track.config import TrackerConfig

__all__ = ["TrackerConfig", "build_tracks", "detection_frame_indices"]
