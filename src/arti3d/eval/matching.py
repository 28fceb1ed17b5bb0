"""Articulation AP: detections matched to ground-truth parts at four levels (spec section 6.4).

Frame: image pixels for boxes and axes, camera frame for normals (``arti3d.conventions``). Levels, each
with its own set of covered ground-truth parts: ``bbox`` (same type, box IoU > 0.5), ``bbox+axis`` (also
EA-score > 0.5, :mod:`arti3d.eval.ea_score`), ``bbox+normal`` (also normal error < 30 deg) and
``bbox+axis+normal`` (both). AP is computed per type with :func:`arti3d.eval.voc_ap.voc_ap`.

``official`` reproduces ``evaluate_for_arti_axis`` of the authors' evaluator, quirks included:

1. the unit is one ground-truth *record* (one box); a frame with several boxes is several units, each
   seeing all of the frame's detections; a record with several boxes is an error (the authors' code
   raises on it);
2. units without detections or without ground truth are skipped: detections on negative frames are
   never false positives;
3. a detection is ignored (neither TP nor FP) unless its box IoU with the record's box is > 0.7;
4. ``npos`` counts every ground-truth box of the whole split, evaluated or not;
5. the normal error of the k-th detection in score order uses the normal of the k-th detection in
   *input* order; it is arccos of the float32 dot product without clamping, so a dot product that rounds
   above 1 (nearly identical normals) gives NaN and fails; a missing ground-truth normal counts 180 deg,
   a missing predicted normal is replaced by (1, 1, 1) / sqrt(3);
6. axes are decoded to integer segments by the authors' decoder (``decode_axis_official``), and a
   degenerate predicted *translation* segment zeroes the *rotation* EA of that detection (the authors'
   translation loop writes into the rotation matrix);
7. a detection of the wrong type is a false positive of its own type; the best-IoU box is chosen among
   all types;
8. an annotated translation segment through the box centre encodes to (0, 0) and decodes to a vertical
   line (spec 2.4); ties in score are ordered stably (``torch.sort`` leaves their order unspecified).

``strict`` (the default) differs as follows:

1. the unit is a frame, with any number of ground-truth parts; records of the same keyframe are merged;
2. every detection counts: detections on negative frames and with any IoU are false positives;
3. ``npos`` counts the parts of the evaluated frames only (see :class:`arti3d.eval.predictions.Coverage`);
4. each detection uses its own normal; the error is the clamped angle between unit normals; a missing
   normal on either side fails the normal levels;
5. axes are exact float lines clipped to the image (``axis_line_in_image``); a line that misses the image
   scores EA 0; the midpoint normaliser is max(W, H) of the frame;
6. at each level a detection is matched to the best-IoU part *of its own type* that is not yet covered at
   that level (COCO style, so duplicate or overlapping parts are all reachable), then judged against that
   part; ties in IoU go to the first part, ties in score keep the detections' input order (stable sort);
7. as in ``official``, a part without an annotated axis (normal) is never a true positive at the levels
   that need it;
8. an annotated translation segment keeps its direction even through the box centre
   (``encode_translation_axis``).

Both protocols decode and normalise at each frame's own size; the authors' code handles only 640x480.
On synthetic ground truth (one :class:`~arti3d.eval.ground_truth.GtFrame` record per part) ``official``
evaluates each part of a frame as its own record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from arti3d.eval.ea_score import Protocol, ea_score, gt_segment, pred_segment
from arti3d.eval.errors import EvalInputError
from arti3d.eval.ground_truth import GtPart
from arti3d.eval.predictions import EvalFrame
from arti3d.eval.voc_ap import precision_recall, voc_ap
from arti3d.geometry.boxes import box_iou
from arti3d.results import MOTION_TYPES, FrameDetection, MotionType

__all__ = ["LEVELS", "ApResult", "Level", "MatchConfig", "articulation_ap"]

Level = Literal["bbox", "bbox+axis", "bbox+normal", "bbox+axis+normal"]
LEVELS: tuple[Level, ...] = ("bbox", "bbox+axis", "bbox+normal", "bbox+axis+normal")


@dataclass(frozen=True, slots=True, kw_only=True)
class MatchConfig:
    """Thresholds of the articulation AP (spec 6.4 defaults)."""

    iou_min: float = 0.5
    """A true positive's box IoU must exceed this."""
    ea_min: float = 0.5
    """A true positive's EA-score must exceed this at the axis levels."""
    normal_max_deg: float = 30.0
    """A true positive's normal error must be below this (degrees) at the normal levels."""
    filter_iou: float = 0.7
    """official only: detections whose IoU with the record's box is not above this are ignored."""

    def __post_init__(self) -> None:
        for name in ("iou_min", "ea_min", "filter_iou"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"MatchConfig.{name} must be in [0, 1]. Got {value}")
        if not 0.0 < self.normal_max_deg <= 180.0:
            raise ValueError(f"MatchConfig.normal_max_deg must be in (0, 180]. Got {self.normal_max_deg}")


