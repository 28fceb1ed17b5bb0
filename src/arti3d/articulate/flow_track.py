"""A track explained by its optical flow (flow_fit.py), turned into a :class:`Solution`. Frame: camera, metres.

1. Samples: for every analysed frame p of the track's span whose flow partner q is inside the span, points on a
   regular grid over the part's mask at p (the nearest observed mask for gap frames), people's pixels left
   out, with their camera-compensated flow from p to q.
2. Reference: the observed frame with the largest mask; its plane has the normal of a tricube-weighted local
   fit of the detected normals around it (as the mask fit's) and the detected offset there.
3. :func:`arti3d.articulate.flow_fit.fit_flow` picks rotation or translation and the axis, and integrates the
   per-pair values. Beside its axis, hinge candidates come from the flow's still 2D line, the reference
   outline's still sides and the detector; each rotation candidate is also refitted on the reference plane
   turned about its hinge (``FlowTrackConfig.plane_tilts_deg``, the best-explaining turn kept), since the
   detected normal decides which way a turn moves the pixels. Candidates are ranked by flow agreement plus mask
   IoU; among rotations the reported one also has the stillest hinge, and, where hands hold the part while it
   moves (``hands_at``), a hinge far from them (``hand_lever_min``; else the outline's side farthest from the
   hands). The reported hinge is then tried turned
   within its view plane (``view_turns_deg``), and the reported axis snapped to the room's nearest axis where the
   room's edges give them (``upright_snap_deg``, ``arti3d.upright``), each kept where it explains as much (the
   snap: within ``upright_tolerance``).
4. The result is accepted when the part moves (the values span at least ``min_range_deg`` or
   ``min_range_m``) and the winning model explains at least ``min_explained`` of the flow energy on the part;
   otherwise the track is static and gets no articulation.
5. :func:`continue_by_flow`: a detector loses a part while it still moves (a lid turning edge-on as it shuts,
   a door swinging out of the frame, a drawer front behind the arm that pulls it); an accepted articulation is
   continued over the analysed frames right after (and before) its track in which its part, where the
   articulation puts it at the track's last (first) frame, keeps moving; its values there follow that flow
   about the accepted axis, on the accepted plane.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.articulation import local_linear_smooth
from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.flow_fit import (
    FlowFitResult,
    FlowGradient,
    FlowModel,
    FlowSamples,
    FlowTrackConfig,
    PairFlowLike,
    PairSource,
    best_hinge,
    fit_flow,
    flow_gradient,
    flow_hinge,
    hinge_stillness,
    hinges_in_view_plane,
    model_for_axis,
    translation_in_plane,
)
from arti3d.articulate.hypotheses import Hypothesis, mask_outline_px
from arti3d.articulate.motion_fit import FitSummary, linear_fit
from arti3d.articulate.observations import TrackObservations, with_span
from arti3d.articulate.search import FrameFit, moved_outlines, project_outlines
from arti3d.articulate.solve import Solution, fit_hypothesis, neighbourhood_normal, solve_track
from arti3d.articulate.turned_hinges import EDGE_ON_DEG, hinges_beyond
from arti3d.geometry.axis3d import Axis3D, lift_axis_to_plane
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import polygon_to_mask
from arti3d.geometry.motion import rotation_matrices
from arti3d.geometry.plane import Plane, lift_pixels_to_plane
from arti3d.results import MotionType
from arti3d.upright import RoomAxes

_LOG = logging.getLogger(__name__)

#: The room's axes (camera frame) at an analysed frame, or None where unknown (``arti3d.upright.SceneAxes``).
AxesAt = Callable[[int], RoomAxes | None]
#: The centres of the hands in view (N, 2) at an analysed frame, working pixels, or None where no one looked
#: (``arti3d.occluders.HandFinder``, run on every few analysed frames).
HandsAt = Callable[[int], NDArray[np.float64] | None]

__all__ = ["AxesAt", "FlowTrackFit", "HandsAt", "continue_by_flow", "flow_agreement", "hand_following", "hinge_lever",
           "move_points", "moved_outlines_points", "outline_sides", "solve_track_by_flow", "track_flow_samples"]


@dataclass(frozen=True, slots=True, eq=False)
class FlowTrackFit:
    """A track's flow fit: the raw result, the :class:`Solution` it gives (None when rejected) and why, and the
    (first, last) analysed positions of the main stretch in which the part's pixels move
    (:func:`main_stretch`), and for a rotation the stillness of its hinge (:func:`hinge_stillness`); the flow
    samples it was fitted to; the room's axes at its reference frame (None where unknown)."""

    result: FlowFitResult | None
    solution: Solution | None
    reason: str
    moving_positions: tuple[int, int] | None = None
    hinge_stillness: float | None = None
    samples: FlowSamples | None = None
    room: RoomAxes | None = None
    #: (first, last) analysed positions of the other stretches of moving pairs (not ``moving_positions``), in time
    #: order
    other_stretches: tuple[tuple[int, int], ...] = ()


