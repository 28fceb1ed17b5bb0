"""Tracking stage: per-frame detections -> tracks (spec section 5.1). Frame: pixels; time: analysed frames."""

from arti3d.track.associate import build_tracks, detection_frame_indices
from arti3d.track.config import OFFICIAL, PRESETS, TrackerConfig
from arti3d.track.merge import majority_kind, merge_tracks

__all__ = ["OFFICIAL", "PRESETS", "TrackerConfig", "build_tracks", "detection_frame_indices", "majority_kind",
           "merge_tracks"]