@dataclass(slots=True)
class _Outcomes:
    scores: dict[MotionType, list[float]] = field(default_factory=lambda: {k: [] for k in MOTION_TYPES})
    tp: dict[tuple[MotionType, Level], list[bool]] = field(
        default_factory=lambda: {(k, lv): [] for k in MOTION_TYPES for lv in LEVELS})
    box_tp_ea: dict[MotionType, list[float]] = field(default_factory=lambda: {k: [] for k in MOTION_TYPES})
    box_tp_normal_deg: dict[MotionType, list[float]] = field(default_factory=lambda: {k: [] for k in MOTION_TYPES})

    def add(self, kind: MotionType, score: float, hits: dict[Level, bool], ea: float, normal_deg: float) -> None:
        self.scores[kind].append(score)
        for level in LEVELS:
            self.tp[(kind, level)].append(hits[level])
        if hits["bbox"]:
            self.box_tp_ea[kind].append(ea)
            self.box_tp_normal_deg[kind].append(normal_deg)


@dataclass(frozen=True, slots=True, kw_only=True)
class ApResult:
    """Articulation AP of one protocol.

    Attributes:
        ap: type -> level -> AP in [0, 1]; None when the type has no ground truth.
        npos: type -> number of ground-truth parts counted.
        detections: type -> number of detections counted (TP or FP).
        curves: type -> level -> (precision, recall) lists, in descending-score order.
        box_tp_ea_mean: type -> mean EA-score of the bbox-level true positives (None if none).
        box_tp_normal_deg_median: type -> median normal error (deg) of the bbox-level true positives
            that have one (None if none).
    """

    ap: dict[str, dict[str, float | None]]
    npos: dict[str, int]
    detections: dict[str, int]
    curves: dict[str, dict[str, tuple[list[float], list[float]]]]
    box_tp_ea_mean: dict[str, float | None]
    box_tp_normal_deg_median: dict[str, float | None]


def _passes(level: Level, box_ok: bool, ea: float, normal_deg: float, cfg: MatchConfig) -> bool:
    axis_ok = ea > cfg.ea_min
    normal_ok = bool(normal_deg < cfg.normal_max_deg)  # NaN fails
    return box_ok and (axis_ok or "axis" not in level) and (normal_ok or "normal" not in level)


def _axis_ea(det: FrameDetection, part: GtPart, protocol: Protocol, width: int, height: int) -> float:
    gt_seg = gt_segment(part, protocol, width, height)
    pred_seg = pred_segment(det, part.kind, protocol, width, height)
    if gt_seg is None or pred_seg is None:
        return 0.0
    if protocol == "official" and part.kind == "rotation":
        tra = pred_segment(det, "translation", protocol, width, height)
        if tra is not None and tra[:2] == tra[2:]:
            return 0.0  # quirk 6: the translation loop zeroes the rotation EA
    return ea_score(pred_seg, gt_seg, float(max(width, height))).ea


def _official_normal_deg(det_normal: tuple[float, ...] | None, gt_normal: tuple[float, ...] | None) -> float:
    """The authors' normal error: float32, prediction normalised, ground truth as stored, no clamp."""
    if gt_normal is None:
        return 180.0
    g = np.asarray(gt_normal, dtype=np.float32)
    if np.linalg.norm(g) > 1.1:
        return 180.0
    p = np.asarray(det_normal if det_normal is not None else (1.0, 1.0, 1.0), dtype=np.float32)
    p = p / np.maximum(np.linalg.norm(p), np.float32(1e-12))
    with np.errstate(invalid="ignore"):
        return math.degrees(float(np.arccos(np.dot(p, g))))


def _strict_normal_deg(det_normal: tuple[float, ...] | None, gt_normal: tuple[float, ...] | None) -> float:
    if det_normal is None or gt_normal is None:
        return math.inf
    p = np.asarray(det_normal, dtype=np.float64)
    g = np.asarray(gt_normal, dtype=np.float64)
    cos = float(np.dot(p, g)) / max(float(np.linalg.norm(p) * np.linalg.norm(g)), 1e-12)
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def _order(dets: tuple[FrameDetection, ...]) -> np.ndarray:
    return np.argsort(-np.asarray([d.score for d in dets], dtype=np.float64), kind="stable")


