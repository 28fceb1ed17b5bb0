"""Acceptance test and score of a fitted hypothesis (paper 4.2 "Articulation Model Fitting"). Units in names.

Given the per-frame values x_t (radians or metres) and IoUs of one hypothesis on the T observed frames:

* inliers: frames with IoU > ``inlier_iou`` (0.5);
* a least-squares line x = a + b t over the inliers, t the frame time (seconds when timestamps are known,
  else frame indices), with R^2 its coefficient of determination (0 when fewer than 3 inliers or
  the values do not vary);
* the normalised slope b * (t_last - t_first), t over the whole track's span: the fitted change from
  the first to the last frame, radians or metres (the unit of ``min_abs_slope``);
* accepted when #inliers >= ``min_inliers``, #inliers / T >= ``min_inlier_fraction``,
  R^2 >= ``min_r2`` and |normalised slope| > ``min_abs_slope``;
* score (used to rank hypotheses, and the articulation's confidence) = sum of the inliers' IoUs / T:
  the RANSAC consensus weighted by reprojection quality, in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.config import ArticulationConfig

__all__ = ["FitSummary", "linear_fit", "summarise_fit", "two_stroke_fit"]


@dataclass(frozen=True, slots=True, eq=False)
class FitSummary:
    """Statistics of one hypothesis' per-frame fit.

    Attributes:
        inliers: (T,) bool.
        r2: coefficient of determination of the linear fit over the inliers.
        slope: slope per time unit (radians or metres per second, or per frame).
        normalised_slope: slope times the track's duration (radians or metres).
        inlier_fraction: #inliers / T.
        mean_iou: mean IoU over the T frames.
        score: see the module docstring.
        accepted: whether every acceptance test passed.
        reason: "" when accepted, else the first failed test.
    """

    inliers: NDArray[np.bool_]
    r2: float
    slope: float
    normalised_slope: float
    inlier_fraction: float
    mean_iou: float
    score: float
    accepted: bool
    reason: str


def linear_fit(times: NDArray[np.float64], values: NDArray[np.float64]) -> tuple[float, float, float]:
    """Least-squares line values = a + b * times: returns (b, a, R^2); R^2 = 0 when a variance vanishes."""
    t = np.asarray(times, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if t.size < 2:
        return 0.0, float(y.mean()) if y.size else 0.0, 0.0
    tc = t - t.mean()
    yc = y - y.mean()
    stt = float(tc @ tc)
    syy = float(yc @ yc)
    if stt <= 0.0:
        return 0.0, float(y.mean()), 0.0
    slope = float(tc @ yc) / stt
    r2 = 0.0 if syy <= 1e-24 else float(np.clip((tc @ yc) ** 2 / (stt * syy), 0.0, 1.0))
    return slope, float(y.mean() - slope * t.mean()), r2


def two_stroke_fit(times: NDArray[np.float64], values: NDArray[np.float64], min_side: int = 3
                   ) -> tuple[float, float, float] | None:
    """Best continuous two-segment line values ~ times with its break at one of the sample times.

    Fits y = a + b t + c max(0, t - t_k) for every break t_k with at least ``min_side`` samples on each
    side (least squares, vectorised over the breaks) and keeps the break of largest R^2.

    Returns:
        (slope, change, R^2) of the segment whose change (slope times its duration) is larger in magnitude,
        or None when there are too few samples.
    """
    t = np.asarray(times, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    order = np.argsort(t, kind="stable")
    t, y = t[order], y[order]
    n = t.size
    if n < 2 * min_side:
        return None
    breaks = t[min_side - 1:n - min_side + 1]
    if breaks.size == 0:
        return None
    syy = float(((y - y.mean()) ** 2).sum())
    if syy <= 1e-24:
        return None
    hinge = np.maximum(0.0, t[None, :] - breaks[:, None])  # (K, n)
    basis = np.stack([np.ones_like(hinge), np.broadcast_to(t, hinge.shape), hinge], axis=-1)  # (K, n, 3)
    gram = np.einsum("kni,knj->kij", basis, basis) + 1e-12 * np.eye(3)
    rhs = np.einsum("kni,n->ki", basis, y)
    coef = np.linalg.solve(gram, rhs[..., None])[..., 0]  # (K, 3)
    resid = y[None, :] - np.einsum("kni,ki->kn", basis, coef)
    r2 = 1.0 - (resid ** 2).sum(axis=1) / syy
    k = int(np.argmax(r2))
    b, c, tk = float(coef[k, 1]), float(coef[k, 2]), float(breaks[k])
    first = (b, b * (tk - t[0]))
    second = (b + c, (b + c) * (t[-1] - tk))
    slope, change = first if abs(first[1]) >= abs(second[1]) else second
    return slope, change, float(np.clip(r2[k], 0.0, 1.0))


def summarise_fit(values: NDArray[np.float64], iou: NDArray[np.float64], times: NDArray[np.float64],
                  duration: float, config: ArticulationConfig) -> FitSummary:
    """Apply the acceptance test to per-frame ``values`` and ``iou`` at ``times``; ``duration`` is the span's."""
    inliers = iou > config.inlier_iou
    count = int(inliers.sum())
    total = max(int(iou.size), 1)
    if count >= 3:
        slope, _, r2 = linear_fit(times[inliers], values[inliers])
    else:
        slope, r2 = 0.0, 0.0
    normalised = slope * duration
    if config.motion_model == "two_strokes" and count >= 6:
        two = two_stroke_fit(times[inliers], values[inliers])
        if two is not None and two[2] > r2 + 1e-6:  # genuinely better, not a line split at a break by rounding
            slope, normalised, r2 = two
    score = float(iou[inliers].sum()) / total
    reason = ""
    if count < config.min_inliers:
        reason = f"{count} inliers < {config.min_inliers}"
    elif count / total < config.min_inlier_fraction:
        reason = f"inlier fraction {count / total:.2f} < {config.min_inlier_fraction}"
    elif r2 < config.min_r2:
        reason = f"R^2 {r2:.2f} < {config.min_r2}"
    elif not abs(normalised) > config.min_abs_slope:
        reason = f"|normalised slope| {abs(normalised):.3f} <= {config.min_abs_slope}"
    return FitSummary(inliers=inliers, r2=r2, slope=slope, normalised_slope=normalised,
                      inlier_fraction=count / total, mean_iou=float(iou.mean()) if iou.size else 0.0,
                      score=score, accepted=not reason, reason=reason)
