"""Recognition: does a frame show an articulating part? AUROC over frames (spec section 6.2). Unitless.

The score of a frame is its highest detection score (0 without detections, class ignored); its label is
1 when the ground truth has at least one part. AUROC is the Mann-Whitney statistic with tied scores
counted one half, which equals ``sklearn.metrics.roc_auc_score``. ``accuracy`` is the fraction of frames
with (score > 0.95) == label, as the authors report it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["RecognitionResult", "auroc", "average_ranks", "recognition"]

#: The authors' accuracy threshold on the frame score (spec 6.2).
ACCURACY_SCORE_MIN = 0.95


@dataclass(frozen=True, slots=True, kw_only=True)
class RecognitionResult:
    """AUROC and accuracy (fractions); None when the frames hold only one class (official: -1)."""

    auroc: float | None
    accuracy: float | None
    positives: int
    negatives: int

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"auroc": self.auroc, "accuracy": self.accuracy, "positives": self.positives,
                "negatives": self.negatives}


def average_ranks(values: ArrayLike) -> NDArray[np.float64]:
    """1-based ranks of ``values`` (N,), ties given the mean of their ranks."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    order = np.argsort(v, kind="stable")
    sorted_v = v[order]
    starts = np.flatnonzero(np.concatenate([[True], sorted_v[1:] != sorted_v[:-1]]))
    ends = np.concatenate([starts[1:], [v.size]])
    mean_rank = (starts + ends + 1) / 2.0  # mean of ranks start+1 .. end
    ranks = np.empty(v.size, dtype=np.float64)
    ranks[order] = np.repeat(mean_rank, ends - starts)
    return ranks


def auroc(labels: ArrayLike, scores: ArrayLike) -> float | None:
    """Area under the ROC curve; None when ``labels`` hold a single class.

    >>> auroc([0, 0, 1, 1], [0.1, 0.4, 0.35, 0.8])
    0.75
    """
    y = np.asarray(labels, dtype=bool).reshape(-1)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if y.shape != s.shape:
        raise ValueError(f"labels and scores must have the same length. Got {y.size} and {s.size}")
    n_pos = int(y.sum())
    n_neg = y.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return None
    ranks = average_ranks(s)
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def recognition(labels: ArrayLike, scores: ArrayLike, official: bool = False) -> RecognitionResult:
    """AUROC and accuracy of frame scores; with ``official`` a single-class input gives -1 for both
    (the authors catch sklearn's error and write -1)."""
    y = np.asarray(labels, dtype=bool).reshape(-1)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    auc = auroc(y, s)
    acc = float(np.mean((s > ACCURACY_SCORE_MIN) == y)) if y.size else None
    if auc is None:
        acc = -1.0 if official else acc
        auc = -1.0 if official else None
    return RecognitionResult(auroc=auc, accuracy=acc, positives=int(y.sum()), negatives=int(y.size - y.sum()))