def _official_unit(dets: tuple[FrameDetection, ...], parts: list[GtPart], frame: EvalFrame, cfg: MatchConfig,
                   out: _Outcomes) -> None:
    if not dets or not parts:
        return
    if len(parts) > 1:
        raise EvalInputError(f"clip {frame.gt.clip!r} frame {frame.gt.frame_index}: a record with {len(parts)} "
                             "boxes; the official protocol supports one box per record (use --protocol strict)")
    part = parts[0]
    iou = box_iou([d.box_xyxy_px for d in dets], [part.box_xyxy_px])[:, 0]
    covered: dict[Level, bool] = dict.fromkeys(LEVELS, False)
    for rank, idx in enumerate(_order(dets)):
        if not iou[idx] > cfg.filter_iou:
            continue
        det = dets[idx]
        ea = _axis_ea(det, part, "official", frame.gt.width, frame.gt.height)
        normal_deg = _official_normal_deg(dets[rank].plane_normal, part.normal)  # quirk 5: index ``rank``
        box_ok = det.kind == part.kind and bool(iou[idx] > cfg.iou_min)
        hits: dict[Level, bool] = {}
        for level in LEVELS:
            hits[level] = not covered[level] and _passes(level, box_ok, ea, normal_deg, cfg)
            covered[level] = covered[level] or hits[level]
        out.add(det.kind, det.score, hits, ea, normal_deg)


def _strict_frame(frame: EvalFrame, cfg: MatchConfig, out: _Outcomes) -> None:
    dets, parts = frame.detections, frame.gt.parts
    if not dets:
        return
    iou = box_iou([d.box_xyxy_px for d in dets], [p.box_xyxy_px for p in parts]) if parts else None
    covered: dict[Level, set[int]] = {level: set() for level in LEVELS}
    for idx in _order(dets):
        det = dets[idx]
        same = [g for g, p in enumerate(parts) if p.kind == det.kind]
        if iou is None or not same:
            out.add(det.kind, det.score, dict.fromkeys(LEVELS, False), 0.0, math.inf)
            continue
        errors: dict[int, tuple[float, float]] = {}  # part -> (EA, normal error), computed once
        hits: dict[Level, bool] = {}
        diag = same[int(np.argmax(iou[idx, same]))]  # the part whose EA / normal error ``out`` records
        for level in LEVELS:  # COCO-style: the best-IoU part not yet covered at this level
            free = [g for g in same if g not in covered[level]]
            if not free:
                hits[level] = False
                continue
            g = free[int(np.argmax(iou[idx, free]))]
            if g not in errors:
                errors[g] = (_axis_ea(det, parts[g], "strict", frame.gt.width, frame.gt.height),
                             _strict_normal_deg(det.plane_normal, parts[g].normal))
            hits[level] = _passes(level, bool(iou[idx, g] > cfg.iou_min), *errors[g], cfg)
            if hits[level]:
                covered[level].add(g)
            if level == "bbox":
                diag = g
        if diag not in errors:
            errors[diag] = (_axis_ea(det, parts[diag], "strict", frame.gt.width, frame.gt.height),
                            _strict_normal_deg(det.plane_normal, parts[diag].normal))
        out.add(det.kind, det.score, hits, *errors[diag])


def articulation_ap(frames: list[EvalFrame], protocol: Protocol, npos: dict[MotionType, int],
                    config: MatchConfig | None = None) -> ApResult:
    """Match detections to ground truth and compute AP per type and level.

    Args:
        frames: the evaluated frames.
        protocol: "strict" or "official" (see the module docstring).
        npos: type -> number of ground-truth parts (official: of the whole split; strict: of ``frames``).
        config: thresholds (default: spec 6.4).
    """
    cfg = config or MatchConfig()
    out = _Outcomes()
    for frame in frames:
        if protocol == "official":
            for record in frame.gt.records:
                _official_unit(frame.detections, [frame.gt.parts[i] for i in record], frame, cfg, out)
        else:
            _strict_frame(frame, cfg, out)
    return _summarise(out, npos)


def _summarise(out: _Outcomes, npos: dict[MotionType, int]) -> ApResult:
    ap: dict[str, dict[str, float | None]] = {}
    curves: dict[str, dict[str, tuple[list[float], list[float]]]] = {}
    for kind in MOTION_TYPES:
        n = npos.get(kind, 0)
        ap[kind], curves[kind] = {}, {}
        for level in LEVELS:
            tp = out.tp[(kind, level)]
            ap[kind][level] = voc_ap(out.scores[kind], tp, n) if n > 0 else None
            if n > 0 and tp:
                prec, rec = precision_recall(out.scores[kind], tp, n)
                curves[kind][level] = (prec.tolist(), rec.tolist())
    ea_mean = {k: (float(np.mean(v)) if v else None) for k, v in out.box_tp_ea.items()}
    finite = {k: [x for x in v if math.isfinite(x)] for k, v in out.box_tp_normal_deg.items()}
    normal_med = {k: (float(np.median(v)) if v else None) for k, v in finite.items()}
    return ApResult(ap=ap, npos={k: int(npos.get(k, 0)) for k in MOTION_TYPES},
                    detections={k: len(v) for k, v in out.scores.items()}, curves=curves,
                    box_tp_ea_mean=ea_mean, box_tp_normal_deg_median=normal_med)
