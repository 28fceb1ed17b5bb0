"""Optional object-category filter: a pluggable hook scores a clip's keyframes; clips below a threshold are dropped.

The paper filtered with COCO/LVIS detectors (detectron2 Faster R-CNN X101-FPN 3x). No such pretrained detector
can be had offline, so arti3d ships the interface and one implementation built on its own articulation
detector (``arti3d.detect.Detector``): a clip's score is the best articulated-part score over its keyframes.
That is a different (and weaker) signal than "a fridge is in view": it says "something looks openable".
Any callable ``frames -> score in [0, 1]`` can be used instead (e.g. a COCO detector you have locally).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["CategoryConfig", "CategoryScorer", "category_decision", "detector_scorer"]

#: Scores a clip's keyframes (RGB uint8 (H, W, 3)): how likely the clip shows an object of interest, in [0, 1].
CategoryScorer = Callable[[Sequence[NDArray[np.uint8]]], float]


@dataclass(frozen=True, slots=True, kw_only=True)
class CategoryConfig:
    """Settings of the category filter.

    Attributes:
        model: a detector weights path or shipped model name for :func:`detector_scorer`; None: filter off
            (unless a scorer callable is passed to the runner).
        min_score: clips whose score is below this are dropped (0..1).
        device: torch device for the detector.
    """

    model: str | None = None
    min_score: float = 0.3
    device: str = "cpu"

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_score <= 1.0:
            raise ValueError(f"CategoryConfig.min_score must be in [0, 1]. Got {self.min_score}")
        if self.model is not None and not str(self.model).strip():
            raise ValueError("CategoryConfig.model must be a path or model name, or None")


def detector_scorer(model: str | Path, device: str = "cpu") -> CategoryScorer:
    """A :data:`CategoryScorer` from arti3d's articulation detector: max detection score over the frames.

    ``arti3d.detect`` (and torch) is imported here, only when a model is asked for.
    """
    from arti3d.pipeline import load_detector

    detector = load_detector(str(model), device)

    def score(frames: Sequence[NDArray[np.uint8]]) -> float:
        detections = detector(list(frames))
        return max((d.score for per_frame in detections for d in per_frame), default=0.0)

    return score


def category_decision(frames: Sequence[NDArray[np.uint8]], scorer: CategoryScorer | None,
                      min_score: float) -> tuple[bool, str, float | None]:
    """(keep, reason, score) for a clip's keyframes; keeps everything when ``scorer`` is None."""
    if scorer is None:
        return True, "category filter off", None
    value = float(scorer(frames))
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"category scorer returned {value}, expected a score in [0, 1]")
    if value >= min_score:
        return True, f"category score {value:.3f} >= {min_score:g}", value
    return False, f"category score {value:.3f} < {min_score:g}", value
