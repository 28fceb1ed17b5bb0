"""A fitted motion checked against one direct look: did the part's pixels move between its two extreme states?

Frame: camera, metres; pixels: the working frames' (``arti3d.conventions``).

The flow fit integrates a part's motion pair by pair (``flow_fit.integrate_increments``), so a small bias that
every short pair shares adds up to a motion that never happened: the parallax of a static surface at another depth
than the room under a hand-held camera (a strip of cabinet "pulled" 0.5 m towards the camera on the demo's
generated clip), a region of moving pixels that drifts along an arm. One more flow pair, straight from the
analysed frame where the fitted value is lowest to the one where it is highest, shows where the part's pixels
really went: the part's pixels at the reference frame are lifted onto its plane, moved to the lowest state by the
fitted model and projected, and followed to the highest state both by that pair and by the chain of short pairs,
whichever matches the part's patches better (:func:`observed_stroke`), where the later frame looks different enough
at the two places for its patches to tell (a plain white lid re-shaded as it turns looks alike wherever either puts
it, and a single long DIS pair misses most of its motion: then the larger displacement stands; session 18). A part
that opened or slid moves a good share of the image between those two frames (on the real dev set at least 1.4 % of
the image's longer side; a drawer front pulled 5 cm, 1.7 %); a surface that only shook with the camera comes back
within a few pixels (under 0.4 % on the demo's generated clip). ``articulate.video`` drops an articulation whose
pixels moved less than ``FlowTrackConfig.min_stroke_frac`` of the longer side (benchmarks/RESULTS.md, session 13).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.flow_fit import PairSource
from arti3d.geometry.camera import Camera
from arti3d.geometry.motion import rotate_points, rotation_matrices, translate_points
from arti3d.geometry.plane import Plane
from arti3d.results import Articulation

__all__ = ["StrokeCheck", "observed_stroke", "patch_difference", "stroke_pixels"]


@dataclass(frozen=True, slots=True)
class StrokeCheck:
    """What one direct look saw of an articulation's stroke.

    Attributes:
        first_frame, last_frame: the video frames of its lowest and highest fitted value (in time order).
        predicted_px: median displacement of the part's pixels between them by the fitted model, working pixels.
        observed_px: median camera-compensated displacement of those pixels between them, by the direct flow pair or
            the chain of short pairs: the one whose patches match better where the patches can tell them apart
            (:attr:`decisive`), else the larger of the two; working pixels.
        side_px: the working image's longer side, pixels.
        direct_px, chained_px: that displacement by the direct pair and by the chain, working pixels.
        direct_error, chained_error: median patch difference (grey levels) between the part's pixels at the first
            frame and where each estimate puts them at the last.
        contrast: median patch difference (grey levels) of the last frame between the two estimates' positions, over
            the pixels they put 1 px or more apart (0 where fewer than 10 are): how much the part's look there can
            tell them apart. By the triangle inequality a pixel's two errors differ by at most this.
        decisive: whether ``contrast`` exceeded the share the check was made with
            (``FlowTrackConfig.stroke_contrast_min``) of the better estimate's median patch difference over those
            pixels; True where the two estimates agree (fewer than 10 pixels apart).
    """

    first_frame: int
    last_frame: int
    predicted_px: float
    observed_px: float
    side_px: int
    direct_px: float
    chained_px: float
    direct_error: float
    chained_error: float
    contrast: float
    decisive: bool

    @property
    def observed_frac(self) -> float:
        """:attr:`observed_px` as a share of the image's longer side."""
        return self.observed_px / self.side_px


def _state_plane(art: Articulation, value: float) -> Plane:
    """The part's plane at fitted ``value`` (degrees or metres) from its reference-state plane."""
    normal = art.plane.n
    if art.kind == "rotation":
        normal = rotation_matrices(art.axis.direction, [np.radians(value)])[0] @ normal
    return Plane.from_point_normal(_moved(art, (art.plane.n * art.plane.offset_m)[None], value)[0], normal)