def _grid_points(mask: NDArray[np.bool_], max_points: int, origin: tuple[int, int]) -> NDArray[np.float64]:
    """Pixel centres (N, 2) of a regular grid over ``mask`` (at most about ``max_points``), image pixels."""
    area = int(mask.sum())
    if area == 0:
        return np.zeros((0, 2))
    step = max(1, math.ceil(math.sqrt(area / max_points)))
    rows, cols = np.nonzero(mask[step // 2::step, step // 2::step])
    uv = np.stack([cols * step + step // 2 + origin[0], rows * step + step // 2 + origin[1]], axis=1)
    return uv.astype(np.float64)


def _textured(pair: PairFlowLike, uv: NDArray[np.float64], min_texture: float) -> NDArray[np.float64]:
    if uv.shape[0] == 0:
        return uv
    texture = pair.texture_at(uv)
    keep = texture >= min_texture
    if keep.sum() < 20:
        keep = texture >= np.quantile(texture, 0.75)
    return uv[keep]


def _eroded(mask: NDArray[np.bool_], width_px: int) -> NDArray[np.bool_]:
    """``mask`` eroded by a (2 width + 1) square (the image outside counts as outside)."""
    kernel = np.ones((2 * width_px + 1, 2 * width_px + 1), np.uint8)
    padded = np.pad(mask.astype(np.uint8), width_px)
    return np.asarray(cv2.erode(padded, kernel)[width_px:-width_px, width_px:-width_px] > 0)


def _outline_band(mask: NDArray[np.bool_], band_frac: float) -> NDArray[np.bool_]:
    """The pixels of ``mask`` within ``band_frac`` of its size (square root of its area) of its outline."""
    width = max(1, round(band_frac * math.sqrt(float(mask.sum()))))
    kernel = np.ones((2 * width + 1, 2 * width + 1), np.uint8)
    padded = np.pad(mask.astype(np.uint8), width)
    inner = cv2.erode(padded, kernel)[width:-width, width:-width] > 0
    return np.asarray(mask & ~inner)


def _grown(mask: NDArray[np.bool_], grow_px: int) -> NDArray[np.bool_]:
    """``mask`` dilated by a (2 grow_px + 1) square."""
    kernel = np.ones((2 * grow_px + 1, 2 * grow_px + 1), np.uint8)
    return np.asarray(cv2.dilate(mask.astype(np.uint8), kernel) > 0)


def _lands_on(mask: NDArray[np.bool_], points_px: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Per point (N, 2), whether it falls on ``mask`` (nearest pixel; points outside the image do not)."""
    cols = np.rint(points_px[:, 0]).astype(np.int64)
    rows = np.rint(points_px[:, 1]).astype(np.int64)
    h, w = mask.shape
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    out = np.zeros(points_px.shape[0], dtype=bool)
    out[inside] = mask[rows[inside], cols[inside]]
    return out


def _surround(obs: TrackObservations, camera: Camera, margin_frac: float) -> tuple[NDArray[np.bool_], tuple[int, int]]:
    """The ring around the union of the track's boxes (``margin_frac`` of its size wide) and its origin."""
    boxes = np.array([d.box_xyxy_px for d in obs.detections], dtype=np.float64)
    x1, y1 = boxes[:, 0].min(), boxes[:, 1].min()
    x2, y2 = boxes[:, 2].max(), boxes[:, 3].max()
    m = max(margin_frac * max(x2 - x1, y2 - y1), 12.0)
    c0, r0 = int(max(0, math.floor(x1 - m))), int(max(0, math.floor(y1 - m)))
    c1, r1 = int(min(camera.width, math.ceil(x2 + m))), int(min(camera.height, math.ceil(y2 + m)))
    ring = np.ones((max(r1 - r0, 1), max(c1 - c0, 1)), dtype=bool)
    ring[max(0, int(y1) - r0):max(0, math.ceil(y2) - r0), max(0, int(x1) - c0):max(0, math.ceil(x2) - c0)] = False
    return ring, (c0, r0)


def _local_camera_motion(pair: PairFlowLike, ring_px: NDArray[np.float64], min_points: int
                         ) -> NDArray[np.float64] | None:
    """Affine (2, 3) fitted with RANSAC on the flow of the surround's points; None when it cannot be."""
    if ring_px.shape[0] < min_points:
        return None
    moved = ring_px + pair.displacement_px(ring_px)
    affine, inliers = cv2.estimateAffine2D(ring_px.astype(np.float32), moved.astype(np.float32),
                                           method=cv2.RANSAC, ransacReprojThreshold=1.0)
    if affine is None or inliers is None or int(inliers.sum()) < min_points:
        return None
    return np.asarray(affine, dtype=np.float64)


def track_flow_samples(obs: TrackObservations, flow: PairSource, camera: Camera,
                       occluders: Sequence[NDArray[np.bool_] | None] | None, max_points: int,
                       surround_frac: float = 0.2, occluder_grow_frac: float = 0.02,
                       min_texture: float = 2.0, corner_texture: float = 20.0, band_frac: float = 0.15,
                       edge_frac: float = 0.01, masks_at: Mapping[int, NDArray[np.bool_]] | None = None,
                       pair_sources: Sequence[int] | None = None) -> FlowSamples:
    """The part's flow over its span relative to its surroundings (step 1 of the module docstring).

    The reference motion is an affine map fitted on the flow of a ring around the union of the track's boxes
    (``surround_frac`` of its size wide; the static body of the cabinet or appliance around a door, the desk
    under a laptop): a hand-held camera's parallax between the part's depth and a farther background is then
    compensated where it matters. The whole frame's background homography is used where the ring has too few
    usable points (a part filling the frame). People's masks are grown by ``occluder_grow_frac`` of the image
    diagonal first: dense flow bleeds a few pixels across a moving arm's outline. They are left out at both frames
    of a pair: a point of the part that a person covers at the later frame (where it was, or where its flow takes
    it) has no match there, and its flow follows the arm (without this, a body passing in front of a still
    dishwasher door made its flow values jump by 22 degrees: synthetic held-out clip 0). Only textured points are kept
    (structure-tensor eigenvalue ``PairFlow.texture`` >= ``min_texture``; the most textured quarter where fewer
    than 20 pass): on a blank screen or a plain door panel the flow is filled in from whatever moves nearby.
    Points come from a band along the part's outline (``band_frac`` of its size wide: its edges carry the
    motion) and, inside it, only from strongly textured spots (eigenvalue >= ``corner_texture``: handles,
    corners): glass, screens and glossy panels reflect whatever moves in front of them, and their flow follows
    the reflection. The mask is first eroded by ``edge_frac`` of the image diagonal: the flow of pixels on the
    outline mixes the part's motion with the background's (the flow's patches straddle the edge). ``masks_at``:
    the part's mask (in ``obs.crop``) at given positions, instead of the nearest observed one; ``pair_sources``:
    the pairs' first positions to sample (default: all of the span).
    """
    first, last = int(obs.span_positions[0]), int(obs.span_positions[-1])
    sources, targets, points, residuals, noise = [], [], [], [], []
    crop = obs.crop
    ring, ring_origin = _surround(obs, camera, surround_frac)
    grow_px = max(1, round(occluder_grow_frac * math.hypot(camera.width, camera.height)))
    edge_px = max(1, round(edge_frac * math.hypot(camera.width, camera.height)))
    rh, rw = ring.shape
    grown: dict[int, NDArray[np.bool_]] = {}  # people's grown masks by position: a pair's later frame is a later
    # pair's first

    def people_at(position: int) -> NDArray[np.bool_] | None:
        if occluders is None or occluders[position] is None:
            return None
        if position not in grown:
            grown[position] = _grown(np.asarray(occluders[position], dtype=bool), grow_px)
        return grown[position]

    for p in range(first, last) if pair_sources is None else pair_sources:
        q = flow.partner(p)
        if q is None or q > last:
            continue
        if masks_at is not None and p in masks_at:
            mask = masks_at[p]
        else:
            mask = obs.masks[int(np.argmin(np.abs(obs.positions - p)))]
        ring_p = ring
        for done in [k for k in grown if k < p]:
            del grown[done]
        full = people_at(p)
        if full is not None:
            mask = mask & ~full[crop.row0:crop.row0 + crop.height, crop.col0:crop.col0 + crop.width]
            ring_p = ring & ~full[ring_origin[1]:ring_origin[1] + rh, ring_origin[0]:ring_origin[0] + rw]
        mask = _eroded(mask, edge_px)
        band = _outline_band(mask, band_frac)
        uv = _grid_points(band, max_points // 2, (crop.col0, crop.row0))
        inner = _grid_points(mask & ~band, max_points, (crop.col0, crop.row0))
        if uv.shape[0] + inner.shape[0] < 8:
            continue
        pair = flow.pair(p, q)
        uv = _textured(pair, uv, min_texture)
        if inner.shape[0]:  # inside the part only its most textured points (corners, handles, edges)
            inner = inner[pair.texture_at(inner) >= corner_texture]
        uv = np.concatenate([uv, inner])
        later = people_at(q)
        if later is not None and uv.shape[0]:
            uv = uv[~(_lands_on(later, uv) | _lands_on(later, uv + pair.displacement_px(uv)))]
        if uv.shape[0] < 8:
            continue
        ring_uv = _textured(pair, _grid_points(ring_p, max_points, ring_origin), min_texture)
        affine = _local_camera_motion(pair, ring_uv, 30)
        if affine is None:
            res = pair.residual_px(uv)
            ring_res = pair.residual_px(ring_uv) if ring_uv.shape[0] else np.zeros((1, 2))
        else:
            res = pair.displacement_px(uv) - (uv @ affine[:, :2].T + affine[:, 2] - uv)
            ring_res = pair.displacement_px(ring_uv) - (ring_uv @ affine[:, :2].T + affine[:, 2] - ring_uv)
        noise.append(float(np.median(np.linalg.norm(ring_res, axis=1))))
        sources.append(p)
        targets.append(q)
        points.append(uv)
        residuals.append(res)
    return FlowSamples(sources=np.array(sources, dtype=np.int64), targets=np.array(targets, dtype=np.int64),
                       points_px=tuple(points), residuals_px=tuple(residuals), noise_px=np.array(noise))


def _reference(obs: TrackObservations, camera: Camera, window: int) -> tuple[int, Plane] | None:
    areas = obs.masks.reshape(obs.masks.shape[0], -1).sum(axis=1)
    order = np.argsort(-areas, kind="stable")
    for k in order:
        det = obs.detections[int(k)]
        if det.plane_normal is None or det.plane_offset_m is None:
            continue
        normal = neighbourhood_normal(obs, int(k), window)
        n = np.asarray(det.plane_normal, dtype=np.float64) if normal is None else normal
        return int(k), Plane.from_normal_offset(n / np.linalg.norm(n), float(det.plane_offset_m))
    return None


def _hypothesis(model: FlowModel, reference_position: int, plane: Plane, outline: NDArray[np.float64],
                outline_m: NDArray[np.float64], radius_m: float, camera: Camera) -> Hypothesis:
    axis = Axis3D.from_point_direction(model.point_m, model.direction)
    return Hypothesis(kind=model.kind, reference_position=reference_position, plane=plane, axis=axis,
                      outline_px=outline, outline_m=outline_m, axis_px=_axis_points(axis, camera, radius_m),
                      direction_source="hinge" if model.kind == "rotation" else "in_plane")


def _flow_solution(model: FlowModel, hyp: Hypothesis, obs: TrackObservations, camera: Camera) -> Solution:
    """The flow model's own solution: its integrated values at the observed frames, relative to the reference."""
    first = int(obs.span_positions[0])
    values = model.values[obs.positions - first] - model.values[hyp.reference_position - first]
    return _solution(hyp, values, _iou(hyp, camera, obs, values), obs)


def _smoothed(hyp: Hypothesis, values: NDArray[np.float64], obs: TrackObservations, camera: Camera,
              window: int) -> Solution:
    """A candidate with its per-frame values smoothed in time (as the output will be), IoU evaluated there."""
    if window > 0 and values.size >= 3:
        values = local_linear_smooth(obs.times, values, np.ones(values.size), window)
    return _solution(hyp, values, _iou(hyp, camera, obs, values), obs)


def _solution(hyp: Hypothesis, values: NDArray[np.float64], iou: NDArray[np.float64], obs: TrackObservations,
              inliers: NDArray[np.bool_] | None = None, score: float = 0.0) -> Solution:
    slope, _, r2 = linear_fit(obs.times, values)
    keep = np.ones(values.size, dtype=bool) if inliers is None else inliers
    summary = FitSummary(inliers=keep, r2=r2, slope=slope, normalised_slope=slope * obs.duration,
                         inlier_fraction=float(keep.mean()), mean_iou=float(np.mean(iou)), score=score, accepted=True,
                         reason="")
    return Solution(hyp, FrameFit(values=values, iou=iou), summary)


def flow_agreement(sol: Solution, obs: TrackObservations, samples: FlowSamples, moving: NDArray[np.bool_],
                   camera: Camera, scale_px: float) -> float:
    """Share of the part's flow on the moving pairs that a solution's own per-frame values predict.

    Each moving pair's points are lifted onto the part's plane at the first frame's value, moved by the change of
    value to the second frame, and projected; ``1 - huber(observed - predicted) / huber(observed)`` with the
    threshold ``scale_px`` (1: the flow is predicted exactly; 0 or less: no better than "nothing moves").
    """
    hyp = sol.hypothesis
    v_src = np.interp(samples.sources, obs.positions, sol.fit.values)
    v_tgt = np.interp(samples.targets, obs.positions, sol.fit.values)
    lost = kept = 0.0
    for i in np.flatnonzero(moving):
        u, r = samples.points_px[i], samples.residuals_px[i]
        if u.shape[0] == 0:
            continue
        before = moved_outlines_points(hyp, camera.rays(u), float(v_src[i]))
        if before is None:
            continue
        after = move_points(hyp, before, float(v_tgt[i] - v_src[i]))
        ok = np.all(np.isfinite(before), axis=1) & (after[:, 2] > 1e-3)
        pred = camera.project(after[ok]) - u[ok]
        lost += _huber(np.linalg.norm(r[ok] - pred, axis=1), scale_px)
        kept += _huber(np.linalg.norm(r[ok], axis=1), scale_px)
    return 1.0 - lost / kept if kept > 0 else 0.0


def _huber(a: NDArray[np.float64], scale: float) -> float:
    return float(np.sum(np.where(a <= scale, 0.5 * a**2, scale * (a - 0.5 * scale))))


def moved_outlines_points(hyp: Hypothesis, rays: NDArray[np.float64], value: float) -> NDArray[np.float64] | None:
    """The points where ``rays`` meet the part's plane once the hypothesis has moved it by ``value``."""
    n0 = hyp.plane.n
    if hyp.kind == "rotation":
        rot = rotation_matrices(hyp.axis.d, [value])[0]
        n = rot @ n0
        offset = float(n @ hyp.axis.p)
    else:
        n = n0
        offset = hyp.plane.offset_m + value * float(hyp.axis.d @ n0)
    if abs(offset) < 1e-9:
        return None
    return Plane.from_normal_offset(n, offset).intersect_rays(rays)


def move_points(hyp: Hypothesis, points_m: NDArray[np.float64], value: float) -> NDArray[np.float64]:
    """Points moved by the hypothesis' motion by ``value`` (radians or metres)."""
    if hyp.kind == "rotation":
        rot = rotation_matrices(hyp.axis.d, [value])[0]
        return np.asarray((points_m - hyp.axis.p) @ rot.T + hyp.axis.p, dtype=np.float64)
    return np.asarray(points_m + value * hyp.axis.d, dtype=np.float64)


def outline_sides(outline_px: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The four sides (x1, y1, x2, y2) of a quadrilateral fitted to a convex outline (image pixels): the
    outline simplified (``cv2.approxPolyDP``) with the smallest tolerance that leaves four corners, else its
    minimum-area rectangle. A door's, lid's or drawer front's outline is a rectangle seen in perspective, its
    hinge one of these sides; an occluded corner or a rounded mask changes the quadrilateral little."""
    pts = np.asarray(outline_px, dtype=np.float32).reshape(-1, 1, 2)
    if pts.shape[0] < 3:
        return []
    size = float(np.linalg.norm(pts.max(axis=(0, 1)) - pts.min(axis=(0, 1))))
    corners = None
    lo, hi = 0.0, 0.5 * size
    for _ in range(20):
        eps = 0.5 * (lo + hi)
        approx = cv2.approxPolyDP(pts, eps, True)
        if approx.shape[0] > 4:
            lo = eps
        else:
            hi = eps
            if approx.shape[0] == 4:
                corners = approx.reshape(4, 2).astype(np.float64)
    if corners is None:
        corners = np.asarray(cv2.boxPoints(cv2.minAreaRect(pts)), dtype=np.float64)
    return [np.concatenate([corners[i], corners[(i + 1) % 4]]) for i in range(4)]


def _line_model(line_px: NDArray[np.float64], samples: FlowSamples, plane: Plane, centroid: NDArray[np.float64],
                reference_position: int, camera: Camera, span_first: int, span_count: int,
                cfg: FlowTrackConfig) -> FlowModel | None:
    """The rotation about a 2D line lifted onto the reference plane, its values fitted to the flow."""
    try:
        axis = lift_axis_to_plane(np.asarray(line_px, dtype=np.float64), plane, camera)
    except ValueError:
        return None
    point = axis.closest_point_to(centroid)
    return model_for_axis("rotation", point, axis.d, samples, plane, reference_position, camera, span_first,
                          span_count, cfg.fit)


def _value_candidates(source: str, note: str, model: FlowModel, hyp: Hypothesis, obs: TrackObservations,
                      camera: Camera, acfg: ArticulationConfig) -> list[tuple[str, str, Solution]]:
    """The two candidates of one axis on one plane, (axis source, values + ``note``, solution): the flow model's
    own values, and values fitted to the masks (smoothed as the output will be)."""
    masked = fit_hypothesis(hyp, camera, obs.evaluator, obs, acfg)
    return [(source, f"flow values{note}", _flow_solution(model, hyp, obs, camera)),
            (source, f"mask values{note}", _smoothed(hyp, masked.fit.values, obs, camera, acfg.smoothing_window))]


def _tilted_plane(plane: Plane, model: FlowModel, tilt_rad: float, camera: Camera, outline: NDArray[np.float64]
                  ) -> tuple[Plane, NDArray[np.float64]] | None:
    """``plane`` turned by ``tilt_rad`` about the rotation ``model``'s hinge, and ``outline`` lifted onto it;
    None where the part would then lie behind the camera or nearly edge-on (its outline's rays within 10 deg
    of the plane)."""
    normal = rotation_matrices(model.direction, [tilt_rad])[0] @ plane.n
    tilted = Plane.from_normal_offset(normal, float(normal @ model.point_m))
    outline_m = _outline_on(tilted, outline, camera)
    return None if outline_m is None else (tilted, outline_m)


def _outline_on(plane: Plane, outline: NDArray[np.float64], camera: Camera) -> NDArray[np.float64] | None:
    """``outline`` (image pixels) lifted onto ``plane``; None where the part would then lie behind the camera or
    nearly edge-on (its outline's rays within 10 deg of the plane)."""
    if plane.offset_m <= 1e-3:
        return None
    rays = camera.rays(outline)
    rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    if float(np.min(np.abs(rays @ plane.n))) < math.sin(math.radians(EDGE_ON_DEG)):
        return None
    outline_m = lift_pixels_to_plane(outline, plane, camera)
    if not np.all(np.isfinite(outline_m)) or float(np.min(outline_m[:, 2])) <= 1e-3:
        return None
    return outline_m


def _best_tilt(model: FlowModel, plane: Plane, outline: NDArray[np.float64], samples: FlowSamples,
               reference_position: int, camera: Camera, span_first: int, span_count: int, cfg: FlowTrackConfig
               ) -> tuple[float, FlowModel, Plane, NDArray[np.float64]] | None:
    """Of the rotation ``model``'s hinge on ``plane`` and on ``plane`` turned about it by each of
    ``cfg.plane_tilts_deg``, the plane on which the turn explains the most flow
    (:func:`arti3d.articulate.flow_fit.best_hinge`): (tilt in degrees, the model fitted there, the
    turned plane, the outline lifted onto it), or None when ``plane`` itself is best."""
    turned = [(tilt, _tilted_plane(plane, model, math.radians(tilt), camera, outline)) for tilt in cfg.plane_tilts_deg]
    options = [(tilt, t) for tilt, t in turned if t is not None]
    if not options:
        return None
    normals = np.stack([plane.n] + [t[0].n for _, t in options])
    best = best_hinge(np.broadcast_to(model.point_m, normals.shape), np.broadcast_to(model.direction, normals.shape),
                      normals, samples, reference_position, camera, cfg.fit)
    if not best:  # None (nothing moves) or 0 (the plane itself)
        return None
    tilt, (tilted_plane, tilted_outline) = options[best - 1]
    tilted = model_for_axis("rotation", model.point_m, model.direction, samples, tilted_plane, reference_position,
                            camera, span_first, span_count, cfg.fit)
    return None if tilted is None else (tilt, tilted, tilted_plane, tilted_outline)


def _preferred_slide(best: Solution, agreements: Sequence[float], c: _FitContext) -> Solution:
    """The translation reported once the type is decided: the best slide within the part's plane (a sliding door
    or window, :func:`arti3d.articulate.flow_fit.translation_in_plane`) where its flow values explain at least
    ``cfg.slide_share`` of the best translation candidate's flow agreement and is not vertical unless ``best`` is
    (``FlowTrackConfig.vertical_slide_deg``); else ``best``."""
    obs, camera, cfg = c.obs, c.camera, c.cfg
    first, count = int(obs.span_positions[0]), obs.span_positions.size
    ref_pos = best.hypothesis.reference_position
    model = translation_in_plane(c.samples, c.plane, c.centroid, ref_pos, camera, first, count, cfg.fit)
    if model is None:
        return best
    sol = _flow_solution(model, _hypothesis(model, ref_pos, c.plane, c.outline, c.outline_m, c.radius, camera), obs,
                         camera)
    if _spread(sol) < cfg.min_range_m:
        return best
    agree = flow_agreement(sol, obs, c.samples, c.result.moving_pairs, camera, c.result.scale_px)
    top = max(agreements, default=0.0)
    _LOG.debug("track %d slide in the plane: flow %.3f of the best translation's %.3f", obs.track.track_id, agree,
               top)
    if _vertical(sol, c) and not _vertical(best, c):  # the vertical prior ranked best above the vertical ones
        return best
    return sol if agree >= cfg.slide_share * top else best


def _kinds_from_gradient(gradient: FlowGradient | None, cfg: FlowTrackConfig) -> tuple[MotionType, ...]:
    """The motion types the flow's magnitude pattern leaves open: a part whose flow grows from a still edge
    (uniformity below ``rotation_uniformity``) rotates, one that moves alike all over (above
    ``translation_uniformity``) translates; in between, or without a gradient, both."""
    if gradient is None:
        return ("rotation", "translation")
    if gradient.uniformity < cfg.rotation_uniformity:
        return ("rotation",)
    if gradient.uniformity > cfg.translation_uniformity:
        return ("translation",)
    return ("rotation", "translation")


def _spread(sol: Solution) -> float:
    return float(np.ptp(sol.fit.values)) if sol.fit.values.size else 0.0


@dataclass(frozen=True, slots=True, eq=False)
class _FitContext:
    """What every flow candidate of one track is built from (``solve_track_by_flow``)."""

    obs: TrackObservations
    samples: FlowSamples
    result: FlowFitResult
    reference_position: int
    plane: Plane
    outline: NDArray[np.float64]
    outline_m: NDArray[np.float64]
    centroid: NDArray[np.float64]
    radius: float
    camera: Camera
    cfg: FlowTrackConfig
    acfg: ArticulationConfig
    room: RoomAxes | None = None
    #: the hands on the part at the frames looked at (``_hands_on_part``), for the hand agreement; None: not used
    hands: list[tuple[int, NDArray[np.float64]]] | None = None
    #: False: the part's plane is borrowed (a motion region's, facing the camera), not detected
    plane_seen: bool = True


def _candidates(c: _FitContext, kinds: tuple[MotionType, ...]) -> list[tuple[str, str, Solution]]:
    """(axis source, values, solution) of every flow candidate of the types ``kinds``: the flow fit's own axes,
    and, for rotations, hinges along the flow's still 2D line and the still sides of the reference outline, each
    also on the plane turned about it (``FlowTrackConfig.plane_tilts_deg``)."""
    obs, samples, cfg, moving = c.obs, c.samples, c.cfg, c.result.moving_pairs
    models = [("flow axis", m) for m in c.result.models if m.kind in kinds]
    lines = []
    if "rotation" in kinds:
        hinge = flow_hinge(samples, moving)
        if hinge is not None:
            lines.append(("2D flow hinge", np.asarray(hinge.line_px, dtype=np.float64)))
        if cfg.outline_sides:  # a side is a hinge candidate only where the flow is still
            for n, side in enumerate(outline_sides(c.outline)):
                still = hinge_stillness(samples, moving, side)
                _LOG.debug("track %d outline side %d %s: still edge %s", obs.track.track_id, n, np.round(side),
                           "none" if still is None else f"{still:.3f}")
                if still is not None and still >= cfg.side_stillness_min:
                    lines.append((f"outline side {n}", side))
    return _model_candidates(c, models + _line_models(c, lines))


def _line_models(c: _FitContext, lines: Sequence[tuple[str, NDArray[np.float64]]]) -> list[tuple[str, FlowModel]]:
    """(source, hinge model) of each 2D hinge line lifted onto the reference plane that gives one."""
    first, count = int(c.obs.span_positions[0]), c.obs.span_positions.size
    models = []
    for source, line in lines:
        model = _line_model(line, c.samples, c.plane, c.centroid, c.reference_position, c.camera, first, count,
                            c.cfg)
        if model is not None:
            models.append((source, model))
    return models


def _model_candidates(c: _FitContext, models: Sequence[tuple[str, FlowModel]]) -> list[tuple[str, str, Solution]]:
    """The candidates of flow models: each model's values, and a rotation's on the plane turned about its hinge."""
    obs, samples, cfg, camera = c.obs, c.samples, c.cfg, c.camera
    first, count, ref_pos = int(obs.span_positions[0]), obs.span_positions.size, c.reference_position
    candidates: list[tuple[str, str, Solution]] = []
    for source, model in models:
        hyp = _hypothesis(model, ref_pos, c.plane, c.outline, c.outline_m, c.radius, camera)
        candidates += _value_candidates(source, "", model, hyp, obs, camera, c.acfg)
        if model.kind == "rotation":  # the same hinge on the plane turned about it (FlowTrackConfig)
            tilted = _best_tilt(model, c.plane, c.outline, samples, ref_pos, camera, first, count, cfg)
            if tilted is not None:
                tilt, tilted_model, turned_plane, turned_outline = tilted
                hyp = _hypothesis(tilted_model, ref_pos, turned_plane, c.outline, turned_outline, c.radius, camera)
                candidates += _value_candidates(source, f", plane turned {tilt:+g} deg", tilted_model, hyp, obs,
                                                camera, c.acfg)
    return candidates


def hinge_lever(line_px: NDArray[np.float64], contacts_px: NDArray[np.float64], outline_px: NDArray[np.float64]
                ) -> float:
    """Where hands hold a part, as a lever about a 2D hinge line: the median distance of the contacts from the line
    over the part's width across it (the spread of its outline's distances from the line; 0: on the hinge, 1: a
    whole width away), clipped to [0, 1]. A hand turns a door, lid or flap from far off its hinge, at a handle, an
    edge or a corner; a hinge through the middle of the part has a lever of half a width at most."""
    a, b = np.asarray(line_px, dtype=np.float64).reshape(2, 2)
    t = b - a
    length = float(np.hypot(*t))
    if length < 1e-9 or contacts_px.shape[0] == 0:
        return 0.0
    n = np.array([-t[1], t[0]]) / length
    across = (np.asarray(outline_px, dtype=np.float64) - a) @ n
    reach = float(np.max(across) - np.min(across))
    return float(np.clip(np.median(np.abs((contacts_px - a) @ n)) / max(reach, 1e-9), 0.0, 1.0))


def _hands_on_part(c: _FitContext, hands_at: HandsAt) -> list[tuple[int, NDArray[np.float64]]]:
    """(position, (K, 2) hand centres in that frame's pixels) of the hands inside the part's box (grown by
    ``FlowTrackConfig.hand_box_grow`` of its size) at the moving pairs' first frames (the first ``hand_max_frames``
    of them that ``hands_at`` looked at), frames without such a hand left out."""
    obs, cfg = c.obs, c.cfg
    found, looked = [], 0
    for p in c.samples.sources[c.result.moving_pairs]:
        if looked >= cfg.hand_max_frames:
            break
        hands = hands_at(int(p))
        if hands is None:
            continue
        looked += 1
        if len(hands) == 0:
            continue
        x1, y1, x2, y2 = obs.detections[int(np.argmin(np.abs(obs.positions - p)))].box_xyxy_px
        gw, gh = cfg.hand_box_grow * max(x2 - x1, 1.0), cfg.hand_box_grow * max(y2 - y1, 1.0)
        on = ((hands[:, 0] >= x1 - gw) & (hands[:, 0] <= x2 + gw) & (hands[:, 1] >= y1 - gh)
              & (hands[:, 1] <= y2 + gh))
        if on.any():
            found.append((int(p), np.asarray(hands[on], dtype=np.float64)))
    return found


def _hand_contacts(c: _FitContext, on_part: list[tuple[int, NDArray[np.float64]]]) -> NDArray[np.float64] | None:
    """The hands on the part while it moves (``_hands_on_part``), in the reference frame's pixels, or None below
    ``FlowTrackConfig.hand_min_contacts``: each placed at the same relative spot of the reference frame's box (the
    box follows the part and the camera; the spot on the part stays)."""
    obs = c.obs
    ref = int(np.argmin(np.abs(obs.positions - c.reference_position)))
    rx1, ry1, rx2, ry2 = obs.detections[ref].box_xyxy_px
    contacts = []
    for p, hands in on_part:
        x1, y1, x2, y2 = obs.detections[int(np.argmin(np.abs(obs.positions - p)))].box_xyxy_px
        su, sv = (hands[:, 0] - x1) / max(x2 - x1, 1.0), (hands[:, 1] - y1) / max(y2 - y1, 1.0)
        contacts += [(rx1 + u * (rx2 - rx1), ry1 + v * (ry2 - ry1)) for u, v in zip(su, sv, strict=True)]
    if len(contacts) < c.cfg.hand_min_contacts:
        return None
    return np.array(contacts, dtype=np.float64)


def hand_following(sol: Solution, on_part: Sequence[tuple[int, NDArray[np.float64]]],
                   positions: NDArray[np.int64], camera: Camera, min_moved_px: float) -> float | None:
    """How well a candidate predicts the hands that hold its part: over each step between successive frames of
    ``on_part`` ((position, (K, 2) hand centres) on the part), every hand at the earlier frame is paired with the
    nearest hand at the later one, its pixel lifted onto the candidate's plane as moved by its value there, moved by
    the change of value and projected; ``1 - sum |observed - predicted| / sum |observed|`` (1: the hands move as
    predicted; 0: no better than "they stay"; negative: worse). ``positions``: the analysed positions of
    ``sol.fit.values``. None where the hands moved less than ``min_moved_px`` in all (pixels)."""
    hyp, values = sol.hypothesis, sol.fit.values
    lost = moved = 0.0
    for (p0, h0), (p1, h1) in zip(on_part[:-1], on_part[1:], strict=True):
        v0, v1 = (float(np.interp(p, positions, values)) for p in (p0, p1))
        nearest = h1[np.argmin(np.linalg.norm(h1[None, :, :] - h0[:, None, :], axis=2), axis=1)]
        before = moved_outlines_points(hyp, camera.rays(h0), v0)
        if before is None:
            continue
        after = move_points(hyp, before, v1 - v0)
        ok = np.all(np.isfinite(before), axis=1) & (after[:, 2] > 1e-3)
        if not ok.any():
            continue
        predicted = camera.project(after[ok])
        lost += float(np.sum(np.linalg.norm(nearest[ok] - predicted, axis=1)))
        moved += float(np.sum(np.linalg.norm(nearest[ok] - h0[ok], axis=1)))
    if moved < min_moved_px:
        return None
    return 1.0 - lost / moved


def _held_rotations(c: _FitContext, rotations: list[tuple[float, float, float, Solution]],
                    contacts: NDArray[np.float64], stillness_of: dict[str, float]
                    ) -> list[tuple[float, float, float, Solution]]:
    """The rotation candidates whose hinge lies far enough from the hands that move the part (lever at least
    ``FlowTrackConfig.hand_lever_min``); where none does, the candidates of the outline's side farthest from the
    hands (its flow may be anything: a plain panel's, or a camera's that moves with the hand); where those fail
    too, all of ``rotations``."""
    cfg, tid = c.cfg, c.obs.track.track_id
    held = [item for item in rotations
            if hinge_lever(item[3].hypothesis.axis_px, contacts, c.outline) >= cfg.hand_lever_min]
    if held:
        return held
    sides = outline_sides(c.outline)
    far = max(range(len(sides)), key=lambda n: hinge_lever(sides[n], contacts, c.outline))
    models = _line_models(c, [(f"outline side {far}, far from the hands", sides[far])])
    extra = _scored(c, _model_candidates(c, models), ("rotation",), stillness_of)
    held = [item for item in extra
            if hinge_lever(item[3].hypothesis.axis_px, contacts, c.outline) >= cfg.hand_lever_min]
    _LOG.debug("track %d: every hinge lies under the hands (%d contacts); outline side %d, far from them: %d "
               "candidates", tid, contacts.shape[0], far, len(held))
    return held or rotations


def _up(c: _FitContext) -> NDArray[np.float64]:
    """The room's up direction where known, else the camera's y axis (camera frame)."""
    return np.array([0.0, 1.0, 0.0]) if c.room is None else np.asarray(c.room.up, dtype=np.float64)


def _vertical(sol: Solution, c: _FitContext) -> bool:
    """Whether a candidate is a translation along the vertical (within ``FlowTrackConfig.vertical_slide_deg`` of
    the room's up direction where known, else of the camera's y axis)."""
    hyp, cfg = sol.hypothesis, c.cfg
    if hyp.kind != "translation" or cfg.vertical_slide_deg <= 0:
        return False
    d = np.asarray(hyp.axis.d, dtype=np.float64)
    up = _up(c)
    off_vertical = math.acos(min(1.0, abs(float(d @ up)) / max(float(np.linalg.norm(d)), 1e-12)))
    return off_vertical < math.radians(cfg.vertical_slide_deg)


def _reported_slide(scored: Sequence[tuple[float, float, float, Solution]], c: _FitContext
                    ) -> tuple[Solution, Solution] | None:
    """(the best of the ``scored`` candidates, the slide reported for it: ``_preferred_slide``) where that best
    is a translation; else None."""
    if not scored:
        return None
    best = max(scored, key=lambda item: item[0])[3]
    if best.hypothesis.kind != "translation":
        return None
    return best, _preferred_slide(best, [item[1] for item in scored if item[3].hypothesis.kind == "translation"], c)


def _across(slide: Solution, c: _FitContext) -> bool:
    """Whether the translation ``slide`` runs within ``FlowTrackConfig.across_slide_deg`` of the part's plane: a
    slide across the view."""
    d = np.asarray(slide.hypothesis.axis.d, dtype=np.float64)
    out_of_plane = abs(float(d @ c.plane.n)) / max(float(np.linalg.norm(d)), 1e-12)
    return out_of_plane < math.sin(math.radians(c.cfg.across_slide_deg))


def _beyond_candidates(c: _FitContext) -> list[tuple[str, str, Solution]]:
    """Rotation candidates of a part whose plane is borrowed, about hinges beyond it (``turned_hinges``): of the
    hinges along the room's up (the camera's y axis where unknown) and across it, in the borrowed plane, at
    offsets up to ``FlowTrackConfig.beyond_reach`` of the part's radius on either side, each on the plane turned
    about it by each of ``beyond_tilts_deg``, the one per direction whose turn explains the most flow, refitted."""
    obs, cfg, camera, n = c.obs, c.cfg, c.camera, c.plane.n
    up = _up(c)
    upright = up - float(up @ n) * n
    if float(np.linalg.norm(upright)) < 1e-6:
        return []
    upright /= np.linalg.norm(upright)
    first, count, ref_pos = int(obs.span_positions[0]), obs.span_positions.size, c.reference_position
    rays = camera.rays(c.outline)
    tilts_rad = [math.radians(t) for t in cfg.beyond_tilts_deg]
    candidates: list[tuple[str, str, Solution]] = []
    for name, d in (("upright", upright), ("level", np.cross(n, upright))):
        points, dirs, normals, tilts = hinges_beyond(c.plane, c.centroid, c.radius, d, cfg.beyond_reach,
                                                     cfg.beyond_steps, tilts_rad, rays)
        best = best_hinge(points, dirs, normals, c.samples, ref_pos, camera, cfg.fit) if len(points) else None
        if best is None:
            _LOG.debug("track %d: no %s hinge beyond it (%d on planes it is not edge-on to)", obs.track.track_id,
                       name, len(points))
            continue
        turned = Plane.from_normal_offset(normals[best], float(normals[best] @ points[best]))
        outline_m = _outline_on(turned, c.outline, camera)
        model = model_for_axis("rotation", points[best], dirs[best], c.samples, turned, ref_pos, camera, first, count,
                               cfg.fit)
        _LOG.debug("track %d: %s hinge beyond it, %.2f radii from its centroid, plane turned %+.0f deg: %s",
                   obs.track.track_id, name, float(np.linalg.norm(points[best] - c.centroid)) / max(c.radius, 1e-9),
                   math.degrees(tilts[best]), "no fit" if model is None or outline_m is None
                   else f"explains {model.explained:.3f}")
        if outline_m is None or model is None:
            continue
        hyp = _hypothesis(model, ref_pos, turned, c.outline, outline_m, c.radius, camera)
        candidates += _value_candidates(f"{name} hinge beyond", f", plane turned {math.degrees(tilts[best]):+.0f} deg",
                                        model, hyp, obs, camera, c.acfg)
    return candidates


def _scored(c: _FitContext, candidates: Sequence[tuple[str, str, Solution]], kinds: tuple[MotionType, ...],
            stillness_of: dict[str, float]) -> list[tuple[float, float, float, Solution]]:
    """(ranking score, flow agreement, hinge stillness, solution) of the candidates of the types ``kinds`` that move
    the part: score = flow agreement + ``mask_weight`` x mean mask IoU, lowered by ``vertical_slide_penalty`` for
    a translation along the vertical (``_vertical``). ``stillness_of`` caches the stillness per axis source (its
    candidates share one hinge line)."""
    obs, samples, cfg, moving = c.obs, c.samples, c.cfg, c.result.moving_pairs
    scored = []
    for source, values_from, sol in candidates:
        if sol.hypothesis.kind not in kinds:
            continue
        limit = math.radians(cfg.min_range_deg) if sol.hypothesis.kind == "rotation" else cfg.min_range_m
        if _spread(sol) < limit:
            continue
        agree = flow_agreement(sol, obs, samples, moving, c.camera, c.result.scale_px)
        iou = float(np.clip(np.mean(sol.fit.iou), 0.0, 1.0))
        still = 0.0
        if sol.hypothesis.kind == "rotation" and cfg.still_edge_weight > 0:
            if source not in stillness_of:
                stillness_of[source] = hinge_stillness(
                    samples, moving, np.asarray(sol.hypothesis.axis_px, dtype=np.float64)) or 0.0
            still = stillness_of[source]
        vertical = _vertical(sol, c)
        _LOG.debug("track %d candidate %s (%s, %s): flow %.3f, mask IoU %.3f, still edge %.3f, range %.3f%s",
                   obs.track.track_id, sol.hypothesis.kind, source, values_from, agree, iou, still, _spread(sol),
                   ", vertical" if vertical else "")
        total = (agree + cfg.mask_weight * iou) * (1.0 - cfg.vertical_slide_penalty if vertical else 1.0)
        hands = _hand_term(c, sol)
        if hands:
            _LOG.debug("track %d   hand term %.3f", obs.track.track_id, hands)
        scored.append((total + hands, agree, still, sol))
    return scored


def _hand_term(c: _FitContext, sol: Solution) -> float:
    """What the hands add to a rotation candidate's ranking score: ``FlowTrackConfig.hand_follow_weight`` times
    its ``hand_following`` clipped to [-1, 1], where the context carries the hands on the part; else 0."""
    if c.hands is None or sol.hypothesis.kind != "rotation" or c.cfg.hand_follow_weight <= 0:
        return 0.0
    min_moved = c.cfg.hand_follow_min_frac * max(c.camera.width, c.camera.height)
    follow = hand_following(sol, c.hands, c.obs.positions, c.camera, min_moved)
    return 0.0 if follow is None else c.cfg.hand_follow_weight * float(np.clip(follow, -1.0, 1.0))


def _refit_candidates(c: _FitContext, kind: MotionType, point_m: NDArray[np.float64],
                      direction: NDArray[np.float64], plane: Plane, outline_px: NDArray[np.float64],
                      reference_position: int, source: str, note: str) -> list[tuple[str, str, Solution]]:
    """The two value candidates (:func:`_value_candidates`) of the axis through ``point_m`` along ``direction`` on
    ``plane``, its values fitted to the flow; none where the outline cannot lie on that plane or nothing moves."""
    outline_m = _outline_on(plane, outline_px, c.camera)
    if outline_m is None:
        return []
    first, count = int(c.obs.span_positions[0]), c.obs.span_positions.size
    model = model_for_axis(kind, point_m, direction, c.samples, plane, reference_position, c.camera, first, count,
                           c.cfg.fit)
    if model is None:
        return []
    hyp = _hypothesis(model, reference_position, plane, outline_px, outline_m, c.radius, c.camera)
    return _value_candidates(source, note, model, hyp, c.obs, c.camera, c.acfg)


def _turned_in_view(best: Solution, score: float, c: _FitContext) -> Solution:
    """The reported rotation, or its hinge turned within its view plane (``FlowTrackConfig.view_turns_deg``) where
    the best-explaining turn, refitted, ranks above it (``score``: its ranking score)."""
    hyp, cfg, camera = best.hypothesis, c.cfg, c.camera
    turns = [math.radians(t) for t in cfg.view_turns_deg]
    points, directions, normals = hinges_in_view_plane(hyp.axis.p, hyp.axis.d, hyp.plane.n, turns)
    k = best_hinge(points, directions, normals, c.samples, c.reference_position, camera, cfg.fit)
    if not k:  # None (nothing moves) or 0 (the hinge itself)
        return best
    plane = Plane.from_normal_offset(normals[k], float(normals[k] @ points[k]))
    note = f", turned {cfg.view_turns_deg[k - 1]:+g} deg in its view plane"
    scored = _scored(c, _refit_candidates(c, "rotation", points[k], directions[k], plane, c.outline,
                                          c.reference_position, "reported hinge", note), ("rotation",), {})
    if not scored:
        return best
    top = max(scored, key=lambda item: item[0])
    return top[3] if top[0] > score else best


def _upright_axes(kind: MotionType, direction: NDArray[np.float64], normal: NDArray[np.float64], room: RoomAxes
                  ) -> list[list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]]:
    """Groups, in order of preference, of (name, unit direction, unit plane normal) of the upright axes an axis on
    a plane of ``normal`` may snap to (``FlowTrackConfig.upright_snap_deg``): first the room's own axes (a hinge
    along the vertical or along one of the room's horizontal axes, its plane turned about it to hold it: a door
    hangs vertically, a cabinet's flap or an oven door turns about an edge along the room; a slide along one of
    the room's horizontal axes: drawers and sliding doors run along their cabinets and walls); then, without the
    room's horizontal axes, or for a part set askew (a laptop turned on its desk), a hinge along its plane's
    horizontal or a slide along its own horizontal share (the plane kept)."""
    up = room.up
    horizontal = [] if room.horizontal is None else [("a room axis", h, normal) for h in room.horizontal]
    if kind == "rotation":
        room_axes = [("the vertical", up, normal)] + horizontal
        fallback = [("its plane's horizontal", np.cross(normal, up), normal)]
    else:
        room_axes = horizontal
        fallback = [("the horizontal", direction - float(direction @ up) * up, normal)]
    groups = []
    for group in (room_axes, fallback):
        options = []
        for name, d, n in group:
            if float(np.linalg.norm(d)) <= 1e-6:  # no such direction (a plane facing straight up or down)
                continue
            d = d / float(np.linalg.norm(d))
            n = n - float(n @ d) * d if kind == "rotation" else n  # the plane turned about the hinge to hold it
            if float(np.linalg.norm(n)) > 1e-6:
                options.append((name, d, n / float(np.linalg.norm(n))))
        if options:
            groups.append(options)
    return groups


def _snap_candidates(best: Solution, c: _FitContext, options: Sequence[tuple[str, NDArray[np.float64],
                                                                                NDArray[np.float64]]],
                     own_plane: Plane) -> list[tuple[str, str, Solution]]:
    """The candidates of ``best``'s axis snapped to the nearest of ``options`` within ``upright_snap_deg`` (through
    the same point, its plane's normal from the option, values refitted), or none."""
    cfg, hyp = c.cfg, best.hypothesis
    d = np.asarray(hyp.axis.d, dtype=np.float64) / float(np.linalg.norm(hyp.axis.d))
    name, target, normal = max(options, key=lambda item: abs(float(item[1] @ d)))
    off_deg = math.degrees(math.acos(min(1.0, abs(float(target @ d)))))
    if off_deg > cfg.upright_snap_deg or off_deg < 0.5:
        return []
    target = target if float(target @ d) > 0 else -target
    normal = normal if float(normal @ own_plane.n) > 0 else -normal
    plane = Plane.from_normal_offset(normal, float(normal @ hyp.axis.p)) if hyp.kind == "rotation" else own_plane
    note = f", snapped {off_deg:.1f} deg to {name}{'' if own_plane is hyp.plane else ' from the detected plane'}"
    return _refit_candidates(c, hyp.kind, hyp.axis.p, target, plane, hyp.outline_px, hyp.reference_position,
                             "upright", note)


def _snapped_upright(best: Solution, c: _FitContext) -> Solution:
    """The reported solution, or its axis snapped to the nearest upright direction where that explains nearly as
    much (``FlowTrackConfig.upright_snap_deg``, ``upright_tolerance``; the room's axes ``c.room``, see
    :func:`_upright_axes` for the order in which they are tried). The snap is tried from the reported axis' plane
    and from the detected one (a plane turned about the hinge, ``plane_tilts_deg``, may have won with the hinge
    off the vertical)."""
    cfg, hyp, room = c.cfg, best.hypothesis, c.room
    if room is None or cfg.upright_snap_deg <= 0:
        return best
    d = np.asarray(hyp.axis.d, dtype=np.float64) / float(np.linalg.norm(hyp.axis.d))
    planes = [hyp.plane] if np.allclose(hyp.plane.n, c.plane.n) else [hyp.plane, c.plane]
    own = _scored(c, [("reported axis", "its values", best)], (hyp.kind,), {})
    if not own:
        return best
    groups_on = [(plane, _upright_axes(hyp.kind, d, np.asarray(plane.n, dtype=np.float64), room)) for plane in planes]
    for k in range(2):
        candidates: list[tuple[str, str, Solution]] = []
        for plane, groups in groups_on:
            if k < len(groups):
                candidates += _snap_candidates(best, c, groups[k], plane)
        scored = _scored(c, candidates, (hyp.kind,), {})
        if not scored:
            continue
        top = max(scored, key=lambda item: item[0])
        # the slack is a share of the flow and mask score only: the hands' agreement is not traded for the prior
        slack = cfg.upright_tolerance * abs(own[0][0] - _hand_term(c, best))
        if top[0] >= own[0][0] - slack:
            _LOG.debug("track %d: the axis snapped upright (score %.3f against %.3f)", c.obs.track.track_id, top[0],
                       own[0][0])
            return top[3]
    return best


def solve_track_by_flow(obs: TrackObservations, flow: PairSource, camera: Camera,
                        occluders: Sequence[NDArray[np.bool_] | None] | None,
                        config: FlowTrackConfig | None = None,
                        articulation: ArticulationConfig | None = None,
                        min_moving_pairs: int | None = None,
                        axes_at: AxesAt | None = None, hands_at: HandsAt | None = None,
                        plane_seen: bool = True) -> FlowTrackFit:
    """Explain a track by the flow of its pixels and its masks (see the module docstring); ``min_moving_pairs``
    overrides ``config.min_moving_pairs``; ``axes_at``: the room's axes (camera frame) at an analysed frame, or
    None where unknown (``arti3d.upright.SceneAxes``; ``FlowTrackConfig.upright_snap_deg``); ``hands_at``: the
    hands in view at an analysed frame (the reported hinge lies far from the hands that move the part;
    ``FlowTrackConfig.hand_lever_min``); ``plane_seen`` False: the track's plane is borrowed, not detected (a motion
    region's): a slide across the view on it is also tried as a turn about a hinge beyond it
    (``FlowTrackConfig.across_slide_deg``), and a translation keeps its own direction (a motion region's slide is
    mostly an arm, a tool or parallax, to which the room's axes say nothing)."""
    cfg = config or FlowTrackConfig()
    min_moving_pairs = cfg.min_moving_pairs if min_moving_pairs is None else min_moving_pairs
    acfg = articulation or ArticulationConfig()
    ref = _reference(obs, camera, cfg.normal_window)
    if ref is None:
        return FlowTrackFit(None, None, "no detection with a plane")
    k, plane = ref
    outline = mask_outline_px(obs.masks[k], (obs.crop.col0, obs.crop.row0))
    if outline is None:
        return FlowTrackFit(None, None, "empty reference mask")
    outline_m = lift_pixels_to_plane(outline, plane, camera)
    if not np.all(np.isfinite(outline_m)):
        return FlowTrackFit(None, None, "reference plane edge-on")
    centroid = outline_m.mean(axis=0)
    radius = float(np.max(np.linalg.norm(outline_m - centroid, axis=1)))
    samples = track_flow_samples(obs, flow, camera, occluders, cfg.fit.max_points)
    first = int(obs.span_positions[0])
    ref_pos = int(obs.positions[k])
    result = fit_flow(samples, plane, centroid, radius, camera, first, obs.span_positions.size, ref_pos, cfg.fit)
    if result is None:
        return FlowTrackFit(None, None, "static: no pair moves")
    moving = result.moving_pairs
    if int(moving.sum()) < min_moving_pairs:
        return FlowTrackFit(result, None, f"static: {int(moving.sum())} moving pairs")
    gradient = flow_gradient(samples, moving)
    kinds = _kinds_from_gradient(gradient, cfg)
    room = None if axes_at is None else axes_at(ref_pos)
    context = _FitContext(obs, samples, result, ref_pos, plane, outline, outline_m, centroid, radius, camera, cfg,
                          acfg, room, plane_seen=plane_seen)
    detected = solve_track(obs, camera, acfg)
    from_detector = [] if detected is None else [("detector axis", "mask values", _smoothed(
        detected.hypothesis, detected.fit.values, obs, camera, acfg.smoothing_window))]
    stillness_of: dict[str, float] = {}
    scored = _scored(context, _candidates(context, kinds) + from_detector, kinds, stillness_of)
    tried_rotations = "rotation" in kinds
    if kinds == ("translation",) and scored and _vertical(max(scored, key=lambda item: item[0])[3], context):
        # the flow moves alike all over the part, but along the vertical: a horizontal hinge beyond it
        # (an oven door's fast-moving share, a lid) explains that as well, and parts seldom slide vertically
        _LOG.debug("track %d: the best translation is vertical; rotations are tried too", obs.track.track_id)
        scored += _scored(context, _candidates(context, ("rotation",)) + from_detector, ("rotation",), stillness_of)
        tried_rotations = True
    # (the best translation, the slide reported for it), once: the type decided below reports the same
    reported = _reported_slide(scored, context) if not plane_seen and cfg.across_slide_deg > 0 else None
    if reported is not None and _across(reported[1], context):
        # on a borrowed plane facing the camera, a flow running alike across the view is a slide there, and as well
        # the fast-moving share of a door turning about a hinge beyond it, on a plane turned away from the camera
        _LOG.debug("track %d: its slide runs across the view on a borrowed plane; translations rank %.0f %% lower, "
                   "and rotations about hinges beyond it are tried", obs.track.track_id,
                   100 * cfg.across_slide_penalty)
        scored = [(total * (1.0 - cfg.across_slide_penalty) if sol.hypothesis.kind == "translation" else total,
                   agree, still, sol) for total, agree, still, sol in scored]
        extra = _beyond_candidates(context)
        if not tried_rotations:
            extra += _candidates(context, ("rotation",))
        scored += _scored(context, extra, ("rotation",), stillness_of)
    if not scored:
        return FlowTrackFit(result, None, "static: no candidate moves the part")
    scored.sort(key=lambda item: -item[0])
    total, agree, _, best = scored[0]
    if agree < cfg.min_explained:
        return FlowTrackFit(result, None, f"the best candidate predicts {agree:.2f} of the flow")
    others = [t for t, _, _, sol in scored if sol.hypothesis.kind != best.hypothesis.kind]
    lead = float(np.clip((total - max(others)) / max(total, 1e-9), 0.0, 1.0)) if others else 1.0
    evidence = 1.0 - math.exp(-float(moving.sum()) / cfg.evidence_pairs)
    confidence = float(np.clip(agree * (0.5 + 0.5 * lead) * evidence, 0.0, 1.0))
    stillness = None
    if best.hypothesis.kind == "translation" and cfg.slide_share < 1.0:
        best = reported[1] if reported is not None and reported[0] is best else _preferred_slide(
            best, [item[1] for item in scored if item[3].hypothesis.kind == "translation"], context)
    if best.hypothesis.kind == "rotation":
        # the type (and the confidence in it) is decided; the hinge reported is the rotation whose axis line is
        # also the stillest, and far from the hands that turn the part
        rotations = [item for item in scored if item[3].hypothesis.kind == "rotation"]
        on_part = [] if hands_at is None else _hands_on_part(context, hands_at)
        contacts = _hand_contacts(context, on_part) if on_part else None
        _LOG.debug("track %d: %s hand contacts while it moves", obs.track.track_id,
                   "no" if contacts is None else contacts.shape[0])
        if len(on_part) >= 2 and cfg.hand_follow_weight > 0:  # a hand that holds the part moves with it
            context = dataclasses.replace(context, hands=on_part)
            rotations = [(total + _hand_term(context, sol), agree, still, sol)
                         for total, agree, still, sol in rotations]
        if contacts is not None:  # a hand turns a part from far off its hinge
            rotations = _held_rotations(context, rotations, contacts, stillness_of)
        chosen = max(rotations, key=lambda item: item[0] + cfg.still_edge_weight * item[2])
        best = chosen[3]
        if cfg.still_edge_weight > 0:
            stillness = chosen[2]
            if cfg.view_turns_deg:
                best = _turned_in_view(best, chosen[0], context)
    if plane_seen or best.hypothesis.kind == "rotation":
        best = _snapped_upright(best, context)
    final = _solution(best.hypothesis, best.fit.values, best.fit.iou, obs, score=confidence)
    stretches = moving_stretches(samples, moving, flow_gap_positions(obs, cfg))
    main = main_stretch(stretches)
    return FlowTrackFit(result, final, "", main, stillness, samples, room,
                        tuple((a, b) for a, b, _ in stretches if (a, b) != main))


def flow_gap_positions(obs: TrackObservations, cfg: FlowTrackConfig) -> int:
    """``cfg.stretch_gap_s`` in analysed frames (from the track's own frame spacing)."""
    if obs.time_unit != "s" or obs.span_times.size < 2:
        return max(1, round(cfg.stretch_gap_s * 30.0))
    step = float(np.median(np.diff(obs.span_times)))
    return max(1, round(cfg.stretch_gap_s / step)) if step > 0 else 1


def moving_stretches(samples: FlowSamples, moving: NDArray[np.bool_], gap: int) -> list[tuple[int, int, float]]:
    """(first, last, total flow px) of every stretch of moving pairs (pairs closer than ``gap`` positions
    joined), in time order: analysed positions and the sum of the pairs' mean flow magnitudes."""
    index = np.flatnonzero(moving)
    if index.size == 0:
        return []
    flow_px = samples.mean_flow_px
    runs: list[list[int]] = [[int(index[0])]]
    for i in index[1:]:
        if samples.sources[i] - samples.targets[runs[-1][-1]] <= gap:
            runs[-1].append(int(i))
        else:
            runs.append([int(i)])
    return [(int(samples.sources[run[0]]), int(samples.targets[run[-1]]), float(sum(flow_px[run]))) for run in runs]


def main_stretch(stretches: Sequence[tuple[int, int, float]]) -> tuple[int, int] | None:
    """(first, last) of the stretch (:func:`moving_stretches`) whose flow is largest in total: the part's motion,
    without isolated glitches elsewhere; None without any."""
    if not stretches:
        return None
    best = max(stretches, key=lambda run: run[2])
    return best[0], best[1]


def _axis_points(axis: Axis3D, camera: Camera, radius_m: float) -> NDArray[np.float64]:
    ends = np.stack([axis.p - radius_m * axis.d, axis.p + radius_m * axis.d])
    return np.asarray(camera.project(ends), dtype=np.float64)


def _iou(hyp: Hypothesis, camera: Camera, obs: TrackObservations, values: NDArray[np.float64]) -> NDArray[np.float64]:
    polygons = project_outlines(camera, moved_outlines(hyp, values))
    return np.asarray(obs.evaluator.per_frame(polygons[:, None]), dtype=np.float64)[:, 0]


def _subset(samples: FlowSamples, keep: NDArray[np.int64]) -> FlowSamples:
    """The pairs ``keep`` (indices) of ``samples``."""
    return FlowSamples(sources=samples.sources[keep], targets=samples.targets[keep],
                       points_px=tuple(samples.points_px[i] for i in keep),
                       residuals_px=tuple(samples.residuals_px[i] for i in keep),
                       noise_px=None if samples.noise_px is None else samples.noise_px[keep])


def _concatenated(a: FlowSamples, b: FlowSamples) -> FlowSamples:
    """The pairs of ``a`` and ``b``, ordered by first position."""
    sources = np.concatenate([a.sources, b.sources])
    order = np.argsort(sources, kind="stable")
    points, residuals = a.points_px + b.points_px, a.residuals_px + b.residuals_px
    noise = None if a.noise_px is None or b.noise_px is None else np.concatenate([a.noise_px, b.noise_px])[order]
    return FlowSamples(sources=sources[order], targets=np.concatenate([a.targets, b.targets])[order],
                       points_px=tuple(points[i] for i in order), residuals_px=tuple(residuals[i] for i in order),
                       noise_px=noise)


def _pairs_within(samples: FlowSamples, first: int, last: int) -> FlowSamples:
    """The pairs of ``samples`` from and to positions in ``first``..``last``."""
    return _subset(samples, np.flatnonzero((samples.sources >= first) & (samples.targets <= last)))


def _model_mask(hyp: Hypothesis, value: float, obs: TrackObservations, camera: Camera) -> NDArray[np.bool_]:
    """The part's mask (in ``obs.crop``) where ``hyp`` puts it at ``value``; empty where it cannot be drawn."""
    crop = obs.crop
    polygon = project_outlines(camera, moved_outlines(hyp, np.array([value]))[0])
    if not np.all(np.isfinite(polygon)):
        return np.zeros((crop.height, crop.width), dtype=bool)
    return polygon_to_mask(polygon - np.array([crop.col0, crop.row0]), crop.height, crop.width)


def continue_by_flow(obs: TrackObservations, sol: Solution, samples: FlowSamples, flow: PairSource, camera: Camera,
                     occluders: Sequence[NDArray[np.bool_] | None] | None, span_frame_indices: NDArray[np.int64],
                     timestamps_s: Sequence[float] | None, config: FlowTrackConfig | None = None, *,
                     before: bool = True, after: bool = True) -> tuple[TrackObservations, Solution] | None:
    """``obs`` and ``sol`` continued over the analysed frames just beyond the track in which its part keeps moving
    (step 5 of the module docstring); None when it moves in none of them.

    Up to ``config.continue_frames`` analysed frames after the track's last frame (``after``) and before its first
    (``before``) are tried, the part's region there being where ``sol`` puts it at that last (first) frame; the
    continuation stops at the first pair in which that region is still (:meth:`FlowSamples.moving` with
    ``FlowFitConfig.still_flow_px`` and ``still_noise_factor``: the test by which the flow fit itself holds a
    pair's value).
    :func:`model_for_axis` about the solution's own axis, on its plane, over the continued span gives the values
    there (``Solution.span_values``).
    """
    cfg = config or FlowTrackConfig()
    if cfg.continue_frames <= 0:
        return None
    hyp = sol.hypothesis
    first, last = int(obs.span_positions[0]), int(obs.span_positions[-1])
    wide = with_span(obs, first - cfg.continue_frames, last + cfg.continue_frames, span_frame_indices, timestamps_s)
    lo, hi = int(wide.span_positions[0]), int(wide.span_positions[-1])
    masks: dict[int, NDArray[np.bool_]] = {}
    if before:
        start_mask = _model_mask(hyp, float(sol.fit.values[0]), obs, camera)
        masks.update({p: start_mask for p in range(lo, first)})
    if after:
        end_mask = _model_mask(hyp, float(sol.fit.values[-1]), obs, camera)
        masks.update({p: end_mask for p in range(last, hi)})
    if not masks:
        return None
    # the track's own pairs are its fit's (all inside the track); only the pairs reaching beyond it are sampled
    # here (pairs from the track's last frames whose partner is beyond it bridge into the continuation)
    sources = (list(range(lo, first)) if before else []) + (
        list(range(max(first, last - cfg.continue_frames), hi)) if after else [])
    extra = track_flow_samples(wide, flow, camera, occluders, cfg.fit.max_points, masks_at=masks,
                               pair_sources=sources)
    extra_keep = np.flatnonzero((extra.sources < first) | (extra.targets > last))
    samples = _concatenated(samples, _subset(extra, extra_keep))
    moving = samples.moving(cfg.fit.still_flow_px, cfg.fit.still_noise_factor)
    forward = {int(p): (int(q), bool(m)) for p, q, m in zip(samples.sources, samples.targets, moving, strict=True)}
    backward = {int(q): (int(p), bool(m)) for p, q, m in zip(samples.sources, samples.targets, moving, strict=True)}
    end = last
    while after and end in forward and forward[end][1]:
        end = forward[end][0]
    start = first
    while before and start in backward and backward[start][1]:
        start = backward[start][0]
    if start == first and end == last:
        return None
    model = model_for_axis(hyp.kind, hyp.axis.p, hyp.axis.d, _pairs_within(samples, start, end), hyp.plane,
                           hyp.reference_position, camera, start, end - start + 1, cfg.fit)
    if model is None:
        return None
    _LOG.debug("track %d continued by its flow over positions %d-%d (track %d-%d)", obs.track.track_id, start, end,
               first, last)
    values = model.values - model.values[hyp.reference_position - start]
    return (with_span(obs, start, end, span_frame_indices, timestamps_s),
            dataclasses.replace(sol, span_values=values))
