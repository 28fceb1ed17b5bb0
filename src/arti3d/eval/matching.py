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
   scores EA 0; both lines are first mapped onto a ``MatchConfig.ea_size_px`` image (default 640x480, the
   authors' frame size, so EA means what it means in the paper; the identity on 640x480 ground truth) and
   clipped there, and the midpoint normaliser is max(W, H) of that image (``ea_size_px = None``: of the
   frame itself);
6. at each level a detection is matched to the best-IoU part *of its own type* that is not yet covered at
   that level (COCO style, so duplicate or overlapping parts are all reachable), then judged against that
   part; ties in IoU go to the first part, ties in score keep the detections' input order (stable sort);
7. as in ``official``, a part without an annotated axis (normal) is never a true positive at the levels
   that need it;
8. an annotated translation segment keeps its direction even through the box centre
   (``encode_translation_axis``);
9. a translation part whose annotation is a direction only (``GtPart.direction_only``: realvideo_dev.json,
   where the segment starts at the box centre and is cut at the border) is hit at the axis levels when the
   predicted translation line is within ``MatchConfig.direction_max_deg`` (20 deg) of the annotated one,
   measured as undirected lines (the network's translation axis has no sign) in the frame's own pixels;
10. in a frame marked ``GtFrame.ignore_unmatched`` (another, unannotated part moves) a detection whose
    box IoU with every annotated part is at most ``iou_min`` is ignored (neither TP nor FP);
11. it also reports the class-agnostic part AP (``ApResult.part_ap``, bbox level only): every detection
    with score >= ``MatchConfig.part_score_min`` (0.05) counts as a "part" whatever its type, every
    ground-truth part counts whatever its kind (including untyped DoorDetect boxes), and matching is the
    same COCO-style best-IoU rule with IoU > ``iou_min``. The official protocol leaves it None.

Both protocols decode and normalise at each frame's own size; the authors' code handles only 640x480.
On synthetic ground truth (one :class:`~arti3d.eval.ground_truth.GtFrame` record per part) ``official``
evaluates each part of a frame as its own record. Both protocols record which ground-truth parts were
covered at each level (``ApResult.covered``), from which the evaluation counts matched parts per clip.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from arti3d.eval.ea_score import Protocol, ea_score, gt_segment, pred_segment
from arti3d.eval.errors import EvalInputError
from arti3d.eval.ground_truth import GtPart
from arti3d.eval.predictions import EvalFrame, rescale_detection
from arti3d.eval.voc_ap import precision_recall, voc_ap
from arti3d.geometry.axis2d import rescale_line
from arti3d.geometry.boxes import box_iou
from arti3d.results import MOTION_TYPES, FrameDetection, MotionType

__all__ = ["LEVELS", "PART", "ApResult", "Level", "MatchConfig", "articulation_ap", "line_angle_deg"]

Level = Literal["bbox", "bbox+axis", "bbox+normal", "bbox+axis+normal"]
LEVELS: tuple[Level, ...] = ("bbox", "bbox+axis", "bbox+normal", "bbox+axis+normal")
#: Key of the class-agnostic part AP (bbox level) in ``ApResult.covered`` and the outcome tables.
PART = "part"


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
    ea_size_px: tuple[int, int] | None = (640, 480)
    """strict only: (W, H) in pixels of the image both axis lines are mapped onto (and clipped to) for the
    EA-score, the authors' 640x480 by default; None: each frame's own size."""
    direction_max_deg: float = 20.0
    """strict only: largest angle (degrees) between predicted and annotated translation lines for a hit at
    the axis levels, for parts annotated with a direction only (``GtPart.direction_only``)."""
    part_score_min: float = 0.05
    """strict only: the class-agnostic part AP counts detections with at least this score."""

    def __post_init__(self) -> None:
        for name in ("iou_min", "ea_min", "filter_iou", "part_score_min"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"MatchConfig.{name} must be in [0, 1]. Got {value}")
        if not 0.0 < self.normal_max_deg <= 180.0:
            raise ValueError(f"MatchConfig.normal_max_deg must be in (0, 180]. Got {self.normal_max_deg}")
        if not 0.0 <= self.direction_max_deg <= 90.0:
            raise ValueError(f"MatchConfig.direction_max_deg must be in [0, 90]. Got {self.direction_max_deg}")
        size = self.ea_size_px
        if size is not None and not (len(size) == 2 and all(isinstance(v, int) and v > 1 for v in size)):
            raise ValueError(f"MatchConfig.ea_size_px must be None or two integers > 1 (W, H). Got {size!r}")


_KEYS: tuple[str, ...] = (*MOTION_TYPES, PART)


@dataclass(slots=True)
class _Outcomes:
    scores: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in _KEYS})
    tp: dict[tuple[str, Level], list[bool]] = field(
        default_factory=lambda: {(k, lv): [] for k in _KEYS for lv in LEVELS})
    box_tp_ea: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in _KEYS})
    box_tp_normal_deg: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in _KEYS})
    covered: dict[str, set[tuple[str, int, int]]] = field(default_factory=lambda: {k: set() for k in (*LEVELS, PART)})

    def add(self, kind: str, score: float, hits: dict[Level, bool], ea: float, normal_deg: float) -> None:
        self.scores[kind].append(score)
        for level in LEVELS:
            self.tp[(kind, level)].append(hits.get(level, False))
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
        part_ap: class-agnostic part-box AP (strict protocol; None in official or without ground truth).
        part_npos: ground-truth parts it counts (any kind).
        part_detections: detections it counts (score >= ``MatchConfig.part_score_min``).
        covered: level (or "part") -> the (clip, frame index, part index) of every ground-truth part
            matched by a true positive at that level.
    """

    ap: dict[str, dict[str, float | None]]
    npos: dict[str, int]
    detections: dict[str, int]
    curves: dict[str, dict[str, tuple[list[float], list[float]]]]
    box_tp_ea_mean: dict[str, float | None]
    box_tp_normal_deg_median: dict[str, float | None]
    part_ap: float | None = None
    part_npos: int = 0
    part_detections: int = 0
    covered: dict[str, frozenset[tuple[str, int, int]]] = field(default_factory=dict)


def _passes(level: Level, box_ok: bool, axis_ok: bool, normal_deg: float, cfg: MatchConfig) -> bool:
    normal_ok = bool(normal_deg < cfg.normal_max_deg)  # NaN fails
    return box_ok and (axis_ok or "axis" not in level) and (normal_ok or "normal" not in level)


def line_angle_deg(a: tuple[float, ...] | None, b: tuple[float, ...] | None) -> float:
    """Angle in [0, 90] degrees between two image lines given by their normals' (sin t, cos t) (an axis's
    first two parameters), regardless of direction; inf when either is missing or (0, 0).

    >>> round(line_angle_deg((0.0, 1.0), (1.0, 0.0)), 6), round(line_angle_deg((0.0, 1.0), (0.0, -1.0)), 6)
    (90.0, 0.0)
    """
    if a is None or b is None:
        return math.inf
    na, nb = math.hypot(a[0], a[1]), math.hypot(b[0], b[1])
    if na == 0.0 or nb == 0.0:
        return math.inf
    cos = abs(a[0] * b[0] + a[1] * b[1]) / (na * nb)
    return math.degrees(math.acos(min(1.0, cos)))


def _rescaled_part(part: GtPart, sx: float, sy: float) -> GtPart:
    """``part`` in an image scaled by (sx, sy): box and axes mapped (each axis the same line); the
    official encodings are dropped (the strict protocol does not read them)."""
    x1, y1, x2, y2 = part.box_xyxy_px
    rot = tra = None
    if part.rotation_axis is not None:
        rot = rescale_line(*part.rotation_axis, 1.0 / sx, 1.0 / sy)
    if part.translation_axis is not None:
        tra = rescale_line(*part.translation_axis, 0.0, 1.0 / sx, 1.0 / sy)[:2]
    return dataclasses.replace(part, box_xyxy_px=(x1 * sx, y1 * sy, x2 * sx, y2 * sy), rotation_axis=rot,
                               translation_axis=tra, official_rotation_axis=None, official_translation_axis=None)


def _axis_hit(det: FrameDetection, part: GtPart, protocol: Protocol, width: int, height: int,
              cfg: MatchConfig) -> tuple[float, bool]:
    """(EA-score, hit at the axis levels) of ``det`` against ``part`` (module docstring, strict 5 and 9)."""
    size = cfg.ea_size_px
    if protocol == "strict" and size is not None and size != (width, height):
        sx, sy = size[0] / width, size[1] / height
        ea = _axis_ea(rescale_detection(det, sx, sy), _rescaled_part(part, sx, sy), protocol, *size)
    else:
        ea = _axis_ea(det, part, protocol, width, height)
    if protocol == "strict" and part.kind == "translation" and part.direction_only:
        return ea, line_angle_deg(det.translation_axis, part.translation_axis) <= cfg.direction_max_deg
    return ea, ea > cfg.ea_min


def _axis_ea(det: FrameDetection, part: GtPart, protocol: Protocol, width: int, height: int) -> float:
    if part.kind == "part":  # an untyped part carries no axis
        return 0.0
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


def _official_unit(dets: tuple[FrameDetection, ...], record: tuple[int, ...], frame: EvalFrame, cfg: MatchConfig,
                   out: _Outcomes) -> None:
    parts = [frame.gt.parts[i] for i in record]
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
        ea, axis_ok = _axis_hit(det, part, "official", frame.gt.width, frame.gt.height, cfg)
        normal_deg = _official_normal_deg(dets[rank].plane_normal, part.normal)  # quirk 5: index ``rank``
        box_ok = det.kind == part.kind and bool(iou[idx] > cfg.iou_min)
        hits: dict[Level, bool] = {}
        for level in LEVELS:
            hits[level] = not covered[level] and _passes(level, box_ok, axis_ok, normal_deg, cfg)
            covered[level] = covered[level] or hits[level]
        out.add(det.kind, det.score, hits, ea, normal_deg)
    for level in LEVELS:
        if covered[level]:
            out.covered[level].add((frame.gt.clip, frame.gt.frame_index, record[0]))


def _strict_errors(det: FrameDetection, part: GtPart, frame: EvalFrame, cfg: MatchConfig) -> tuple[float, bool, float]:
    """(EA-score, axis hit, normal error in degrees) of ``det`` against ``part``."""
    ea, axis_ok = _axis_hit(det, part, "strict", frame.gt.width, frame.gt.height, cfg)
    return ea, axis_ok, _strict_normal_deg(det.plane_normal, part.normal)


def _strict_frame(frame: EvalFrame, cfg: MatchConfig, out: _Outcomes, agnostic: bool = False) -> None:
    """Match one frame's detections (``agnostic``: the class-agnostic part AP, bbox level only)."""
    dets, parts = frame.detections, frame.gt.parts
    if agnostic:
        dets = tuple(d for d in dets if d.score >= cfg.part_score_min)
    if not dets:
        return
    levels: tuple[Level, ...] = ("bbox",) if agnostic else LEVELS
    iou = box_iou([d.box_xyxy_px for d in dets], [p.box_xyxy_px for p in parts]) if parts else None
    covered: dict[Level, set[int]] = {level: set() for level in levels}
    for idx in _order(dets):
        det = dets[idx]
        if frame.gt.ignore_unmatched and not (iou is not None and bool(np.max(iou[idx]) > cfg.iou_min)):
            continue  # strict 10: perhaps the unannotated moving part
        key = PART if agnostic else det.kind
        same = list(range(len(parts))) if agnostic else [g for g, p in enumerate(parts) if p.kind == det.kind]
        if iou is None or not same:
            out.add(key, det.score, dict.fromkeys(LEVELS, False), 0.0, math.inf)
            continue
        errors: dict[int, tuple[float, bool, float]] = {}  # part -> (EA, axis hit, normal error), computed once
        hits: dict[Level, bool] = dict.fromkeys(LEVELS, False)
        diag = same[int(np.argmax(iou[idx, same]))]  # the part whose EA / normal error ``out`` records
        for level in levels:  # COCO-style: the best-IoU part not yet covered at this level
            free = [g for g in same if g not in covered[level]]
            if not free:
                continue
            g = free[int(np.argmax(iou[idx, free]))]
            if level == "bbox":
                diag = g
            box_ok = bool(iou[idx, g] > cfg.iou_min)
            if agnostic:
                hits[level] = box_ok
            else:
                if g not in errors:
                    errors[g] = _strict_errors(det, parts[g], frame, cfg)
                ea, axis_ok, normal_deg = errors[g]
                hits[level] = _passes(level, box_ok, axis_ok, normal_deg, cfg)
            if hits[level]:
                covered[level].add(g)
        if agnostic:
            out.add(key, det.score, hits, 0.0, math.inf)
            continue
        if diag not in errors:
            errors[diag] = _strict_errors(det, parts[diag], frame, cfg)
        ea, _, normal_deg = errors[diag]
        out.add(key, det.score, hits, ea, normal_deg)
    for level, gs in covered.items():
        out.covered[PART if agnostic else level].update((frame.gt.clip, frame.gt.frame_index, g) for g in gs)


