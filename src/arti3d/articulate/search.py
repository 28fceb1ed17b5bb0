"""Per-frame search of the angle or displacement that best re-projects a hypothesis. Frame: camera / pixels.

For every observed frame t the value x_t (radians or metres) maximising IoU(mask_t, project(move(segment,
x))) is found in two stages (paper 4.2, spec 5.2 1c-f): the official grid, evaluated once for all frames
(a candidate's polygon does not depend on the frame), then local grids of decreasing step around each
frame's best value, vectorised over frames, and a final parabola through the best value and its two
neighbours (moving it by at most half the last step). The IoU reported is evaluated at the final value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.hypotheses import Hypothesis
from arti3d.articulate.rotation import rotated_outlines
from arti3d.articulate.translation import translated_outlines
from arti3d.geometry.camera import Camera

__all__ = [
    "FrameFit",
    "IouEvaluator",
    "enforce_continuity",
    "grid_fit",
    "moved_outlines",
    "project_outlines",
    "refine_fit",
    "robust_local_trend",
    "signed_area_px",
]

#: Vertices closer to the camera plane than this are treated as behind the camera (metres).
_MIN_DEPTH_M = 1e-2


class IouEvaluator(Protocol):
    """Reprojection IoU of candidate polygons against a track's masks (see ``raster.SpanIouEvaluator``)."""

    num_frames: int

    def shared(self, polygons_px: NDArray[np.float64], frames: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """(C, V, 2) polygons -> (F, C) IoU with each frame of ``frames`` (default: all T)."""
        ...

    def per_frame(self, polygons_px: NDArray[np.float64],
                  frames: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """(F, C, V, 2) polygons -> (F, C) IoU of frame ``frames[f]`` (default: all) with its own candidates."""
        ...


@dataclass(frozen=True, slots=True, eq=False)
class FrameFit:
    """Best value per observed frame.

    Attributes:
        values: (T,) angle in radians or displacement in metres, relative to the hypothesis' reference state.
        iou: (T,) reprojection IoU at ``values``.
    """

    values: NDArray[np.float64]
    iou: NDArray[np.float64]


def moved_outlines(hyp: Hypothesis, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """The 3D outline moved by each of N values: (N, V, 3)."""
    match hyp.kind:
        case "rotation":
            return rotated_outlines(hyp, values)
        case "translation":
            return translated_outlines(hyp, values)
    raise ValueError(f"unknown motion kind {hyp.kind!r}")


def signed_area_px(polygons_px: NDArray[np.float64]) -> NDArray[np.float64]:
    """Shoelace signed area (...,) of polygons (..., V, 2) in px^2 (its sign is the winding)."""
    x, y = polygons_px[..., 0], polygons_px[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1)


def project_outlines(camera: Camera, outlines_m: NDArray[np.float64],
                     winding: float | None = None) -> NDArray[np.float64]:
    """Project (..., V, 3) outlines to pixels (..., V, 2).

    A polygon with a vertex behind the camera is NaN, and so is one whose winding differs from
    ``winding`` (the sign of the reference outline's signed area) when it is given: the part would
    then show the camera its other side.
    """
    px = camera.project(outlines_m)
    bad = np.any(outlines_m[..., 2] < _MIN_DEPTH_M, axis=-1)
    if winding is not None:
        with np.errstate(invalid="ignore"):
            bad |= ~(signed_area_px(px) * winding > 0)
    px[bad] = np.nan
    return px


def _winding(hyp: Hypothesis, front_only: bool) -> float | None:
    return float(np.sign(signed_area_px(hyp.outline_px))) if front_only else None


def grid_fit(hyp: Hypothesis, camera: Camera, evaluator: IouEvaluator, grid: NDArray[np.float64],
             front_only: bool = True, frames: NDArray[np.int64] | None = None) -> FrameFit:
    """Best grid value per frame of ``frames`` (default: all; first maximum on ties).

    ``front_only``: see :func:`project_outlines`.
    """
    polygons = project_outlines(camera, moved_outlines(hyp, grid), _winding(hyp, front_only))
    iou = evaluator.shared(polygons, frames)
    best = np.argmax(iou, axis=1)
    rows = np.arange(iou.shape[0])
    return FrameFit(values=grid[best].astype(np.float64), iou=iou[rows, best])


def _evaluate(hyp: Hypothesis, camera: Camera, evaluator: IouEvaluator, candidates: NDArray[np.float64],
              front_only: bool, frames: NDArray[np.int64] | None) -> NDArray[np.float64]:
    t_count, c_count = candidates.shape
    polygons = project_outlines(camera, moved_outlines(hyp, candidates.ravel()), _winding(hyp, front_only))
    return evaluator.per_frame(polygons.reshape(t_count, c_count, *polygons.shape[1:]), frames)


def refine_fit(hyp: Hypothesis, camera: Camera, evaluator: IouEvaluator, start: FrameFit,
               steps: tuple[float, ...], half_width: int, front_only: bool = True,
               frames: NDArray[np.int64] | None = None) -> FrameFit:
    """Local grids of ``2 * half_width + 1`` values per frame for each step size, then a parabola.

    ``start`` holds one value per frame of ``frames`` (default: all frames, in order).
    """
    values = start.values.copy()
    iou = start.iou.copy()
    if not steps:
        return FrameFit(values=values, iou=iou)
    rows = np.arange(values.shape[0])
    offsets = np.arange(-half_width, half_width + 1, dtype=np.float64)
    table = np.empty((values.shape[0], offsets.size))
    best = np.full(values.shape[0], half_width)
    for step in steps:
        cands = values[:, None] + step * offsets[None]
        table = _evaluate(hyp, camera, evaluator, cands, front_only, frames)
        best = np.argmax(table, axis=1)
        keep = table[rows, half_width] >= table[rows, best]  # prefer the current value on ties
        best = np.where(keep, half_width, best)
        values = cands[rows, best]
        iou = table[rows, best]
    last = 2 * half_width
    inner = (best > 0) & (best < last)
    i_m = table[rows, np.clip(best - 1, 0, last)]
    i_0 = table[rows, best]
    i_p = table[rows, np.clip(best + 1, 0, last)]
    denom = i_m - 2.0 * i_0 + i_p
    ok = inner & (denom < 0)
    shift = np.zeros_like(values)
    shift[ok] = 0.5 * (i_m[ok] - i_p[ok]) / denom[ok]
    shift = np.clip(shift, -0.5, 0.5) * steps[-1]
    if not np.any(shift):
        return FrameFit(values=values, iou=iou)
    final = values + shift
    final_iou = _evaluate(hyp, camera, evaluator, final[:, None], front_only, frames)[:, 0]
    return FrameFit(values=final, iou=final_iou)


def robust_local_trend(values: NDArray[np.float64], times: NDArray[np.float64], usable: NDArray[np.bool_],
                       window: int) -> NDArray[np.float64]:
    """Per frame, the value predicted by a Theil-Sen line through the ``usable`` frames within +-``window``.

    The slope is the median of the pairwise slopes and the prediction the median of the lines through
    each neighbour with that slope, so up to about a quarter of wild neighbours do not move it. NaN
    where fewer than 3 neighbours are usable. Vectorised over frames (NaN-padded windows).
    """
    n = values.size
    offsets = np.arange(-window, window + 1)
    idx = np.arange(n)[:, None] + offsets[None]  # (n, 2w+1)
    ok = (idx >= 0) & (idx < n)
    idx_c = np.clip(idx, 0, n - 1)
    ok &= usable[idx_c]
    v = np.where(ok, values[idx_c], np.nan)
    t = np.where(ok, times[idx_c], np.nan)
    a, b = np.triu_indices(offsets.size, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = t[:, b] - t[:, a]
        pair = np.where(dt != 0, (v[:, b] - v[:, a]) / dt, np.nan)
        enough = ok.sum(axis=1) >= 3
        out = np.full(n, np.nan)
        if not np.any(enough):
            return out
        slope = np.nanmedian(pair[enough], axis=1)
        slope = np.where(np.isfinite(slope), slope, 0.0)
        lines = v[enough] + slope[:, None] * (times[enough][:, None] - t[enough])
        out[enough] = np.nanmedian(lines, axis=1)
    return out


def enforce_continuity(hyp: Hypothesis, camera: Camera, evaluator: IouEvaluator, fit: FrameFit,
                       times: NDArray[np.float64], inlier_iou: float, window: int, max_jump: float,
                       steps: tuple[float, ...], half_width: int, front_only: bool = True) -> FrameFit:
    """Re-search frames whose value jumps more than ``max_jump`` away from their neighbours' trend.

    Near edge-on views, a mirrored state can re-project better than the true one on the coarse grid;
    such a frame is searched again on local grids around the robust local trend of its inlier
    neighbours (:func:`robust_local_trend`; first step ``max_jump / half_width``, then ``steps``) and
    takes the best value found there, even when its IoU is lower (it may then stop being an inlier).
    Two passes; the second ignores the frames flagged by the first when computing the trend.
    """
    values, iou = fit.values.copy(), fit.iou.copy()
    flagged = np.zeros(values.size, dtype=bool)
    for _ in range(2):
        trend = robust_local_trend(values, times, (iou > inlier_iou) & ~flagged, window)
        jump = (np.abs(values - trend) > max_jump) & np.isfinite(trend)
        frames = np.flatnonzero(jump)
        if frames.size == 0:
            break
        flagged |= jump
        start = FrameFit(values=trend[frames], iou=np.zeros(frames.size))
        local = refine_fit(hyp, camera, evaluator, start, (max_jump / half_width, *steps), half_width,
                           front_only, frames)
        values[frames] = local.values
        iou[frames] = local.iou
    return FrameFit(values=values, iou=iou)
