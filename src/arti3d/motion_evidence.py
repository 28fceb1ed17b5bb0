"""Motion evidence and the video-level score: does a detected part move, and does an articulation explain it?

Pixels: the working frames' own (boxes xyxy, masks HxW, ``arti3d.conventions``); the flow is read at its own
analysis size (``arti3d.flow``). Rates are in part sizes per second (1/s).

**Motion evidence** of a detection at analysed frame ``i`` comes from the optical flow stage
(:class:`arti3d.flow.VideoFlow`, one computation per pair, shared with the articulation fit): the pair is
``(i, partner(i))``, or at the end of the video ``(i, k)`` with ``k`` the analysed frame about ``gap_s``
earlier. On the camera-compensated flow magnitude ``|r|`` of that pair (the homography of the background
removed), the evidence is::

    rate = max(0, median |r| over the part's pixels - median |r| over the background) / (size * dt)

with the part's pixels its mask inside its box (the box where there is no mask), people left out; the
background every pixel outside the detected boxes (grown by 10 %) and people; ``size`` the box diagonal, at
least ``min_size_fraction`` of the frame's longer side; ``dt`` the pair's time apart. A door turning at
``w`` rad/s gives roughly ``w / 2`` to ``w / 3``; a static part about 0. It is unknown (None) for a video of
one frame, or a part of fewer than ``min_part_px`` visible analysis pixels. The motion level is
``m = clip((rate - static_rate_per_s) / (moving_rate_per_s - static_rate_per_s), 0, 1)``.

**Video score** of a detection with detector score ``s`` (:func:`video_scores`)::

    video_score = sigmoid(logit(s) + up_logit * E * W * m - static_logit * (1 - m) - unexplained_logit * (1 - E))

* ``E`` = 1 when the detection belongs to a track that an accepted articulation explains, else 0;
* ``W`` = 1 when the frame lies inside that articulation's ``moving_frames``, else 0;
* ``m`` the motion level above; where it is unknown the two motion terms are left out.

So a detection explained by an articulation that moves at that frame goes up, a static one goes down, an
unexplained one goes down (both, when static and unexplained); the score itself (``FrameDetection.score``,
the paper protocol's) is never changed. ``s`` is clipped to [1e-6, 1 - 1e-6] before the logit.

``rescore_by_motion``, ``rescore_frame``, ``motion_factor`` and ``neighbour_positions`` are deprecated (kept
one release): they multiply the score itself, now with this flow evidence. ``residual_map`` and
``box_evidence`` (grey-level residuals of an ORB homography) are gone: see ``arti3d.flow.PairFlow``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from arti3d.flow import FlowConfig, PairFlow, VideoFlow
from arti3d.geometry.masks import rle_to_mask
from arti3d.results import Articulation, FrameDetection, Track

__all__ = ["MotionEvidenceConfig", "VideoScoreConfig", "detection_motion", "flow_pair", "frame_motion",
           "motion_factor", "motion_level", "neighbour_positions", "rescore_by_motion", "rescore_frame",
           "video_score", "video_scores", "with_video_scores"]

#: Old names that are no longer there, with what replaced them.
REMOVED_NAMES = {"residual_map": "arti3d.flow.PairFlow.residual_magnitude",
                 "box_evidence": "arti3d.motion_evidence.frame_motion"}

_EPS = 1e-6


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionEvidenceConfig:
    """How a detected part's motion is measured on the optical flow (module docstring).

    Attributes:
        static_rate_per_s: evidence (part sizes per second) at or below which the part counts as static.
        moving_rate_per_s: evidence at or above which it counts as clearly moving. Both were read off generated
            clips (seed 90210: static frames below 0.03, moving frames of a door or drawer 0.1 to 0.4).
        min_size_fraction: a part smaller than this fraction of the frame's longer side is measured as if it
            were this big, so that a pixel of flow noise does not make a small part move.
        min_part_px: fewest visible analysis pixels of a part for its motion to be measured.
        background_margin: detected boxes are grown by this fraction of their size before the background is
            taken outside them.
    """

    static_rate_per_s: float = 0.03
    moving_rate_per_s: float = 0.15
    min_size_fraction: float = 0.1
    min_part_px: int = 20
    background_margin: float = 0.1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.static_rate_per_s) and math.isfinite(self.moving_rate_per_s)
                and 0.0 <= self.static_rate_per_s < self.moving_rate_per_s):
            raise ValueError("MotionEvidenceConfig needs 0 <= static_rate_per_s < moving_rate_per_s. Got "
                             f"{self.static_rate_per_s}, {self.moving_rate_per_s}")
        if not 0.0 <= self.min_size_fraction <= 1.0:
            raise ValueError(f"MotionEvidenceConfig.min_size_fraction must be in [0, 1]. Got {self.min_size_fraction}")
        if self.min_part_px < 1:
            raise ValueError(f"MotionEvidenceConfig.min_part_px must be >= 1. Got {self.min_part_px}")
        if not 0.0 <= self.background_margin <= 1.0:
            raise ValueError(f"MotionEvidenceConfig.background_margin must be in [0, 1]. Got "
                             f"{self.background_margin}")


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoScoreConfig:
    """Settings of the video-level score (the formula is in the module docstring). Logits are natural log-odds.

    Attributes:
        motion: how motion is measured.
        up_logit: added for a detection explained by an articulation and moving at that frame (2: 0.5 -> 0.88).
        static_logit: subtracted for a static detection (2: 0.5 -> 0.12).
        unexplained_logit: subtracted for a detection no accepted articulation explains (1: 0.5 -> 0.27).
    """

    motion: MotionEvidenceConfig = field(default_factory=MotionEvidenceConfig)
    up_logit: float = 2.0
    static_logit: float = 2.0
    unexplained_logit: float = 1.0

    def __post_init__(self) -> None:
        for name in ("up_logit", "static_logit", "unexplained_logit"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"VideoScoreConfig.{name} must be a finite number >= 0. Got {value}")


class FlowSource(Protocol):
    """What the motion evidence reads from the flow stage (:class:`arti3d.flow.VideoFlow`)."""

    config: FlowConfig

    @property
    def times_s(self) -> NDArray[np.float64]: ...

    def __len__(self) -> int: ...

    def partner(self, i: int) -> int | None: ...

    def motion_partner(self, i: int, gap_s: float | None = None) -> int | None: ...

    def pair(self, i: int, j: int) -> PairFlow: ...


# --------------------------------------------------------------------------------------------- evidence
def flow_pair(flow: FlowSource, i: int) -> int | None:
    """The analysed frame whose flow with ``i`` measures its motion (:meth:`arti3d.flow.VideoFlow.motion_partner`):
    ``flow.partner(i)``, else at the last frame the frame about ``flow.config.gap_s`` before it; None for a video of
    one frame and where the exposure jumps."""
    return flow.motion_partner(i)


def _sample(mask: NDArray[np.bool_], rows: NDArray[np.int64], cols: NDArray[np.int64]) -> NDArray[np.bool_]:
    return mask[np.minimum(rows, mask.shape[0] - 1)[:, None], np.minimum(cols, mask.shape[1] - 1)[None, :]]


def frame_motion(detections: Sequence[FrameDetection], pair: PairFlow, dt_s: float,
                 people: NDArray[np.bool_] | None = None,
                 config: MotionEvidenceConfig = MotionEvidenceConfig()) -> list[float | None]:
    """Motion evidence (part sizes per second, module docstring) of each of one frame's detections.

    Args:
        detections: the detections of the pair's source frame (working pixels; masks at the working size).
        pair: the flow from that frame to another.
        dt_s: time between the pair's frames, seconds (> 0).
        people: bool (H, W) mask of people at the working size, or None.
        config: settings.
    """
    if not dt_s > 0:
        raise ValueError(f"frame_motion: dt_s must be positive. Got {dt_s}")
    res = pair.residual_magnitude()
    h, w = res.shape
    s = pair.scale
    rows = (np.arange(h) / s).astype(np.int64)  # the working pixel each analysis pixel samples
    cols = (np.arange(w) / s).astype(np.int64)
    visible = np.ones((h, w), dtype=bool) if people is None else ~_sample(np.asarray(people, bool), rows, cols)
    background = visible.copy()
    boxes = []
    for det in detections:
        x1, y1, x2, y2 = (v * s for v in det.box_xyxy_px)
        gx, gy = config.background_margin * (x2 - x1), config.background_margin * (y2 - y1)
        background[max(0, int(y1 - gy)):max(0, math.ceil(y2 + gy)), max(0, int(x1 - gx)):max(0, math.ceil(x2 + gx))] = 0
        boxes.append((max(0, int(y1)), min(h, math.ceil(y2)), max(0, int(x1)), min(w, math.ceil(x2))))
    floor_px = float(np.median(res[background])) if background.sum() >= 0.05 * h * w else float(np.median(res))
    out: list[float | None] = []
    for det, (r1, r2, c1, c2) in zip(detections, boxes, strict=True):
        part = visible[r1:r2, c1:c2].copy()
        if det.mask is not None and part.size:
            part &= _sample(rle_to_mask(det.mask), rows[r1:r2], cols[c1:c2])
        if int(part.sum()) < config.min_part_px:
            out.append(None)
            continue
        x1, y1, x2, y2 = det.box_xyxy_px
        size_px = max(math.hypot(x2 - x1, y2 - y1) * s, config.min_size_fraction * max(h, w))
        moved_px = max(0.0, float(np.median(res[r1:r2, c1:c2][part])) - floor_px)
        out.append(moved_px / max(size_px, 1.0) / dt_s)
    return out


def detection_motion(detections: Sequence[Sequence[FrameDetection]], flow: FlowSource,
                     occluders: Sequence[NDArray[np.bool_] | None] | None = None,
                     config: MotionEvidenceConfig = MotionEvidenceConfig()) -> list[list[float | None]]:
    """:func:`frame_motion` of every detection of a video (positions aligned with ``flow``'s frames)."""
    if len(detections) != len(flow):
        raise ValueError(f"detection_motion: one list of detections per analysed frame ({len(flow)}) is needed. "
                         f"Got {len(detections)}")
    out: list[list[float | None]] = []
    for i, dets in enumerate(detections):
        j = flow_pair(flow, i) if dets else None
        if j is None:
            out.append([None] * len(dets))
            continue
        dt = abs(float(flow.times_s[j] - flow.times_s[i]))
        people = None if occluders is None else occluders[i]
        out.append(frame_motion(dets, flow.pair(i, j), dt, people, config) if dt > 0 else [None] * len(dets))
    return out


def motion_level(rate_per_s: float, config: MotionEvidenceConfig = MotionEvidenceConfig()) -> float:
    """0 (static) to 1 (clearly moving), linear between the config's two rates."""
    t = (rate_per_s - config.static_rate_per_s) / (config.moving_rate_per_s - config.static_rate_per_s)
    return float(np.clip(t, 0.0, 1.0))


# --------------------------------------------------------------------------------------------- video score
def video_score(score: float, explained: bool, in_moving_window: bool, level: float | None,
                config: VideoScoreConfig = VideoScoreConfig()) -> float:
    """The video score of one detection (formula in the module docstring); ``level`` None: motion unknown."""
    s = min(max(float(score), _EPS), 1.0 - _EPS)
    z = math.log(s / (1.0 - s))
    if level is not None:
        z += config.up_logit * level * (explained and in_moving_window) - config.static_logit * (1.0 - level)
    if not explained:
        z -= config.unexplained_logit
    return 1.0 / (1.0 + math.exp(-z))


def video_scores(detections: Sequence[Sequence[FrameDetection]], tracks: Sequence[Track],
                 articulations: Sequence[Articulation], flow: FlowSource,
                 config: VideoScoreConfig = VideoScoreConfig(),
                 occluders: Sequence[NDArray[np.bool_] | None] | None = None) -> list[list[float]]:
    """The video score of every detection, from the detector's scores.

    Args:
        detections: per analysed frame, the detections the tracks index (the input of
            :func:`arti3d.articulate.articulate_video`, with the detector's scores).
        tracks: the tracks built from them (frame indices + detection indices).
        articulations: the accepted articulations (by ``track_id``).
        flow: the optical flow of the analysed frames.
        config: settings.
        occluders: per analysed frame, bool (H, W) person masks (or None), left out of the motion evidence.

    Returns:
        Per frame, per detection, the score in (0, 1).
    """
    position = {d.frame_index: p for p, frame in enumerate(detections) for d in frame}
    by_track = {a.track_id: a for a in articulations}
    windows: dict[tuple[int, int], bool] = {}
    for track in tracks:
        art = by_track.get(track.track_id)
        if art is None:
            continue
        for frame, j in zip(track.frames, track.detection_indices, strict=True):
            mv = art.moving_frames
            windows[(position[frame], j)] = mv is not None and mv[0] <= frame <= mv[1]
    rates = detection_motion(detections, flow, occluders, config.motion)
    return [[video_score(det.score, (p, j) in windows, windows.get((p, j), False),
                         None if rate is None else motion_level(rate, config.motion), config)
             for j, (det, rate) in enumerate(zip(frame, rates[p], strict=True))]
            for p, frame in enumerate(detections)]


def with_video_scores(detections: Sequence[Sequence[FrameDetection]], scores: Sequence[Sequence[float]]
                      ) -> tuple[tuple[FrameDetection, ...], ...]:
    """``detections`` with ``video_score`` set from ``scores`` (same layout; e.g. :func:`video_scores`)."""
    if [len(f) for f in detections] != [len(f) for f in scores]:
        raise ValueError("with_video_scores: one score per detection is needed (the same frames and counts)")
    return tuple(tuple(replace(d, video_score=float(v)) for d, v in zip(frame, vs, strict=True))
                 for frame, vs in zip(detections, scores, strict=True))


# --------------------------------------------------------------------------------------------- deprecated
def _deprecated(name: str, instead: str) -> None:
    warnings.warn(f"arti3d.motion_evidence.{name} is deprecated (it changes the score itself); use {instead}",
                  DeprecationWarning, stacklevel=3)


def motion_factor(evidence: float, cfg: MotionEvidenceConfig = MotionEvidenceConfig(),
                  static_factor: float = 0.35) -> float:
    """Deprecated: the old score multiplier, ``static_factor`` (static) to 1 (moving), of an evidence rate."""
    _deprecated("motion_factor", "motion_level")
    return static_factor + (1.0 - static_factor) * motion_level(evidence, cfg)


def neighbour_positions(times_s: Sequence[float], i: int, gap_s: float) -> list[int]:
    """Deprecated: the positions of the frames nearest to ``times_s[i] - gap_s`` and ``+ gap_s``."""
    _deprecated("neighbour_positions", "arti3d.flow.VideoFlow.partner")
    t = np.asarray(times_s, dtype=np.float64)
    out = []
    if i > 0:
        out.append(int(np.argmin(np.abs(t[:i] - (t[i] - gap_s)))))
    if i + 1 < len(t):
        out.append(i + 1 + int(np.argmin(np.abs(t[i + 1:] - (t[i] + gap_s)))))
    return out


def _rescaled(detections: Sequence[Sequence[FrameDetection]], flow: VideoFlow, cfg: MotionEvidenceConfig
              ) -> list[list[FrameDetection]]:
    rates = detection_motion(detections, flow, None, cfg)
    return [[d if r is None else replace(d, score=d.score * (0.35 + 0.65 * motion_level(r, cfg)))
             for d, r in zip(frame, rs, strict=True)] for frame, rs in zip(detections, rates, strict=True)]


def rescore_by_motion(detections: Sequence[Sequence[FrameDetection]], frame: Callable[[int], NDArray[np.uint8]],
                      times_s: Sequence[float], cfg: MotionEvidenceConfig | None = None) -> list[list[FrameDetection]]:
    """Deprecated: each score times 0.35 (static) to 1 (moving) of its motion evidence, on a new
    :class:`arti3d.flow.VideoFlow` of ``frame`` (RGB of analysed frame ``i``) at ``times_s``."""
    _deprecated("rescore_by_motion", "video_scores (FrameDetection.video_score)")
    if len(times_s) != len(detections):
        raise ValueError(f"one timestamp per analysed frame is needed. Got {len(times_s)} for {len(detections)}")
    return _rescaled(detections, VideoFlow(frame, times_s), cfg or MotionEvidenceConfig())


def rescore_frame(detections: Sequence[FrameDetection], rgb: NDArray[np.uint8],
                  neighbours: Sequence[NDArray[np.uint8]], cfg: MotionEvidenceConfig | None = None,
                  gap_s: float = 0.1) -> list[FrameDetection]:
    """Deprecated: :func:`rescore_by_motion` of one frame against a neighbour ``gap_s`` away (the first of
    ``neighbours``); unchanged without neighbours."""
    _deprecated("rescore_frame", "video_scores (FrameDetection.video_score)")
    if not detections or not neighbours:
        return list(detections)
    frames = [rgb, neighbours[0]]
    flow = VideoFlow(lambda i: frames[i], [0.0, gap_s], FlowConfig(gap_s=gap_s))
    return _rescaled([list(detections), []], flow, cfg or MotionEvidenceConfig())[0]


def __getattr__(name: str) -> Any:
    if name in REMOVED_NAMES:
        raise AttributeError(f"arti3d.motion_evidence.{name} was removed with the grey-level residual; use "
                             f"{REMOVED_NAMES[name]}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
