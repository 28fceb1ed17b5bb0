"""Greedy association of per-frame detections into tracks (spec section 5.1). Frame: pixels; time: positions.

Detections come as one list per analysed frame; "frame" below means a *position* in that
sequence, so gaps and steps are counted in analysed frames. The returned :class:`arti3d.results.Track`
records hold the detections' own ``frame_index`` values.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from arti3d.errors import InputError
from arti3d.geometry.boxes import box_iou
from arti3d.results import FrameDetection, Track
from arti3d.track.config import TrackerConfig
from arti3d.track.merge import majority_kind, merge_tracks

__all__ = ["build_tracks", "detection_frame_indices"]


@dataclass(slots=True)
class _OpenTrack:
    group: str
    last_box: tuple[float, float, float, float]
    last_position: int
    members: dict[int, int] = field(default_factory=dict)  # position -> detection index


def detection_frame_indices(detections: Sequence[Sequence[FrameDetection]]) -> list[int | None]:
    """The frame index of each analysed frame, read from its detections (None for a frame without any).

    Raises:
        InputError: if the detections of one frame disagree on ``frame_index`` or the indices of
            successive frames do not increase.
    """
    out: list[int | None] = []
    last = -1
    for pos, frame in enumerate(detections):
        idx = {int(d.frame_index) for d in frame}
        if len(idx) > 1:
            raise InputError(f"detections[{pos}]: detections of one frame have different frame_index {sorted(idx)}")
        if not idx:
            out.append(None)
            continue
        value = idx.pop()
        if value <= last:
            raise InputError(f"detections[{pos}]: frame_index {value} does not increase (previous {last})")
        last = value
        out.append(value)
    return out


def _group(det: FrameDetection, config: TrackerConfig) -> str:
    return det.kind if config.separate_kinds else "any"


def _match_best(open_tracks: list[_OpenTrack], frame: Sequence[FrameDetection], pos: int,
                config: TrackerConfig) -> list[int | None]:
    """For each detection, the open track it joins (None: starts a new one); greedy by decreasing IoU."""
    assigned: list[int | None] = [None] * len(frame)
    live = [i for i, t in enumerate(open_tracks) if pos - t.last_position <= config.max_frame_step]
    if not live or not frame:
        return assigned
    iou = box_iou(np.array([d.box_xyxy_px for d in frame]), np.array([open_tracks[i].last_box for i in live]))
    for j, det in enumerate(frame):
        for k, i in enumerate(live):
            if open_tracks[i].group != _group(det, config):
                iou[j, k] = -1.0
    used_tracks: set[int] = set()
    for flat in np.argsort(-iou, axis=None, kind="stable"):
        j, k = divmod(int(flat), len(live))
        if iou[j, k] <= config.iou_min:
            break
        if assigned[j] is None and k not in used_tracks:
            assigned[j] = live[k]
            used_tracks.add(k)
    return assigned


def _match_official(open_tracks: list[_OpenTrack], det: FrameDetection, pos: int, config: TrackerConfig) -> int | None:
    for i, t in enumerate(open_tracks):
        if t.group != _group(det, config) or pos - t.last_position > config.max_frame_step:
            continue
        if box_iou(det.box_xyxy_px, t.last_box)[0, 0] > config.iou_min:
            return i
    return None


def _add(track: _OpenTrack, det: FrameDetection, pos: int, j: int) -> None:
    track.last_box = det.box_xyxy_px
    track.last_position = pos
    track.members[pos] = j  # official quirk: a second detection of the same frame overwrites the first


def _associate(detections: Sequence[Sequence[FrameDetection]], cfg: TrackerConfig) -> list[_OpenTrack]:
    open_tracks: list[_OpenTrack] = []
    for pos, frame in enumerate(detections):
        if cfg.matching == "best":
            targets = _match_best(open_tracks, frame, pos, cfg)
            for j, (det, target) in enumerate(zip(frame, targets, strict=True)):
                if target is None:
                    open_tracks.append(_OpenTrack(_group(det, cfg), det.box_xyxy_px, pos))
                    target = len(open_tracks) - 1
                _add(open_tracks[target], det, pos, j)
        else:
            for j, det in enumerate(frame):
                target = _match_official(open_tracks, det, pos, cfg)
                if target is None:
                    open_tracks.append(_OpenTrack(_group(det, cfg), det.box_xyxy_px, pos))
                    target = len(open_tracks) - 1
                _add(open_tracks[target], det, pos, j)
    return open_tracks


def build_tracks(detections: Sequence[Sequence[FrameDetection]], config: TrackerConfig | None = None) -> list[Track]:
    """Chain detections into tracks by box IoU (spec section 5.1, paper section 4.2 "Tracking").

    With ``config.merge_fragments`` the tracks of the association are then merged where they are fragments
    or duplicates of one part (:func:`arti3d.track.merge_tracks`), before the length test.

    Args:
        detections: one sequence of detections per analysed frame.
        config: thresholds and matching rule; defaults to :class:`TrackerConfig()`.

    Returns:
        Tracks with at least ``config.min_track_frames`` detections, numbered 0, 1, ... in order of
        creation (of a merged track's earliest fragment). A track's kind is the score-weighted majority
        of its detections' kinds (:func:`arti3d.track.majority_kind`; with ``separate_kinds`` they share one).
    """
    cfg = config or TrackerConfig()
    frame_indices = detection_frame_indices(detections)
    raw: list[Track] = []
    for t in _associate(detections, cfg):
        positions = sorted(t.members)
        dets = [detections[p][t.members[p]] for p in positions]
        raw.append(Track(track_id=len(raw), kind=majority_kind([d.kind for d in dets], [d.score for d in dets]),
                         frames=tuple(int(frame_indices[p]) for p in positions),  # type: ignore[arg-type]
                         detection_indices=tuple(t.members[p] for p in positions)))
    if cfg.merge_fragments:
        raw = merge_tracks(raw, detections, cfg)
    kept = [t for t in raw if len(t.frames) >= cfg.min_track_frames]
    return [dataclasses.replace(t, track_id=n) for n, t in enumerate(kept)]
