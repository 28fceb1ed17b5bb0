"""Evaluate predictions against ground truth: recognition AUROC, articulation AP, and 3D metrics.

Frame: image pixels for the 2D protocol, camera frame in metres for the 3D metrics
(``arti3d.conventions``). The two protocols are described in :mod:`arti3d.eval.matching`; for
recognition, ``official`` scores one unit per ground-truth record (a keyframe stored as two records
counts twice, spec 7.2) and writes -1 when only one class is present, ``strict`` one unit per frame and
None. The 3D metrics (:mod:`arti3d.eval.metrics3d`) are computed whenever the ground truth carries 3D
articulations (synthetic gt.json), for both protocols. :class:`ClipMatches` counts, per clip, the
annotated parts that a true positive covered (bbox, bbox+axis, and in the strict protocol any type).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from arti3d.eval.ea_score import Protocol
from arti3d.eval.ground_truth import GroundTruth, NormalFrame, load_ground_truth
from arti3d.eval.matching import LEVELS, PART, ApResult, MatchConfig, articulation_ap
from arti3d.eval.metrics3d import Metrics3D, metrics_3d
from arti3d.eval.predictions import Coverage, EvalFrame, PredictionSet, load_predictions, pair_frames, video_scored
from arti3d.eval.recognition import RecognitionResult, recognition
from arti3d.results import MOTION_TYPES, MotionType

__all__ = ["PROTOCOLS", "SCORES", "ClipMatches", "EvalConfig", "EvalReport", "evaluate", "evaluate_paths"]

PROTOCOLS: tuple[Protocol, ...] = ("strict", "official")
Score = Literal["raw", "video"]
#: Which detection score ranks the predictions: ``raw``, the per-frame ``score`` (the paper's protocol), or
#: ``video``, the video-level ``video_score`` (``arti3d.motion_evidence``).
SCORES: tuple[Score, ...] = ("raw", "video")
#: The authors' result keys (spec 6.4) for each of our (type, level) pairs.
OFFICIAL_KEY_NAMES = {"rotation": "arti_rot", "translation": "arti_tran"}
OFFICIAL_LEVEL_NAMES = {"bbox": "bbox", "bbox+axis": "bbox+axis", "bbox+normal": "bbox+normal",
                        "bbox+axis+normal": "bbox+normal+axis"}


@dataclass(frozen=True, slots=True, kw_only=True)
class EvalConfig:
    """Settings of one evaluation."""

    protocol: Protocol = "strict"
    """"strict" (every prediction counted; see arti3d.eval.matching) or "official" (the authors' evaluator)."""
    match: MatchConfig = field(default_factory=MatchConfig)
    """AP thresholds (spec 6.4)."""
    score: Score = "raw"
    """Which score ranks the detections (AP) and scores the frames (AUROC): "raw", each detection's per-frame
    ``score`` (the paper's protocol: numbers comparable with the paper use it), or "video", its ``video_score``
    (detections without one are an error)."""

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"EvalConfig.protocol must be one of {PROTOCOLS}. Got {self.protocol!r}")
        if self.score not in SCORES:
            raise ValueError(f"EvalConfig.score must be one of {SCORES}. Got {self.score!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class ClipMatches:
    """How many annotated parts of one clip's evaluated frames were matched.

    Attributes:
        parts: annotated parts (one per positive frame in realvideo_dev.json).
        bbox: parts covered by a same-type detection with box IoU > ``iou_min`` (a bbox-level true positive).
        axis: parts covered at bbox+axis.
        any_type: parts covered by a detection of any type (the class-agnostic part match; None in the
            official protocol).
    """

    parts: int
    bbox: int
    axis: int
    any_type: int | None

    def to_dict(self) -> dict[str, int | None]:
        """JSON-ready dict."""
        return {"parts": self.parts, "bbox": self.bbox, "bbox+axis": self.axis, "any_type": self.any_type}


@dataclass(frozen=True, slots=True, kw_only=True)
class EvalReport:
    """Everything one evaluation measured (``metrics.json``)."""

    config: EvalConfig
    gt_source: str
    gt_format: str
    pred_source: str
    coverage: Coverage
    recognition: RecognitionResult
    ap: ApResult
    metrics3d: Metrics3D | None
    per_clip: dict[str, ClipMatches] = field(default_factory=dict)

    def official_keys(self) -> dict[str, float]:
        """AP under the authors' key names ('<level> - arti_rot'), types without ground truth left out."""
        out = {}
        for kind in MOTION_TYPES:
            for level in LEVELS:
                value = self.ap.ap[kind][level]
                if value is not None:
                    out[f"{OFFICIAL_LEVEL_NAMES[level]} - {OFFICIAL_KEY_NAMES[kind]}"] = value
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (fractions in [0, 1], not percentages)."""
        return {
            "protocol": self.config.protocol, "score": self.config.score, "config": asdict(self.config),
            "gt": {"source": self.gt_source, "format": self.gt_format}, "pred": self.pred_source,
            "coverage": self.coverage.to_dict(), "recognition": self.recognition.to_dict(),
            "ap": self.ap.ap, "npos": self.ap.npos, "detections_counted": self.ap.detections,
            "box_tp_ea_mean": self.ap.box_tp_ea_mean, "box_tp_normal_deg_median": self.ap.box_tp_normal_deg_median,
            "official_keys": self.official_keys(),
            "part_ap": {"ap": self.ap.part_ap, "npos": self.ap.part_npos, "detections_counted": self.ap.part_detections,
                        "score_min": self.config.match.part_score_min},
            "per_clip": {clip: m.to_dict() for clip, m in self.per_clip.items()},
            "metrics3d": None if self.metrics3d is None else self.metrics3d.to_dict(),
        }


def _frame_score(frame: EvalFrame) -> float:
    return max((d.score for d in frame.detections), default=0.0)


def _recognition(frames: list[EvalFrame], protocol: Protocol) -> RecognitionResult:
    if protocol == "official":
        units = [(bool(rec), _frame_score(f)) for f in frames for rec in f.gt.records]
    else:
        units = [(f.gt.positive, _frame_score(f)) for f in frames]
    labels = np.array([u[0] for u in units], dtype=bool)
    scores = np.array([u[1] for u in units], dtype=np.float64)
    return recognition(labels, scores, official=protocol == "official")


def _npos(gt: GroundTruth, frames: list[EvalFrame], protocol: Protocol) -> dict[MotionType, int]:
    source = gt.frames.values() if protocol == "official" else (f.gt for f in frames)
    counts: dict[MotionType, int] = dict.fromkeys(MOTION_TYPES, 0)
    for frame in source:
        for part in frame.parts:
            if part.kind != "part":  # untyped parts count only for the class-agnostic part AP
                counts[part.kind] += 1
    return counts


def _per_clip(frames: list[EvalFrame], ap: ApResult, protocol: Protocol) -> dict[str, ClipMatches]:
    counts: dict[str, list[int]] = {}
    levels = ("bbox", "bbox+axis", PART)
    for frame in frames:
        if not frame.gt.parts:
            continue
        row = counts.setdefault(frame.gt.clip, [0, 0, 0, 0])
        row[0] += len(frame.gt.parts)
        for g in range(len(frame.gt.parts)):
            key = (frame.gt.clip, frame.gt.frame_index, g)
            for i, level in enumerate(levels, start=1):
                row[i] += key in ap.covered.get(level, ())
    return {clip: ClipMatches(parts=r[0], bbox=r[1], axis=r[2], any_type=r[3] if protocol == "strict" else None)
            for clip, r in counts.items()}


def evaluate(predictions: PredictionSet, gt: GroundTruth, config: EvalConfig | None = None,
             pred_source: str = "") -> EvalReport:
    """Evaluate loaded predictions against loaded ground truth.

    Raises:
        EvalInputError: when the predictions refer to clips or frames the ground truth does not have, or
            ``config.score`` is "video" and a detection has no video score.
    """
    cfg = config or EvalConfig()
    if cfg.score == "video":
        predictions = video_scored(predictions)
    frames, coverage = pair_frames(predictions, gt)
    ap = articulation_ap(frames, cfg.protocol, _npos(gt, frames, cfg.protocol), cfg.match)
    m3d = None
    if gt.videos and any(v.articulations for v in gt.videos.values()):
        m3d = metrics_3d([(clip, gt.videos[clip], pred) for clip, pred in predictions.results.items()
                          if clip in gt.videos])
    return EvalReport(config=cfg, gt_source=gt.source, gt_format=gt.format, pred_source=pred_source,
                      coverage=coverage, recognition=_recognition(frames, cfg.protocol), ap=ap, metrics3d=m3d,
                      per_clip=_per_clip(frames, ap, cfg.protocol))


def evaluate_paths(pred: str | Path, gt: str | Path, config: EvalConfig | None = None,
                   normal_frame: NormalFrame = "auto") -> EvalReport:
    """Load predictions (a result.json or a folder of them) and ground truth (cached_set JSON, synthetic
    folder or gt.json) and evaluate them."""
    truth = load_ground_truth(gt, normal_frame)
    return evaluate(load_predictions(pred, truth.clips()), truth, config, pred_source=str(pred))