def _moved(art: Articulation, points_m: NDArray[np.float64], by: float) -> NDArray[np.float64]:
    """``points_m`` (N, 3) moved by ``by`` (degrees or metres) of the fitted motion."""
    direction = np.asarray(art.axis.direction, dtype=np.float64)
    if art.kind == "rotation":
        return rotate_points(points_m, art.axis.point_m, direction, [np.radians(by)])[0]
    return translate_points(points_m, direction, [by])[0]


def stroke_pixels(art: Articulation, reference_mask: NDArray[np.bool_], camera: Camera, first_value: float,
                  last_value: float, max_points: int = 400
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Where the part's pixels are at two fitted values (degrees or metres): (N, 2) and (N, 2) working pixels.

    The pixels of ``reference_mask`` (the part at ``art.reference_frame``, sampled on a grid of about
    ``max_points``) are lifted onto the part's plane in that frame's state, moved to each value by the fitted
    motion and projected; points that leave the image at ``first_value`` are dropped. None when fewer than 10
    remain or the reference frame is not among the articulation's frames."""
    if art.reference_frame not in art.frames:
        return None
    rows, cols = np.nonzero(reference_mask)
    if rows.size == 0:
        return None
    step = max(1, int(np.sqrt(rows.size / max_points)))
    keep = (rows % step == 0) & (cols % step == 0)
    uv = np.stack([cols[keep], rows[keep]], axis=1).astype(np.float64)
    reference_value = float(art.values_deg_or_m[art.frames.index(art.reference_frame)])
    points = _state_plane(art, reference_value).intersect_rays(camera.rays(uv))
    points = points[np.all(np.isfinite(points), axis=1) & (points[:, 2] > 0)]
    at_first = camera.project(_moved(art, points, first_value - reference_value))
    at_last = camera.project(_moved(art, points, last_value - reference_value))
    seen = ((at_first[:, 0] >= 0) & (at_first[:, 0] <= camera.width - 1)
            & (at_first[:, 1] >= 0) & (at_first[:, 1] <= camera.height - 1))
    if np.count_nonzero(seen) < 10:
        return None
    return at_first[seen], at_last[seen]


def _chained(flow: PairSource, first: int, last: int, points_px: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where ``points_px`` (N, 2) of analysed position ``first`` went by ``last``, chained through the flow's
    consecutive pairs: their displacement, and the same relative to where the room's camera motion took them
    (working pixels)."""
    moving, still = points_px.copy(), points_px.copy()
    i = first
    while i < last:
        j = flow.partner(i)
        if j is None:
            break
        j = min(j, last)
        pair = flow.pair(i, j)
        moving = moving + pair.displacement_px(moving)
        still = still + pair.displacement_px(still) - pair.residual_px(still)
        i = j
    return moving - points_px, moving - still


def patch_difference(source: NDArray[np.uint8], target: NDArray[np.uint8], at_source: NDArray[np.float64],
                     at_target: NDArray[np.float64], half_px: int = 3) -> NDArray[np.float64]:
    """Mean absolute grey difference (N,) between the (2 half + 1)^2 patches of ``source`` around ``at_source``
    and of ``target`` around ``at_target`` ((N, 2) pixels of those images; bilinear, edges replicated)."""
    offsets = np.arange(-half_px, half_px + 1, dtype=np.float64)
    dx, dy = (g.reshape(-1) for g in np.meshgrid(offsets, offsets))

    def patches(image: NDArray[np.uint8], at: NDArray[np.float64]) -> NDArray[np.float32]:
        map_x = (at[:, :1] + dx[None]).astype(np.float32)
        map_y = (at[:, 1:2] + dy[None]).astype(np.float32)
        out = cv2.remap(image.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return np.asarray(out, dtype=np.float32)

    return np.mean(np.abs(patches(source, at_source) - patches(target, at_target)), axis=1).astype(np.float64)


def observed_stroke(art: Articulation, reference_mask: NDArray[np.bool_], flow: PairSource, camera: Camera,
                    span_frames: NDArray[np.int64], max_points: int = 400,
                    contrast_min: float = 0.5) -> StrokeCheck | None:
    """The direct check of ``art``'s stroke (see the module docstring).

    Args:
        art: an articulation with its moving window.
        reference_mask: (H, W) the part's pixels at ``art.reference_frame`` (working pixels).
        flow: the video's flow; ``flow.pair(i, j)`` for any two analysed positions.
        camera: the working camera.
        span_frames: the video frame index of every analysed position.
        max_points: the part's pixels are sampled on a grid of about this many.
        contrast_min: the patches decide between the direct pair and the chain only where the last frame's
            patches at their two estimates differ by at least this share of the better estimate's patch
            difference; elsewhere the larger displacement is taken (a plain part looks alike wherever either puts
            it, and a single long flow pair misses its motion). 0: the patches always decide.

    Returns:
        The check, or None where it cannot be made: no moving window, fewer than two analysed frames in it, the
        values constant there, the reference frame not among the articulation's frames, too few of the part's
        pixels that lift onto its plane and project inside the image, or an exposure jump between the stroke's two
        frames (``flow.steady``).
    """
    if art.moving_frames is None or art.reference_frame not in art.frames:
        return None
    frames = np.asarray(art.frames, dtype=np.int64)
    values = np.asarray(art.values_deg_or_m, dtype=np.float64)
    lo, hi = art.moving_frames
    inside = (frames >= lo) & (frames <= hi) & np.isin(frames, span_frames)
    if np.count_nonzero(inside) < 2:
        return None
    window_frames, window_values = frames[inside], values[inside]
    low, high = int(np.argmin(window_values)), int(np.argmax(window_values))
    if window_values[high] <= window_values[low]:
        return None
    first, last = sorted((low, high))
    positions = np.searchsorted(span_frames, window_frames[[first, last]])
    a, b = int(positions[0]), int(positions[1])
    if not flow.steady(a, b):
        return None
    moved = stroke_pixels(art, reference_mask, camera, float(window_values[first]), float(window_values[last]),
                          max_points)
    if moved is None:
        return None
    at_first, at_last = moved
    pair = flow.pair(a, b)
    direct, direct_residual = pair.displacement_px(at_first), pair.residual_px(at_first)
    chained, chained_residual = _chained(flow, a, b, at_first)
    (source, scale), (target, _) = flow.grey(a), flow.grey(b)
    direct_errors = patch_difference(source, target, at_first * scale, (at_first + direct) * scale)
    chained_errors = patch_difference(source, target, at_first * scale, (at_first + chained) * scale)
    direct_error, chained_error = float(np.median(direct_errors)), float(np.median(chained_errors))
    direct_px = float(np.median(np.linalg.norm(direct_residual, axis=1)))
    chained_px = float(np.median(np.linalg.norm(chained_residual, axis=1)))
    # whether the patches can tell the two estimates apart, judged where they put a pixel 1 px or more apart
    apart = np.linalg.norm(chained - direct, axis=1) >= 1.0
    contrast, decisive = 0.0, True  # the two estimates agree: either holds
    if np.count_nonzero(apart) >= 10:
        contrast = float(np.median(patch_difference(target, target, (at_first + direct)[apart] * scale,
                                                    (at_first + chained)[apart] * scale)))
        noise = min(float(np.median(direct_errors[apart])), float(np.median(chained_errors[apart])))
        decisive = contrast_min == 0.0 or contrast > contrast_min * noise
    # where the patches tell the two apart, the estimate under which they match better (the direct one on ties):
    # one for the whole part, as a single pixel's patch difference is noisy where the part's texture turns out of
    # view; where they cannot, the larger: no look saw the part stay
    if decisive:
        observed = chained_px if chained_error < direct_error else direct_px
    else:
        observed = max(direct_px, chained_px)
    return StrokeCheck(first_frame=int(window_frames[first]), last_frame=int(window_frames[last]),
                       predicted_px=float(np.median(np.linalg.norm(at_last - at_first, axis=1))),
                       observed_px=observed, side_px=max(camera.width, camera.height), direct_px=direct_px,
                       chained_px=chained_px, direct_error=direct_error, chained_error=chained_error,
                       contrast=contrast, decisive=decisive)
