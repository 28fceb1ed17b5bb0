"""A moving window's ends checked by direct looks: was the part already at rest there?

Frame: camera, metres; pixels: the working frames' (``arti3d.conventions``).

The flow fit finds where a part moves pair by pair: a pair moves where its pixels' camera-compensated flow stands
out of the noise of their surroundings (``FlowSamples.moving``). Under a hand-held camera a part at another depth
than its surroundings keeps moving against them by parallax after it stopped: a microwave shut and then filmed from
a moving hand drifts 1-3 px a pair against the wall behind it, and its window ran on for seconds (real dev set,
a3d_teaser_microwave: its door's last degrees end by frame 45-50, the window ran to 66). Those pairs' flow is real;
what they miss is that it goes nowhere: a direct flow pair from the window's last frame back to a frame inside it
shows that the part's pixels barely moved between the two (under 5 px of the 1280 from frame 66 back to 47), while
the door's closing moved them by tens of pixels.

:func:`still_ends` steps from each end of a window into it, one flow gap at a time, and asks the direct pair
between the end frame and the frame reached how far the part's pixels moved (their median camera-compensated
displacement, relative to the ring of surroundings that ``flow_track.track_flow_samples`` compensates with). The
end moves in while that stays under the threshold (``FlowTrackConfig.still_end_frac`` of the image's longer side)
and stops at the last frame before the first that moved. Stepping stops at that first frame, so every direct pair
spans a displacement the flow measures well (a single long pair over a whole stroke can miss most of it:
``stroke_check``). An end moves in only over a rest of ``still_end_min_s`` or more: a hand's stroke starts and ends
slowly, its first and last few pixels over a few tenths of a second, and a tool or an arm sliding over a still part
drags its flow by a few pixels (rbo_microwave01: 2-5 px of the 640 in the 0.8 s before the door opens).

Tried and not kept (``benchmarks/RESULTS.md``, session 22): the threshold raised by the surroundings' noise in the
same pair (the ring's own residual grows to 5-15 px over long pairs under a hand-held camera, and the closing's
20-60 px passed for rest); a tight ring around the end frame's box only (its residual follows the part's edges and
the hand); looking outside the window for the rest state (long pairs miss a plain door's slow start, 4 px of
a3d's first 14 frames, and see a tool's wobbles as motion: windows grew to 5-216).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.flow_fit import PairFlowLike, PairSource
from arti3d.articulate.flow_track import track_flow_samples
from arti3d.articulate.observations import TrackObservations
from arti3d.geometry.camera import Camera

__all__ = ["direct_displacement_px", "still_ends"]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class _OnePair:
    """A :class:`PairSource` whose only pair is ``source`` -> ``target`` (either order in time)."""

    flow: PairSource
    source: int
    target: int

    def partner(self, i: int) -> int | None:
        return self.target if i == self.source else None

    def pair(self, i: int, j: int) -> PairFlowLike:
        return self.flow.pair(i, j)

    def grey(self, i: int) -> tuple[NDArray[np.uint8], float]:
        return self.flow.grey(i)

    def steady(self, i: int, j: int) -> bool:
        return self.flow.steady(i, j)


def direct_displacement_px(obs: TrackObservations, flow: PairSource, camera: Camera,
                           occluders: Sequence[NDArray[np.bool_] | None] | None, source: int, target: int,
                           max_points: int) -> tuple[float, float] | None:
    """How far the part's pixels at analysed position ``source`` moved by ``target`` in one direct flow pair:
    (median camera-compensated displacement, median of its surroundings' (the noise)), working pixels; None where
    too few of its pixels can be followed (people over it, no texture) or the exposure jumps between the two frames
    (``arti3d.flow.VideoFlow.steady``: such a pair's flow is tens of pixels of nothing)."""
    if not flow.steady(source, target):
        return None
    samples = track_flow_samples(obs, _OnePair(flow, source, target), camera, occluders, max_points,
                                 pair_sources=[source])
    if not samples.residuals_px:
        return None
    moved = float(np.median(np.linalg.norm(samples.residuals_px[0], axis=1)))
    noise = 0.0 if samples.noise_px is None else float(samples.noise_px[0])
    return moved, noise


def still_ends(obs: TrackObservations, window: tuple[int, int], flow: PairSource, camera: Camera,
               occluders: Sequence[NDArray[np.bool_] | None] | None, step: int, min_rest: int,
               threshold_px: float, max_points: int) -> tuple[int, int]:
    """The window (analysed positions, inclusive) with its still ends moved in (see the module docstring).

    Args:
        obs: the track's observations (its masks give the part's pixels at each end).
        window: (first, last) analysed positions of the moving window.
        flow: the video's flow (direct pairs between any two positions are computed on demand).
        camera: the working camera.
        occluders: people's masks per analysed position (kept out of the part's pixels), or None.
        step: positions between two looks.
        min_rest: an end moves in only over a rest of at least this many positions: a hand's stroke leaves rest
            within a fraction of a second, and its first and last few pixels are slow.
        threshold_px: the part is at rest between two frames where its pixels moved less than this (working
            pixels).
        max_points: the part's pixels are sampled on a grid of about this many.

    Returns:
        The new (first, last); the two never cross.
    """
    lo, hi = window
    first = int(obs.span_positions[0])

    def moved(source: int, target: int) -> bool:
        seen = direct_displacement_px(obs, flow, camera, occluders, source, target, max_points)
        out = seen is None or seen[0] >= threshold_px
        if seen is not None:
            _LOG.debug("track %d: direct look %d -> %d: moved %.2f px (surroundings %.2f)%s", obs.track.track_id,
                       int(obs.span_frames[source - first]), int(obs.span_frames[target - first]), seen[0], seen[1],
                       "" if out else ": at rest")
        return out

    end = hi
    while end - step > lo and not moved(hi, end - step):
        end -= step
    if hi - end < min_rest:
        end = hi
    start = lo
    while start + step < end and not moved(lo, start + step):
        start += step
    if start - lo < min_rest:
        start = lo
    return start, end
