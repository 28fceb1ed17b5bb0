"""Settings of the tracker (spec section 5.1). Frame: pixels of the video's own frames; time: analysed frames.

``PRESETS["official"]`` is the authors' tracker exactly (spec section 5.1: first-match rule, rotation and
translation tracked apart, no fragment merging); ``TrackerConfig()`` (= ``PRESETS["default"]``) is ours:
argmax matching, kind-agnostic tracks and fragment merging.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["OFFICIAL", "PRESETS", "TrackerConfig"]


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackerConfig:
    """How per-frame detections are chained into tracks.

    Steps and gaps are counted in analysed frames (positions in the detection list): with ``--stride K`` one
    analysed frame is K video frames.

    Attributes:
        iou_min: a detection joins a track only if its box IoU with the track's last box is strictly
            greater than this (spec section 5.1 and the paper: 0.5).
        max_frame_step: largest step, in analysed frames (positions in the detection list), between
            two consecutive detections of a track; a track whose last detection is further back is
            closed. 5 as in spec section 5.1 (``idx - latest_frame > 5`` closes it), i.e. up to 4
            missing frames are bridged.
        min_track_frames: tracks with fewer detections than this are dropped (spec section 5.1: 10); with
            ``merge_fragments`` the test is made after merging, so fragments shorter than this count too.
        matching: ``"best"`` (default): in each frame, pairs (open track, detection) are matched greedily by
            decreasing box IoU, at most one detection per track and frame (the paper's argmax rule).
            ``"official"``: the authors' first-match rule (the first open track in creation order with
            IoU > ``iou_min`` takes the detection; a second detection of the same frame may overwrite it).
        separate_kinds: keep rotation and translation detections in separate tracks (as the official code).
            False (default): a track chains the boxes of one part whatever the detector's per-frame class
            (which flips on real footage), and its ``kind`` is the score-weighted majority of its
            detections' kinds (the sum of scores per kind; a tie goes to rotation). Fragment merging then
            ignores kinds too; with True it only merges tracks of the same kind.
        merge_fragments: after the association, merge tracks that are the same part (see
            :func:`arti3d.track.merge_tracks`): *successive* fragments, the later starting at most
            ``merge_max_gap`` analysed frames after the earlier ends (or overlapping it by at most
            ``merge_max_overlap`` analysed frames), whose boxes at the junction agree (IoU >
            ``merge_iou_min``), and *concurrent duplicates*, tracks that overlap for longer whose boxes
            agree frame by frame (median IoU > ``duplicate_iou_min``). A merged track keeps one detection
            per frame, the higher-scoring one. Off in the official preset.
        merge_max_gap: largest gap, in analysed frames, from the last detection of one fragment to the first
            of the next (a gap of g analysed frames leaves g - 1 without a detection). 30: 1 s at 30 fps
            and stride 1, long enough for the detector dropouts seen on real footage (a hand crossing the
            part, a motion-blurred swing) and short enough that a part is still where it was.
        merge_max_overlap: successive fragments may overlap in time by at most this many analysed frames
            (a flickering detection starts a new track a few frames before the old one dies).
        merge_iou_min: junction test of successive fragments: the box IoU of the earlier fragment's end box
            (the coordinate-wise median of its last ``merge_box_frames`` boxes) with the later one's start
            box (the median of its first ``merge_box_frames``) must be strictly greater than this. 0.3,
            below the association's ``iou_min``: a fragment often ends because the box jumped.
        merge_box_frames: how many boxes at each end of a fragment make its end (start) box; the median
            ignores a single jumpy box.
        duplicate_iou_min: tracks that overlap in time by more than ``merge_max_overlap`` analysed frames are
            the same part when the median box IoU over the frames where both have a detection is strictly
            greater than this (the median boxes over their common time span when they share no frame).
            0.7: above the per-class NMS IoU (0.5) so that two same-class detections kept by NMS are never
            duplicates, and above the 0.5-0.6 of two parts whose boxes overlap (neighbouring doors).
    """

    iou_min: float = 0.5
    max_frame_step: int = 5
    min_track_frames: int = 10
    matching: Literal["best", "official"] = "best"
    separate_kinds: bool = False
    merge_fragments: bool = True
    merge_max_gap: int = 30
    merge_max_overlap: int = 3
    merge_iou_min: float = 0.3
    merge_box_frames: int = 3
    duplicate_iou_min: float = 0.7

    def __post_init__(self) -> None:
        if not 0.0 <= self.iou_min < 1.0:
            raise ValueError(f"TrackerConfig.iou_min must be in [0, 1). Got {self.iou_min}")
        if self.max_frame_step < 1:
            raise ValueError(f"TrackerConfig.max_frame_step must be >= 1 analysed frame. Got {self.max_frame_step}")
        if self.min_track_frames < 1:
            raise ValueError(f"TrackerConfig.min_track_frames must be >= 1. Got {self.min_track_frames}")
        if self.matching not in ("best", "official"):
            raise ValueError(f"TrackerConfig.matching must be 'best' or 'official'. Got {self.matching!r}")
        if self.merge_max_gap < 1:
            raise ValueError(f"TrackerConfig.merge_max_gap must be >= 1 analysed frame. Got {self.merge_max_gap}")
        if self.merge_max_overlap < 0:
            raise ValueError(f"TrackerConfig.merge_max_overlap must be >= 0 analysed frames. "
                             f"Got {self.merge_max_overlap}")
        if self.merge_box_frames < 1:
            raise ValueError(f"TrackerConfig.merge_box_frames must be >= 1. Got {self.merge_box_frames}")
        for name in ("merge_iou_min", "duplicate_iou_min"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"TrackerConfig.{name} must be in [0, 1). Got {value}")


#: The authors' tracker (spec section 5.1): first match, kinds apart, IoU > 0.5, step <= 5, >= 10 frames.
OFFICIAL = TrackerConfig(matching="official", separate_kinds=True, merge_fragments=False)

#: Named tracker settings: ``"default"`` (ours, ``TrackerConfig()``) and ``"official"``.
PRESETS: dict[str, TrackerConfig] = {"default": TrackerConfig(), "official": OFFICIAL}
