"""A track explained by its optical flow (flow_fit.py), turned into a :class:`Solution`. Frame: camera, metres.

1. Samples: for every analysed frame p of the track's span whose flow partner q is inside the span, points on a
   regular grid over the part's mask at p (the nearest observed mask for gap frames), people's pixels left
   out, with their camera-compensated flow from p to q.
2. Reference: the observed frame with the largest mask; its plane has the normal of a tricube-weighted local
   fit of the detected normals around it (as the mask fit's) and the detected offset there.
3. :func:`arti3d.articulate.flow_fit.fit_flow` picks rotation or translation and the axis, and integrates the
   per-pair values.
4. The result is accepted when the part moves (the values span at least ``min_range_deg`` or
   ``min_range_m``) and the winning model explains at least ``min_explained`` of the flow energy on the part;
   otherwise the track is static and gets no articulation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.flow_fit import (
    FlowFitResult,
    FlowSamples,
    FlowTrackConfig,
    PairFlowLike,
    PairSource,
    fit_flow,
)
from arti3d.articulate.hypotheses import Hypothesis, mask_outline_px
from arti3d.articulate.motion_fit import FitSummary, linear_fit
from arti3d.articulate.observations import TrackObservations
from arti3d.articulate.search import FrameFit, moved_outlines, project_outlines
from arti3d.articulate.solve import Solution, neighbourhood_normal
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.camera import Camera
from arti3d.geometry.plane import Plane, lift_pixels_to_plane

__all__ = ["FlowTrackFit", "solve_track_by_flow", "track_flow_samples"]


@dataclass(frozen=True, slots=True, eq=False)
class FlowTrackFit:
    """A track's flow fit: the raw result, the :class:`Solution` it gives (None when rejected) and why."""

    result: FlowFitResult | None
    solution: Solution | None
    reason: str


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
                       min_texture: float = 2.0, corner_texture: float = 20.0, band_frac: float = 0.15) -> FlowSamples:
    """The part's flow over its span relative to its surroundings (step 1 of the module docstring).

    The reference motion is an affine map fitted on the flow of a ring around the union of the track's boxes
    (``surround_frac`` of its size wide; the static body of the cabinet or appliance around a door, the desk
    under a laptop): a hand-held camera's parallax between the part's depth and a farther background is then
    compensated where it matters. The whole frame's background homography is used where the ring has too few
    usable points (a part filling the frame). People's masks are grown by ``occluder_grow_frac`` of the image
    diagonal first: dense flow bleeds a few pixels across a moving arm's outline. Only textured points are kept
    (structure-tensor eigenvalue ``PairFlow.texture`` >= ``min_texture``; the most textured quarter where fewer
    than 20 pass): on a blank screen or a plain door panel the flow is filled in from whatever moves nearby.
    Points come from a band along the part's outline (``band_frac`` of its size wide: its edges carry the
    motion) and, inside it, only from strongly textured spots (eigenvalue >= ``corner_texture``: handles,
    corners): glass, screens and glossy panels reflect whatever moves in front of them, and their flow follows
    the reflection.
    """
    first, last = int(obs.span_positions[0]), int(obs.span_positions[-1])
    sources, targets, points, residuals, noise = [], [], [], [], []
    crop = obs.crop
    ring, ring_origin = _surround(obs, camera, surround_frac)
    grow_px = max(1, round(occluder_grow_frac * math.hypot(camera.width, camera.height)))
    rh, rw = ring.shape
    for p in range(first, last):
        q = flow.partner(p)
        if q is None or q > last:
            continue
        k = int(np.argmin(np.abs(obs.positions - p)))
        mask = obs.masks[k]
        ring_p = ring
        if occluders is not None and occluders[p] is not None:
            full = _grown(np.asarray(occluders[p], dtype=bool), grow_px)
            mask = mask & ~full[crop.row0:crop.row0 + crop.height, crop.col0:crop.col0 + crop.width]
            ring_p = ring & ~full[ring_origin[1]:ring_origin[1] + rh, ring_origin[0]:ring_origin[0] + rw]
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


def solve_track_by_flow(obs: TrackObservations, flow: PairSource, camera: Camera,
                        occluders: Sequence[NDArray[np.bool_] | None] | None,
                        config: FlowTrackConfig | None = None) -> FlowTrackFit:
    """Explain a track by the flow of its pixels (see the module docstring)."""
    cfg = config or FlowTrackConfig()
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
        return FlowTrackFit(None, None, "no flow samples on the part")
    spread = float(np.ptp(result.values))
    if result.kind == "rotation" and math.degrees(spread) < cfg.min_range_deg:
        return FlowTrackFit(result, None, f"static: the angle spans {math.degrees(spread):.1f} deg")
    if result.kind == "translation" and spread < cfg.min_range_m:
        return FlowTrackFit(result, None, f"static: the displacement spans {spread:.3f} m")
    if result.explained < cfg.min_explained:
        return FlowTrackFit(result, None, f"the best model explains {result.explained:.2f} of the flow")
    axis = Axis3D.from_point_direction(result.point_m, result.direction)
    hyp = Hypothesis(kind=result.kind, reference_position=ref_pos, plane=plane, axis=axis, outline_px=outline,
                     outline_m=outline_m, axis_px=_axis_points(axis, camera, radius),
                     direction_source="hinge" if result.kind == "rotation" else "in_plane")
    values = result.values[obs.positions - first] - result.values[ref_pos - first]
    iou = _iou(hyp, camera, obs, values)
    slope, _, r2 = linear_fit(obs.times, values)
    summary = FitSummary(inliers=np.ones(values.size, dtype=bool), r2=r2, slope=slope,
                         normalised_slope=slope * obs.duration, inlier_fraction=1.0, mean_iou=float(iou.mean()),
                         score=_confidence(result), accepted=True, reason="")
    return FlowTrackFit(result, Solution(hyp, FrameFit(values=values, iou=iou), summary), "")


def _detected_planes(obs: TrackObservations, samples: FlowSamples, fallback: Plane, window: int) -> list[Plane]:
    """The detected plane at each pair's first frame (nearest observed detection; normal fitted locally)."""
    out = []
    cache: dict[int, Plane] = {}
    for p in samples.sources:
        k = int(np.argmin(np.abs(obs.positions - p)))
        if k not in cache:
            det = obs.detections[k]
            if det.plane_normal is None or det.plane_offset_m is None:
                cache[k] = fallback
            else:
                normal = neighbourhood_normal(obs, k, window)
                n = np.asarray(det.plane_normal, dtype=np.float64) if normal is None else normal
                cache[k] = Plane.from_normal_offset(n / np.linalg.norm(n), float(det.plane_offset_m))
        out.append(cache[k])
    return out


def _confidence(result: FlowFitResult) -> float:
    """The winner's explained share, scaled down when the other model explains nearly as much."""
    lead = float(np.clip(result.margin / max(result.explained, 1e-9), 0.0, 1.0))
    return float(np.clip(result.explained * (0.5 + 0.5 * lead), 0.0, 1.0))


def _axis_points(axis: Axis3D, camera: Camera, radius_m: float) -> NDArray[np.float64]:
    ends = np.stack([axis.p - radius_m * axis.d, axis.p + radius_m * axis.d])
    return np.asarray(camera.project(ends), dtype=np.float64)


def _iou(hyp: Hypothesis, camera: Camera, obs: TrackObservations, values: NDArray[np.float64]) -> NDArray[np.float64]:
    polygons = project_outlines(camera, moved_outlines(hyp, values))
    return np.asarray(obs.evaluator.per_frame(polygons[:, None]), dtype=np.float64)[:, 0]
