"""Merging of track fragments that are one part (issue 12, item 5). Frame: pixels; time: analysed frames.

The greedy association (``associate.py``) breaks one part into several tracks when the detector drops out
for longer than ``max_frame_step``, when its box jumps (IoU <= ``iou_min`` with the previous one), or, with
``separate_kinds``, when its class flips; and it starts a second, concurrent track when the detector reports
the same part twice in a frame (a rotation and a translation box, which per-class NMS keeps both). Two
tracks are merged when, and only when, they are

* **successive**: the later starts at most ``merge_max_gap`` analysed frames after the earlier ends (or
  overlaps it by at most ``merge_max_overlap``), ends after it, and the earlier's end box (median of its
  last ``merge_box_frames`` boxes) has IoU > ``merge_iou_min`` with the later's start box; or
* **concurrent duplicates**: they overlap in time for longer (or one lies inside the other's span) and the
  median IoU of their boxes over the frames where both have one is > ``duplicate_iou_min`` (without such
  frames: the IoU of their median boxes over the common span).

Pairs are merged best first (highest IoU; ties by creation order), and the tests are rerun on the merged
track, so chains of fragments become one track. A merged track keeps one detection per frame, the one
with the higher score (on equal scores the earlier-created track's). Tracks of different kinds are merged
only when ``separate_kinds`` is False. Nothing else is merged: two parts side by side never share a box,
and a part that appears elsewhere after another leaves fails the junction test.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.errors import InputError
from arti3d.geometry.boxes import box_area
from arti3d.results import MOTION_TYPES, FrameDetection, MotionType, Track
from arti3d.track.config import TrackerConfig

__all__ = ["majority_kind", "merge_tracks"]


@dataclass(frozen=True, slots=True)
class _Fragment:
    """A track in analysed-frame positions, with its detections' boxes, scores and kinds."""

    order: int  # creation order of its earliest track (the merged track's rank)
    positions: NDArray[np.int64]  # (N,) strictly increasing
    indices: NDArray[np.int64]  # (N,) detection index in each frame
    boxes: NDArray[np.float64]  # (N, 4) xyxy px
    scores: NDArray[np.float64]  # (N,)
    kinds: tuple[MotionType, ...]
    group: str

    @property
    def start(self) -> int:
        return int(self.positions[0])

    @property
    def end(self) -> int:
        return int(self.positions[-1])


def majority_kind(kinds: Sequence[MotionType], scores: Sequence[float]) -> MotionType:
    """The score-weighted majority of ``kinds`` (the kind with the largest sum of scores; ties: rotation).

    >>> majority_kind(["rotation", "translation", "translation"], [0.9, 0.4, 0.4])
    'rotation'
    """
    if len(kinds) != len(scores) or not kinds:
        raise ValueError(f"majority_kind: expected as many scores as kinds, at least one. "
                         f"Got {len(kinds)} kinds and {len(scores)} scores")
    totals = {k: 0.0 for k in MOTION_TYPES}
    for k, s in zip(kinds, scores, strict=True):
        totals[k] += float(s)
    return max(MOTION_TYPES, key=lambda k: totals[k])  # max keeps the first of equal totals


def _fragment(order: int, track: Track, positions: dict[int, int], detections: Sequence[Sequence[FrameDetection]],
              config: TrackerConfig) -> _Fragment:
    pos = np.array([positions[f] for f in track.frames], dtype=np.int64)
    dets = [detections[p][j] for p, j in zip(pos, track.detection_indices, strict=True)]
    return _Fragment(order=order, positions=pos, indices=np.array(track.detection_indices, dtype=np.int64),
                     boxes=np.array([d.box_xyxy_px for d in dets], dtype=np.float64).reshape(-1, 4),
                     scores=np.array([d.score for d in dets], dtype=np.float64),
                     kinds=tuple(d.kind for d in dets), group=track.kind if config.separate_kinds else "any")


def _paired_iou(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """IoU (K,) of the boxes a[k] and b[k] (each (K, 4) xyxy px); 0 where the union is empty."""
    w = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0, None)
    h = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0, None)
    inter = w * h
    union = box_area(a) + box_area(b) - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def _boxes_near(frag: _Fragment, lo: int, hi: int, count: int) -> NDArray[np.float64]:
    """Boxes of ``frag`` at positions in [lo, hi]; none there: its ``count`` boxes nearest to that span."""
    inside = (frag.positions >= lo) & (frag.positions <= hi)
    if inside.any():
        return frag.boxes[inside]
    dist = np.maximum(lo - frag.positions, frag.positions - hi)
    return frag.boxes[np.argsort(dist, kind="stable")[:count]]


