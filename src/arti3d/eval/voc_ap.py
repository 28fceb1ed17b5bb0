"""All-point interpolated VOC average precision (spec section 6.5). Unitless; scores in [0, 1].

Detections are sorted by descending score; tp / fp are accumulated; recall = tp / npos and
precision = tp / (tp + fp); the precision envelope is made non-increasing from the right over
mrec = [0, rec, 1], mpre = [0, prec, 0] and AP = sum over recall steps of (delta recall) * precision
(VOC2010+). An empty list gives 0.

Ties: the authors sort with ``torch.sort(descending=True)``, whose order among equal scores is not
specified; we always use a stable order (equal scores keep their input order), which is one of the
orders it may produce.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["precision_recall", "voc_ap"]


def _sorted_tp(scores: ArrayLike, is_tp: ArrayLike) -> NDArray[np.float64]:
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    t = np.asarray(is_tp, dtype=bool).reshape(-1)
    if s.shape != t.shape:
        raise ValueError(f"scores and is_tp must have the same length. Got {s.shape[0]} and {t.shape[0]}")
    order = np.argsort(-s, kind="stable")
    return t[order].astype(np.float64)


def precision_recall(scores: ArrayLike, is_tp: ArrayLike, npos: float) -> tuple[NDArray[np.float64],
                                                                                NDArray[np.float64]]:
    """(precision, recall) after each detection in descending-score order (not interpolated).

    Args:
        scores: (N,) detection scores.
        is_tp: (N,) True for true positives.
        npos: number of ground-truth positives (> 0).
    """
    if npos <= 0:
        raise ValueError(f"npos must be positive. Got {npos}")
    t = _sorted_tp(scores, is_tp)
    tp = np.cumsum(t)
    fp = np.cumsum(1.0 - t)
    return tp / np.maximum(tp + fp, 1e-300), tp / float(npos)


def voc_ap(scores: ArrayLike, is_tp: ArrayLike, npos: float) -> float:
    """All-point VOC AP of detections against ``npos`` ground-truth positives.

    >>> round(voc_ap([0.9, 0.8, 0.7], [1, 0, 1], 4), 6)
    0.416667
    """
    if np.asarray(scores).size == 0:
        return 0.0
    prec, rec = precision_recall(scores, is_tp, npos)
    mrec = np.concatenate([[0.0], rec, [1.0]])
    mpre = np.concatenate([[0.0], prec, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    steps = np.flatnonzero(mrec[1:] != mrec[:-1]) + 1
    return float(np.sum((mrec[steps] - mrec[steps - 1]) * mpre[steps]))
