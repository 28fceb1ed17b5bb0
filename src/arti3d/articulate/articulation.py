"""Turn an accepted solution into an :class:`arti3d.results.Articulation`. Frame: camera, metres; pixels.

Conventions of the output:

* Inlier values are smoothed in time by a local weighted linear fit over +-``smoothing_window``
  inlier frames (IoU-weighted; linear motion is unchanged; the per-frame IoU reported is the fit's).
* Values cover every frame of the track's span. Frames without an inlier fit (gap frames, and observed
  frames whose IoU is not above the inlier threshold) get values interpolated linearly in time
  between the neighbouring inliers (held constant beyond the first/last one) and ``interpolated=True``.
  A span continued beyond the track's own frames by its flow (``Solution.span_values``) takes the flow's
  value changes there, from the nearest frame of the track on.
* Zero state: values are shifted so that the first frame of the span has value 0, and
  ``Articulation.plane`` is the part's plane in that state (the reference detection that defined the
  hypothesis is still named by ``reference_frame``).
* Axis sign, so that opening is positive where it can be told: a translation direction more than 6
  degrees out of the part's plane (a drawer) points towards the camera, as drawers are pulled out
  towards the viewer. Otherwise (rotations, sliding parts) the direction follows the track's net
  motion, so the last value is >= 0: the videos arti3d is made for show parts being opened, while the
  geometry alone cannot tell (a door opening towards the camera and a laptop lid opening away from
  it both start from a closed state). A clip that shows a closing motion therefore also reads as
  positive.
* Axis anchor: rotation: the hinge point closest to the segment's centroid; translation: the centroid.
* ``axis_lines_px``: the 3D axis projected into every frame and clipped to the image (fixed for a
  rotation; it follows the moving centroid for a translation).
* ``part_boxes_px``: the part's reference outline moved by each frame's value and projected, its box clipped
  to the image: where the fitted model puts the part, also on frames where the track has no detection (the
  detection is only the model's observation there); None where the outline comes within 1 cm of the camera's
  plane or behind it, or its box misses the image.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.hypotheses import Hypothesis
from arti3d.articulate.observations import TrackObservations
from arti3d.articulate.search import moved_outlines, project_outlines
from arti3d.articulate.solve import Solution
from arti3d.geometry.axis2d import axis_line_in_image
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.camera import Camera
from arti3d.geometry.motion import rotation_matrices
from arti3d.geometry.plane import Plane
from arti3d.results import Articulation, ArticulationMethod, FitStats

__all__ = ["build_articulation", "local_linear_smooth", "moving_span", "part_boxes_px", "project_line_px",
           "project_lines_px", "rest_values", "value_strokes"]

#: |d . n| above this (sin 6 deg) makes a translation direction "out of plane" for the sign rule.
_OUT_OF_PLANE = math.sin(math.radians(6.0))


def project_lines_px(points_m: NDArray[np.float64], direction: NDArray[np.float64], camera: Camera,
                     half_length_m: float) -> list[tuple[float, float, float, float] | None]:
    """Images of the 3D lines through each of ``points_m`` (N, 3) along ``direction``, clipped to the image.

    Each line is projected from two points ``half_length_m`` either side of its point (halved until
    both are in front of the camera); None where that fails, the line passes through the camera
    centre, or it misses the image.
    """
    pts = np.atleast_2d(np.asarray(points_m, dtype=np.float64))
    length = np.full(pts.shape[0], max(half_length_m, 1e-3))
    for _ in range(12):
        z = pts[:, 2:3] + np.array([-1.0, 1.0])[None] * length[:, None] * direction[2]
        behind = np.any(z <= 1e-3, axis=1)
        if not behind.any():
            break
        length = np.where(behind, 0.5 * length, length)
    ends = np.stack([pts - length[:, None] * direction, pts + length[:, None] * direction], axis=1)
    px = camera.project(ends)
    out: list[tuple[float, float, float, float] | None] = []
    for k in range(pts.shape[0]):
        u = px[k, 1] - px[k, 0]
        norm = float(np.hypot(*u))
        if np.any(ends[k, :, 2] <= 1e-3) or not np.isfinite(norm) or norm < 1e-9:
            out.append(None)
            continue
        u = u / norm
        line = axis_line_in_image(float(-u[0]), float(u[1]), 0.0, px[k, 0], camera.width, camera.height)
        out.append(None if line is None else (float(line[0]), float(line[1]), float(line[2]), float(line[3])))
    return out


def project_line_px(point_m: NDArray[np.float64], direction: NDArray[np.float64], camera: Camera,
                    half_length_m: float) -> tuple[float, float, float, float] | None:
    """The image of one 3D line (see :func:`project_lines_px`)."""
    return project_lines_px(np.asarray(point_m, dtype=np.float64)[None], direction, camera, half_length_m)[0]


def rest_values(values: NDArray[np.float64]) -> tuple[float, float]:
    """The part's start and end values: the medians of the first and of the last three."""
    return float(np.median(values[:3])), float(np.median(values[-3:]))


