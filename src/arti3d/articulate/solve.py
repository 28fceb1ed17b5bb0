"""RANSAC-like choice of the hypothesis that explains a track (paper 4.2, spec 5.2). Frame: camera, metres.

1. Draw ``num_hypotheses`` reference frames (seeded by ``(seed, track_id)``) without replacement with
   probability proportional to the mask area (a nearly edge-on view makes a poor 3D segment), first
   among frames without occluder pixels near the mask's box (an occluded reference gives a truncated
   segment).
2. Lift each to one or two hypotheses (the outline of the pixel-wise median of the masks within
   ``reference_mask_window`` frames, on the plane whose normal is a local linear fit in time of the
   detected normals within ``reference_normal_window`` frames, evaluated at the reference frame),
   fit the official grid on every ``ranking_frame_stride``-th observed frame, and score it (motion_fit.py).
3. Refine them in order of grid score, at most ``refine_top`` of them, until one is accepted.
   Each refined fit passes the continuity check (``fit.enforce_continuity``).
4. Normal consensus: rotate every inlier frame's detected normal back to the reference state by its
   fitted angle, average them (IoU-weighted), rebuild the hypothesis on that plane and refit (local
   grids around the previous values: the plane moves by a few degrees at most); keep the
   result when it is accepted and scores no worse than ``consensus_tolerance`` below. The fitted angles
   partly absorb the reference normal's error, so this is repeated up to ``consensus_iterations``
   times, until the normal would move by less than ``consensus_stop_deg``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.hypotheses import Hypothesis, build_hypotheses, rebuild_with_normal
from arti3d.articulate.motion_fit import FitSummary, summarise_fit
from arti3d.articulate.observations import TrackObservations
from arti3d.articulate.rotation import rotation_search_plan
from arti3d.articulate.search import FrameFit, IouEvaluator, enforce_continuity, grid_fit, refine_fit
from arti3d.articulate.translation import translation_search_plan
from arti3d.geometry.camera import Camera
from arti3d.geometry.motion import rotation_matrices

__all__ = ["Solution", "choose_references", "fit_hypothesis", "neighbourhood_normal", "solve_track"]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, eq=False)
class Solution:
    """An accepted hypothesis with its per-frame fit and statistics.

    ``span_values`` (flow explanations only): the hypothesis' values at every span position (same
    parametrisation as ``fit.values``) integrated from the part's flow, used where the span reaches beyond the
    observed frames (``flow_track.continue_by_flow``); None: values there are held at the nearest fitted one.
    """

    hypothesis: Hypothesis
    fit: FrameFit
    summary: FitSummary
    span_values: NDArray[np.float64] | None = None


def choose_references(obs: TrackObservations, config: ArticulationConfig) -> list[int]:
    """Indices (into the observed frames) of the reference detections, in draw order."""
    usable = [k for k, d in enumerate(obs.detections) if d.plane is not None and d.kind == obs.track.kind
              and (d.rotation_axis if d.kind == "rotation" else d.translation_axis) is not None]
    clear = usable
    if obs.occluders is not None:
        clear = [k for k in usable if not _occluder_near_mask(obs.masks[k], obs.occluders[k])]
    rng = np.random.default_rng([config.seed, obs.track.track_id])
    areas = obs.masks.reshape(obs.masks.shape[0], -1).sum(axis=1).astype(np.float64)
    first = _weighted_order(clear, areas, rng)
    taken = set(first)
    rest = _weighted_order([k for k in usable if k not in taken], areas, rng)
    return (first + rest)[:config.num_hypotheses]


def _occluder_near_mask(mask: NDArray[np.bool_], occluder: NDArray[np.bool_], margin_px: int = 2) -> bool:
    """Whether any occluder pixel lies within the mask's bounding box grown by ``margin_px``."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return False
    r0, r1 = max(rows[0] - margin_px, 0), rows[-1] + margin_px + 1
    c0, c1 = max(cols[0] - margin_px, 0), cols[-1] + margin_px + 1
    return bool(occluder[r0:r1, c0:c1].any())


def _weighted_order(pool: list[int], weights: NDArray[np.float64], rng: np.random.Generator) -> list[int]:
    """``pool`` in a random order drawn without replacement with probability proportional to ``weights``."""
    if not pool:
        return []
    w = weights[pool] + 1e-9
    order = rng.choice(len(pool), size=len(pool), replace=False, p=w / w.sum())
    return [int(pool[i]) for i in order]


def _plan(hyp: Hypothesis, config: ArticulationConfig) -> tuple[NDArray[np.float64], tuple[float, ...]]:
    return rotation_search_plan(config) if hyp.kind == "rotation" else translation_search_plan(config)


def _max_jump(hyp: Hypothesis, config: ArticulationConfig) -> float:
    return math.radians(config.max_jump_deg) if hyp.kind == "rotation" else config.max_jump_m


def fit_hypothesis(hyp: Hypothesis, camera: Camera, evaluator: IouEvaluator, obs: TrackObservations,
              config: ArticulationConfig, start: FrameFit | None = None) -> Solution:
    """Grid (unless ``start`` is given), refinement and continuity check, then the acceptance test."""
    grid, steps = _plan(hyp, config)
    if start is None:
        start = grid_fit(hyp, camera, evaluator, grid, config.front_only)
    fit = refine_fit(hyp, camera, evaluator, start, steps, config.refine_half_width, config.front_only)
    jump = _max_jump(hyp, config)
    if jump > 0:
        fit = enforce_continuity(hyp, camera, evaluator, fit, obs.times, config.inlier_iou,
                                 config.continuity_window, jump, steps, config.refine_half_width,
                                 config.front_only)
    return Solution(hyp, fit, summarise_fit(fit.values, fit.iou, obs.times, obs.duration, config))