def _duplicate_iou(first: _Fragment, second: _Fragment, count: int) -> float:
    """Median IoU over the frames both have, else IoU of their median boxes over the common span."""
    _, ia, ib = np.intersect1d(first.positions, second.positions, assume_unique=True, return_indices=True)
    if ia.size:
        return float(np.median(_paired_iou(first.boxes[ia], second.boxes[ib])))
    lo, hi = second.start, min(first.end, second.end)
    return float(_paired_iou(np.median(_boxes_near(first, lo, hi, count), axis=0)[None],
                             np.median(_boxes_near(second, lo, hi, count), axis=0)[None])[0])


def _join(a: _Fragment, b: _Fragment) -> _Fragment:
    """One fragment from two: every position of either, the higher-scoring detection where both have one."""
    first, second = (a, b) if a.order < b.order else (b, a)
    positions = np.concatenate([first.positions, second.positions])
    scores = np.concatenate([first.scores, second.scores])
    # sort by position, then by decreasing score, then first before second; keep the first row per position
    rank = np.arange(positions.size)
    order = np.lexsort((rank, -scores, positions))
    keep = order[np.concatenate([[True], np.diff(positions[order]) > 0])]
    kinds = first.kinds + second.kinds
    return _Fragment(order=first.order, positions=positions[keep],
                     indices=np.concatenate([first.indices, second.indices])[keep],
                     boxes=np.concatenate([first.boxes, second.boxes])[keep], scores=scores[keep],
                     kinds=tuple(kinds[i] for i in keep), group=first.group)


class _Pool:
    """Live fragments in slots, with their spans and end boxes as arrays so that one fragment's tests against
    all others are a few vector operations (a video can have hundreds of one-detection fragments)."""

    def __init__(self, fragments: Sequence[_Fragment], config: TrackerConfig) -> None:
        cap = 2 * len(fragments)
        self.config = config
        self.frags: list[_Fragment | None] = []
        self.alive = np.zeros(cap, dtype=bool)
        self.start = np.zeros(cap, dtype=np.int64)
        self.end = np.zeros(cap, dtype=np.int64)
        self.order = np.zeros(cap, dtype=np.int64)
        self.group = np.zeros(cap, dtype=np.int64)
        self.head = np.zeros((cap, 4), dtype=np.float64)  # start boxes
        self.tail = np.zeros((cap, 4), dtype=np.float64)  # end boxes
        self.hull = np.zeros((cap, 4), dtype=np.float64)  # box around all its boxes
        self._groups: dict[str, int] = {}
        for frag in fragments:
            self.add(frag)

    def add(self, frag: _Fragment) -> int:
        s = len(self.frags)
        k = self.config.merge_box_frames
        self.frags.append(frag)
        self.alive[s] = True
        self.start[s], self.end[s], self.order[s] = frag.start, frag.end, frag.order
        self.group[s] = self._groups.setdefault(frag.group, len(self._groups))
        self.head[s] = np.median(frag.boxes[:k], axis=0)
        self.tail[s] = np.median(frag.boxes[-k:], axis=0)
        self.hull[s] = (*frag.boxes[:, :2].min(axis=0), *frag.boxes[:, 2:].max(axis=0))
        return s

    def pop(self, s: int) -> _Fragment:
        frag = self.frags[s]
        assert frag is not None
        self.frags[s] = None
        self.alive[s] = False
        return frag

    def affinities(self, s: int, others: NDArray[np.int64]) -> list[tuple[float, int]]:
        """(IoU, slot) of each fragment of ``others`` that is one part with fragment ``s`` (module docstring)."""
        cfg = self.config
        o = others[self.alive[others] & (self.group[others] == self.group[s])]
        s_first = (self.start[s] < self.start[o]) | ((self.start[s] == self.start[o]) & (self.order[s] < self.order[o]))
        first_end = np.where(s_first, self.end[s], self.end[o])
        second_start = np.where(s_first, self.start[o], self.start[s])
        second_end = np.where(s_first, self.end[o], self.end[s])
        near = second_start - first_end <= cfg.merge_max_gap
        overlap = np.minimum(first_end, second_end) - second_start + 1  # analysed frames in both spans
        successive = (second_end > first_end) & (overlap <= cfg.merge_max_overlap)
        junction = np.where(s_first, _paired_iou(np.broadcast_to(self.tail[s], (o.size, 4)), self.head[o]),
                            _paired_iou(self.tail[o], np.broadcast_to(self.head[s], (o.size, 4))))
        joined = near & successive & (junction > cfg.merge_iou_min)
        out = [(float(v), int(t)) for v, t in zip(junction[joined], o[joined], strict=True)]
        # duplicates need boxes that intersect somewhere, so their hulls must intersect (a cheap first test)
        hull = self.hull[o]
        touch = ((np.minimum(hull[:, 2], self.hull[s, 2]) > np.maximum(hull[:, 0], self.hull[s, 0]))
                 & (np.minimum(hull[:, 3], self.hull[s, 3]) > np.maximum(hull[:, 1], self.hull[s, 1])))
        a = self.frags[s]
        assert a is not None
        dup = near & ~successive & touch
        for t, first_is_s in zip(o[dup], s_first[dup], strict=True):
            b = self.frags[int(t)]
            assert b is not None
            first, second = (a, b) if first_is_s else (b, a)
            iou = _duplicate_iou(first, second, cfg.merge_box_frames)
            if iou > cfg.duplicate_iou_min:
                out.append((iou, int(t)))
        return out