def moving_span(values: NDArray[np.float64], frames: NDArray[np.int64], tolerance: float,
                range_fraction: float = 0.0) -> tuple[int, int] | None:
    """(first, last) frame of the motion: from the last frame still at the start value to the first at the end.

    "At" means within ``max(tolerance, range_fraction * range of the values)`` of the median of the first (or
    last) three values: with a fraction, the motion is where the part has moved more than that share of its
    range away from rest (as a rise time), so a wiggle of a few degrees long before a lid closes by 80 is not
    part of it, nor is the slow noisy creep of integrated flow at either end. None when the range does not
    exceed ``tolerance``.
    """
    if values.size == 0 or float(np.ptp(values)) <= tolerance:
        return None
    eps = max(tolerance, range_fraction * float(np.ptp(values)))
    start, end = rest_values(values)
    away = np.flatnonzero(np.abs(values - start) > eps)
    before = np.flatnonzero(np.abs(values - end) > eps)
    if away.size == 0 or before.size == 0:
        return None
    first = max(int(away[0]) - 1, 0)
    last = min(int(before[-1]) + 1, values.size - 1)
    return (int(frames[first]), int(frames[max(last, first)]))


def value_strokes(values: NDArray[np.float64], reversal: float) -> list[tuple[int, int]]:
    """The monotone strokes of ``values``: (first, last) indices between its turning points, in order.

    A turning point is an extreme from which the values go back by more than ``reversal`` (hysteresis: wiggles
    smaller than that belong to the stroke they sit in). A stroke starts at the last frame at its start value and
    ends at the first at its end value. Values before the first stroke's start and after the
    last stroke's end move by no more than ``reversal``; empty where the values never move by more than it.
    """
    out: list[tuple[int, int]] = []
    if values.size < 2:
        return out
    lo = hi = 0
    start, extreme, rising = -1, -1, True
    for i in range(1, values.size):
        v = float(values[i])
        if start < 0:  # no stroke yet: wait for the values to leave their range so far by more than reversal
            lo = i if v <= values[lo] else lo  # the latest extremes: a stroke starts where the values leave rest
            hi = i if v >= values[hi] else hi
            if float(values[hi] - values[lo]) > reversal:
                rising = hi > lo
                start, extreme = (lo, hi) if rising else (hi, lo)
            continue
        if (v > values[extreme]) if rising else (v < values[extreme]):
            extreme = i  # the first frame at a stroke's extreme ends it
        elif abs(v - float(values[extreme])) > reversal:  # turned: the stroke ends at its extreme
            out.append((start, extreme))
            start, extreme, rising = extreme, i, not rising
    if start >= 0:
        out.append((start, extreme))
    return out