def neighbourhood_normal(obs: TrackObservations, k: int, window: int) -> NDArray[np.float64] | None:
    """The detected normals within +-``window`` positions of observed frame ``k``, fitted at its time.

    A tricube-weighted local linear fit of the normal vectors against time (each component), evaluated
    at frame ``k`` and normalised: the part's steady motion does not bias it, so the window can be
    wide and the detector's per-frame normal noise averages out.
    """
    if window <= 0:
        return None
    dist = np.abs(obs.positions - obs.positions[k]).astype(np.float64)
    keep = np.array([j for j in np.flatnonzero(dist <= window) if obs.detections[j].plane_normal is not None])
    if keep.size < 3:
        return None
    normals = np.array([obs.detections[j].plane_normal for j in keep], dtype=np.float64)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    w = (1.0 - (dist[keep] / (window + 1.0)) ** 3) ** 3
    t = obs.times[keep] - obs.times[k]
    mt = float(w @ t) / float(w.sum())
    mean = (w[:, None] * normals).sum(axis=0) / float(w.sum())
    stt = float(w @ (t - mt) ** 2)
    slope = ((w * (t - mt))[:, None] * (normals - mean)).sum(axis=0) / stt if stt > 1e-12 else np.zeros(3)
    fitted = mean - slope * mt
    norm = float(np.linalg.norm(fitted))
    return None if norm < 1e-9 else fitted / norm


def _reference_mask(obs: TrackObservations, k: int, window: int) -> NDArray[np.bool_]:
    """Pixel-wise median of the unoccluded masks within +-``window`` positions of observed frame ``k``.

    The part barely moves over a few frames while the detector's mask errors are independent, so the
    median is a cleaner reference outline than one frame's mask.
    """
    near = [j for j in np.flatnonzero(np.abs(obs.positions - obs.positions[k]) <= window)
            if j == k or obs.occluders is None or not _occluder_near_mask(obs.masks[j], obs.occluders[j])]
    if window <= 0 or len(near) < 3:
        return obs.masks[k]
    votes = obs.masks[near].sum(axis=0, dtype=np.int32)
    return votes * 2 > len(near)


def _reference_hypotheses(obs: TrackObservations, k: int, camera: Camera,
                          config: ArticulationConfig) -> list[Hypothesis]:
    origin = (obs.crop.col0, obs.crop.row0)
    mask = _reference_mask(obs, k, config.reference_mask_window)
    hyps = build_hypotheses(obs.detections[k], int(obs.positions[k]), mask, origin, camera)
    normal = neighbourhood_normal(obs, k, config.reference_normal_window)
    if normal is None:
        return hyps
    smoothed = [rebuild_with_normal(h, normal, camera) for h in hyps]
    return [s if s is not None else h for s, h in zip(smoothed, hyps, strict=True)]


def _consensus_normal(sol: Solution, obs: TrackObservations) -> NDArray[np.float64] | None:
    keep = [k for k in np.flatnonzero(sol.summary.inliers) if obs.detections[k].plane_normal is not None]
    if len(keep) < 3:
        return None
    normals = np.array([obs.detections[k].plane_normal for k in keep], dtype=np.float64)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    if sol.hypothesis.kind == "rotation":
        rot = rotation_matrices(sol.hypothesis.axis.d, sol.fit.values[keep])
        normals = np.einsum("kji,kj->ki", rot, normals)  # R^T n: back to the reference state
    # Detected normals point away from the camera, so they flip once the part shows its other side.
    normals *= np.where(normals @ sol.hypothesis.plane.n < 0, -1.0, 1.0)[:, None]
    total = (sol.fit.iou[keep][:, None] * normals).sum(axis=0)
    norm = float(np.linalg.norm(total))
    return None if norm < 1e-9 else total / norm


def solve_track(obs: TrackObservations, camera: Camera, config: ArticulationConfig,
                evaluator: IouEvaluator | None = None) -> Solution | None:
    """The accepted explanation of a track, or None (``evaluator`` defaults to the observations' own)."""
    ev = evaluator if evaluator is not None else obs.evaluator
    hyps = [h for k in choose_references(obs, config) for h in _reference_hypotheses(obs, k, camera, config)]
    if not hyps:
        _LOG.debug("track %d: no usable reference detection", obs.track.track_id)
        return None
    subset = np.arange(0, obs.positions.size, config.ranking_frame_stride)
    ranked = []
    for h in hyps:
        fit = grid_fit(h, camera, ev, _plan(h, config)[0], config.front_only, subset)
        ranked.append((summarise_fit(fit.values, fit.iou, obs.times[subset], obs.duration, config).score, h))
    ranked.sort(key=lambda item: -item[0])
    best: Solution | None = None
    for _, h in ranked[:config.refine_top]:  # refined in grid-score order until one is accepted
        sol = fit_hypothesis(h, camera, ev, obs, config)
        if sol.summary.accepted:
            best = sol
            break
        _LOG.debug("track %d: hypothesis from position %d rejected: %s", obs.track.track_id,
                   h.reference_position, sol.summary.reason)
    if best is None:
        return None
    for _ in range(config.consensus_iterations):
        normal = _consensus_normal(best, obs)
        if normal is None:
            break
        rebuilt = rebuild_with_normal(best.hypothesis, normal, camera)
        if rebuilt is None:
            break
        moved = float(np.degrees(np.arccos(np.clip(normal @ best.hypothesis.plane.n, -1.0, 1.0))))
        if moved < config.consensus_stop_deg:
            break
        again = fit_hypothesis(rebuilt, camera, ev, obs, config, start=best.fit)
        if not (again.summary.accepted and again.summary.score >= best.summary.score - config.consensus_tolerance):
            break
        best = again
    return best