def _merge_fragments(fragments: list[_Fragment], config: TrackerConfig) -> list[_Fragment]:
    """Merge best pair first (highest IoU, then earliest creation), retesting the merged fragment each time."""
    pool = _Pool(fragments, config)
    heap: list[tuple[float, int, int, int, int]] = []

    def push(s: int, others: NDArray[np.int64]) -> None:
        for iou, t in pool.affinities(s, others):
            lo, hi = sorted((int(pool.order[s]), int(pool.order[t])))
            heapq.heappush(heap, (-iou, lo, hi, s, t))

    for s in range(len(fragments)):
        push(s, np.arange(s + 1, len(fragments)))
    while heap:
        _, _, _, s, t = heapq.heappop(heap)
        if not (pool.alive[s] and pool.alive[t]):
            continue
        merged = pool.add(_join(pool.pop(s), pool.pop(t)))
        push(merged, np.flatnonzero(pool.alive[:merged]))
    return sorted((f for f in pool.frags if f is not None), key=lambda f: f.order)


def merge_tracks(tracks: Sequence[Track], detections: Sequence[Sequence[FrameDetection]],
                 config: TrackerConfig | None = None) -> list[Track]:
    """Merge the tracks that are fragments or duplicates of one part (module docstring).

    Args:
        tracks: tracks over ``detections``, in creation order (e.g. the association's, before the
            ``min_track_frames`` test).
        detections: one sequence of detections per analysed frame; gaps are counted in these positions.
        config: ``merge_*``, ``duplicate_iou_min`` and ``separate_kinds`` are used (``merge_fragments`` is
            not: this function always merges); defaults to :class:`TrackerConfig()`.

    Returns:
        The merged tracks, numbered 0, 1, ... in the order of their earliest input track. A track's kind is
        :func:`majority_kind` of its detections. No length test is made here.

    Raises:
        InputError: a track names a frame index that no analysed frame has, or a detection index past the
            end of its frame's list.
    """
    cfg = config or TrackerConfig()
    positions: dict[int, int] = {}
    for p, frame in enumerate(detections):
        for d in frame:
            positions[int(d.frame_index)] = p
    fragments = []
    for order, track in enumerate(tracks):
        for f, j in zip(track.frames, track.detection_indices, strict=True):
            if f not in positions:
                raise InputError(f"track {track.track_id}: frame {f} has no detections")
            if not 0 <= j < len(detections[positions[f]]):
                raise InputError(f"track {track.track_id}: frame {f} has {len(detections[positions[f]])} "
                                 f"detections. Got detection index {j}")
        fragments.append(_fragment(order, track, positions, detections, cfg))
    frame_of = {p: f for f, p in positions.items()}
    return [Track(track_id=n, kind=majority_kind(frag.kinds, frag.scores.tolist()),
                  frames=tuple(frame_of[int(p)] for p in frag.positions),
                  detection_indices=tuple(int(j) for j in frag.indices))
            for n, frag in enumerate(_merge_fragments(fragments, cfg))]