def part_boxes_px(hyp: Hypothesis, values: NDArray[np.float64], camera: Camera
                  ) -> tuple[tuple[float, float, float, float] | None, ...]:
    """Per value (radians or metres, in ``hyp``'s own parametrisation: 0 is the reference state), the xyxy box of
    ``hyp.outline_m`` moved by it and projected (``search.moved_outlines``, ``search.project_outlines``), clipped
    to the image; None where the projected outline is not finite (a vertex near or behind the camera) or the
    clipped box is empty."""
    polygons = project_outlines(camera, moved_outlines(hyp, np.asarray(values, dtype=np.float64)))
    out: list[tuple[float, float, float, float] | None] = []
    for px in polygons:
        if not np.all(np.isfinite(px)):
            out.append(None)
            continue
        x1, y1 = max(float(px[:, 0].min()), 0.0), max(float(px[:, 1].min()), 0.0)
        x2, y2 = min(float(px[:, 0].max()), float(camera.width)), min(float(px[:, 1].max()), float(camera.height))
        out.append((x1, y1, x2, y2) if x2 > x1 and y2 > y1 else None)
    return tuple(out)


def local_linear_smooth(times: NDArray[np.float64], values: NDArray[np.float64], weights: NDArray[np.float64],
                        window: int) -> NDArray[np.float64]:
    """Each value replaced by a weighted least-squares line through its +-``window`` neighbours, at its time.

    Neighbours are weighted by ``weights`` times a tricube kernel of the time distance (scaled to the
    farthest neighbour plus one frame step), so a linear motion passes unchanged. ``window`` 0 returns
    ``values``.
    """
    n = values.size
    if window <= 0 or n < 3:
        return values.copy()
    out = values.copy()
    for k in range(n):
        lo, hi = max(0, k - window), min(n, k + window + 1)
        t, v = times[lo:hi] - times[k], values[lo:hi]
        reach = float(np.max(np.abs(t))) * (1.0 + 1.0 / max(hi - lo, 1)) or 1.0
        w = weights[lo:hi] * (1.0 - np.clip(np.abs(t) / reach, 0.0, 1.0) ** 3) ** 3
        sw = float(w.sum())
        if sw <= 0:
            continue
        mt, mv = float(w @ t) / sw, float(w @ v) / sw
        stt = float(w @ (t - mt) ** 2)
        slope = float(w @ ((t - mt) * (v - mv))) / stt if stt > 1e-12 else 0.0
        out[k] = mv - slope * mt
    return out


def _span_values(obs: TrackObservations, sol: Solution,
                 window: int) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float64]]:
    inl = sol.summary.inliers
    index_of = {int(p): k for k, p in enumerate(obs.positions)}
    fitted = sol.fit.values.copy()
    fitted[inl] = local_linear_smooth(obs.times[inl], fitted[inl], sol.fit.iou[inl], window)
    values = np.interp(obs.span_times, obs.times[inl], fitted[inl])
    inliers = np.zeros(obs.span_positions.size, dtype=bool)
    iou = np.zeros(obs.span_positions.size)
    for i, p in enumerate(obs.span_positions):
        k = index_of.get(int(p))
        if k is not None:
            iou[i] = float(np.clip(sol.fit.iou[k], 0.0, 1.0))
            if inl[k]:
                inliers[i] = True
                values[i] = fitted[k]
    if sol.span_values is not None:  # beyond the observed frames the flow's own values go on from the nearest one
        flow = np.asarray(sol.span_values, dtype=np.float64)
        before = np.flatnonzero(obs.span_positions < obs.positions[0])
        after = np.flatnonzero(obs.span_positions > obs.positions[-1])
        if before.size:
            edge = int(before[-1]) + 1
            values[before] = values[edge] + flow[before] - flow[edge]
        if after.size:
            edge = int(after[0]) - 1
            values[after] = values[edge] + flow[after] - flow[edge]
    return values, inliers, ~inliers, iou