def articulation_ap(frames: list[EvalFrame], protocol: Protocol, npos: dict[MotionType, int],
                    config: MatchConfig | None = None) -> ApResult:
    """Match detections to ground truth and compute AP per type and level, and (strict) the class-agnostic
    part AP.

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
                _official_unit(frame.detections, record, frame, cfg, out)
        else:
            _strict_frame(frame, cfg, out)
            _strict_frame(frame, cfg, out, agnostic=True)
    part_npos = sum(len(f.gt.parts) for f in frames) if protocol == "strict" else 0
    return _summarise(out, npos, part_npos)


def _summarise(out: _Outcomes, npos: dict[MotionType, int], part_npos: int) -> ApResult:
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
    ea_mean: dict[str, float | None] = {k: (float(np.mean(out.box_tp_ea[k])) if out.box_tp_ea[k] else None)
                                        for k in MOTION_TYPES}
    finite = {k: [x for x in out.box_tp_normal_deg[k] if math.isfinite(x)] for k in MOTION_TYPES}
    normal_med: dict[str, float | None] = {k: (float(np.median(v)) if v else None) for k, v in finite.items()}
    part_ap = voc_ap(out.scores[PART], out.tp[(PART, "bbox")], part_npos) if part_npos > 0 else None
    return ApResult(ap=ap, npos={k: int(npos.get(k, 0)) for k in MOTION_TYPES},
                    detections={k: len(out.scores[k]) for k in MOTION_TYPES}, curves=curves,
                    box_tp_ea_mean=ea_mean, box_tp_normal_deg_median=normal_med, part_ap=part_ap,
                    part_npos=part_npos, part_detections=len(out.scores[PART]),
                    covered={k: frozenset(v) for k, v in out.covered.items()})