def _zero_state(sol: Solution, x0: float) -> tuple[Plane, NDArray[np.float64], NDArray[np.float64]]:
    """Plane, segment centroid and axis point at the state with value ``x0``."""
    hyp = sol.hypothesis
    c, p, d = hyp.centroid_m, hyp.axis.p, hyp.axis.d
    if hyp.kind == "rotation":
        rot = rotation_matrices(d, [x0])[0]
        c0 = rot @ (c - p) + p
        return Plane.from_point_normal(c0, rot @ hyp.plane.n), c0, p
    c0 = c + x0 * d
    return Plane.from_point_normal(c0, hyp.plane.n), c0, c0


def _flip_sign(sol: Solution, plane: Plane, values: NDArray[np.float64]) -> bool:
    if sol.hypothesis.kind == "translation":
        along = float(sol.hypothesis.axis.d @ plane.n)
        if abs(along) > _OUT_OF_PLANE:
            return along > 0
    return float(values[-1] - values[0]) < 0


def build_articulation(obs: TrackObservations, sol: Solution, camera: Camera, config: ArticulationConfig, *,
                       method: ArticulationMethod | None = None) -> Articulation:
    """The :class:`Articulation` of an accepted solution (conventions in the module docstring); ``method``:
    what explained the track ("flow" or "masks"), recorded in ``Articulation.method``."""
    hyp = sol.hypothesis
    values, inliers, interpolated, iou = _span_values(obs, sol, config.smoothing_window)
    plane, centroid, point = _zero_state(sol, float(values[0]))
    boxes = part_boxes_px(hyp, values, camera)
    values = values - values[0]
    direction = hyp.axis.d
    sign = -1.0 if _flip_sign(sol, plane, values) else 1.0
    direction, values = sign * direction, sign * values
    size = float(np.max(np.linalg.norm(hyp.outline_m - hyp.centroid_m, axis=1)))
    if hyp.kind == "rotation":
        anchor = point + float((centroid - point) @ direction) * direction
        line = project_line_px(anchor, direction, camera, size)
        lines = tuple(line for _ in values)
    else:
        anchor = centroid
        lines = tuple(project_lines_px(anchor[None] + values[:, None] * direction[None], direction, camera, size))
    per_time = sign * sol.summary.slope
    unit = "s" if obs.time_unit == "s" else "frame"
    if hyp.kind == "rotation":
        slope, slope_unit, tol = math.degrees(per_time), f"deg/{unit}", math.radians(config.moving_tolerance_deg)
    else:
        slope, slope_unit, tol = per_time, f"m/{unit}", config.moving_tolerance_m
    stats = FitStats(r2=sol.summary.r2, slope=float(slope), slope_unit=slope_unit,
                     inlier_fraction=sol.summary.inlier_fraction, mean_iou=float(np.clip(sol.summary.mean_iou, 0, 1)),
                     score=sol.summary.score)
    frames = tuple(int(f) for f in obs.span_frames)
    values_out = tuple(float(v) for v in (np.degrees(values) if hyp.kind == "rotation" else values))
    return Articulation(
        track_id=obs.track.track_id, kind=hyp.kind,
        axis=Axis3D.from_point_direction(anchor, direction), plane=plane,
        reference_frame=int(obs.span_frames[int(hyp.reference_position - obs.span_positions[0])]),
        frames=frames,
        angle_deg=values_out if hyp.kind == "rotation" else None,
        displacement_m=values_out if hyp.kind == "translation" else None,
        interpolated=tuple(bool(x) for x in interpolated), inliers=tuple(bool(x) for x in inliers),
        iou=tuple(float(x) for x in iou), axis_lines_px=lines,
        moving_frames=moving_span(values, obs.span_frames, tol, config.moving_range_fraction), fit=stats,
        confidence=float(np.clip(sol.summary.score, 0.0, 1.0)), method=method, part_boxes_px=boxes)
