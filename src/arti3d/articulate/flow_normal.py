"""The paper's Flow+Normal baseline: per-frame detections from the optical flow alone. Pixels: working pixels.

Qian et al. 2022, section 5 ("Bottom-up Optical Flow and Surface Normal Change (Flow+Normal)") and Table 2.
Pixels are the analysed (working) frames' own, (u, v) with integer values at pixel centres
(``arti3d.conventions``); normals are in the camera frame. The paper uses RAFT flow and OASIS normal maps; here
the flow is the pipeline's own (:mod:`arti3d.flow`: DIS, camera motion removed by a background homography), and
there is no normal network. Per analysed frame ``i``:

1. **Magnitude map**: ``|residual flow|`` from ``i`` to its flow partner (the analysed frame ``gap_s`` later,
   :meth:`arti3d.flow.VideoFlow.partner`; at the end of the video the frame ``gap_s`` earlier), at the flow's
   analysis size, expressed in pixels of a frame ``reference_side_px`` on its longer side per ``gap_s`` of
   time (so the thresholds below mean the same at any resolution and stride). People (the person masks, grown
   by ``person_margin`` of the longer side, since the flow of a moving arm bleeds into its surroundings) are
   masked out, as the paper masks its maps with a human segmenter.
2. **Recognition score**: logistic regression on the fraction of unmasked pixels above each of
   ``thresholds_px`` (the paper's feature vector). The weights (:data:`FITTED_WEIGHTS`) were fitted by
   :func:`fit_recognition_weights` on synthetic training clips (``benchmarks/bench_methods.py --fit``: 12
   clips of ``arti3d synth --seed 4242``, a frame labelled positive inside a ground-truth articulation's
   moving window, as the real annotations label a frame), never on the real dev set or the held-out synthetic
   clips the methods are compared on. The fit is not monotone: a large fraction of fast-moving pixels (the
   camera's parallax, a person's unmasked edges) lowers the score.
3. **Boxes**: the map thresholded at ``box_threshold_px``, opened with a 3x3 kernel, and the tightest box of
   each of the ``max_boxes`` largest 8-connected components covering at least ``min_box_area`` of the image
   (default: one box, the largest moving region, as the paper's "thresholding and finding the tightest
   enclosing box"). Each box's detection carries the component as its mask and the frame's score.
4. **Rotation axis**: "perpendicular to the mean flow change in the bounding box (flow tends to increase away
   from hinges)": a least-squares plane ``m = a + g . (p - c)`` fitted to the magnitudes ``m`` of the
   component's pixels ``p`` (``c`` the box centre); the hinge is the line perpendicular to ``g`` where the fit
   reaches zero (``c - (a / |g|) g / |g|``), kept inside the box (at most at its edge on the low side).
5. **Translation axis**: along the mean residual flow vector over the component.
6. **Type** (the paper does not say how it decides): rotation when the fitted magnitude changes across the box
   by at least ``rotation_min_change`` times its mean (``|g| * extent / mean(m)``, ``extent`` the box's extent
   along ``g``; a door turning about an edge goes from 0 at the hinge to twice its mean at the free edge: 2),
   else translation (a front sliding as one piece moves its pixels alike: about 0).
7. **Normal**: the mean of the detector's plane normals of the frame's detections whose box overlaps the flow
   box, weighted by score x IoU (the only normal predictor available; the paper averages a normal map in the
   box); None when no detection overlaps. The paper's second cue, the change of the normal map, is therefore
   not used for recognition.

No tracking, no articulations. Frames where nothing moves above the box threshold get no detection.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from arti3d.flow import PairFlow
from arti3d.geometry.axis2d import encode_translation_axis, line_params_from_points
from arti3d.geometry.boxes import box_iou
from arti3d.geometry.masks import mask_to_rle
from arti3d.results import FrameDetection, MotionType

__all__ = ["FITTED_BIAS", "FITTED_WEIGHTS", "FlowNormalConfig", "FrameFlowMap", "PairSource", "detect_frame",
           "fit_recognition_weights", "flow_normal_detections", "frame_flow_map", "recognition_features",
           "recognition_score"]

#: Logistic-regression weights of the recognition features (one per ``FlowNormalConfig.thresholds_px``) and its
#: bias, fitted by ``benchmarks/bench_methods.py --fit`` (see the module docstring).
FITTED_WEIGHTS: tuple[float, ...] = (2.17845, 1.0506, 8.51634, -3.52516, -46.1829, -47.354)
FITTED_BIAS: float = -0.209544


class PairSource(Protocol):
    """What the baseline needs of :class:`arti3d.flow.VideoFlow`."""

    @property
    def times_s(self) -> NDArray[np.float64]: ...

    def __len__(self) -> int: ...

    def partner(self, i: int) -> int | None: ...

    def motion_partner(self, i: int, gap_s: float | None = None) -> int | None: ...

    def pair(self, i: int, j: int) -> PairFlow: ...


@dataclass(frozen=True, slots=True, kw_only=True)
class FlowNormalConfig:
    """Settings of the Flow+Normal baseline (see the module docstring for each step).

    Attributes:
        thresholds_px: magnitude thresholds of the recognition features, pixels of a ``reference_side_px``
            frame per ``gap_s``.
        weights: logistic-regression weight of each feature (:data:`FITTED_WEIGHTS`).
        bias: logistic-regression bias (:data:`FITTED_BIAS`).
        reference_side_px: the longer side, pixels, of the frame the thresholds are expressed in.
        gap_s: the time, seconds, the magnitudes are expressed per (the flow stage's pair gap).
        box_threshold_px: magnitude above which a pixel moves, for the boxes (reference pixels per ``gap_s``;
            of 0.75, 1, 1.5, 2, 3 and 4, the one whose boxes matched the ground truth (IoU > 0.5) on most of the
            training clips' moving frames: 21 %).
        min_box_area: smallest component that makes a box, fraction of the image area.
        max_boxes: most boxes per frame (largest components first).
        person_margin: person masks are grown by this fraction of the image's longer side.
        rotation_min_change: the type test's threshold on the relative magnitude change across the box.
    """

    thresholds_px: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
    weights: tuple[float, ...] = FITTED_WEIGHTS
    bias: float = FITTED_BIAS
    reference_side_px: float = 480.0
    gap_s: float = 0.1
    box_threshold_px: float = 1.0
    min_box_area: float = 0.002
    max_boxes: int = 1
    person_margin: float = 0.02
    rotation_min_change: float = 1.0

    def __post_init__(self) -> None:
        if not self.thresholds_px or not all(math.isfinite(t) and t > 0 for t in self.thresholds_px):
            raise ValueError(f"FlowNormalConfig.thresholds_px must be positive pixels. Got {self.thresholds_px}")
        if len(self.weights) != len(self.thresholds_px):
            raise ValueError(f"FlowNormalConfig.weights must have one weight per threshold "
                             f"({len(self.thresholds_px)}). Got {len(self.weights)}")
        if not all(math.isfinite(w) for w in (*self.weights, self.bias)):
            raise ValueError(f"FlowNormalConfig.weights and bias must be finite. Got {self.weights}, {self.bias}")
        for name in ("reference_side_px", "gap_s", "box_threshold_px", "rotation_min_change"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"FlowNormalConfig.{name} must be a positive number. Got {value}")
        if not 0.0 <= self.min_box_area < 1.0:
            raise ValueError(f"FlowNormalConfig.min_box_area must be in [0, 1). Got {self.min_box_area}")
        if self.max_boxes < 1:
            raise ValueError(f"FlowNormalConfig.max_boxes must be >= 1. Got {self.max_boxes}")
        if not 0.0 <= self.person_margin < 0.5:
            raise ValueError(f"FlowNormalConfig.person_margin must be in [0, 0.5). Got {self.person_margin}")


# --------------------------------------------------------------------------------------------- magnitude map
@dataclass(frozen=True, slots=True, eq=False)
class FrameFlowMap:
    """One frame's camera-compensated flow magnitude (see the module docstring, step 1).

    Attributes:
        pair: the flow it comes from (source = this frame).
        magnitude: (h, w) float32 at the flow's analysis size, reference pixels per ``gap_s``.
        valid: (h, w) bool, the pixels not masked out as people.
        width, height: the working frame's size, pixels.
    """

    pair: PairFlow
    magnitude: NDArray[np.float32]
    valid: NDArray[np.bool_]
    width: int
    height: int


def _flow_pair(flow: PairSource, i: int, gap_s: float) -> tuple[int, int] | None:
    j = flow.motion_partner(i, gap_s)
    return None if j is None else (i, j)


def frame_flow_map(flow: PairSource, i: int, width: int, height: int, occluder: NDArray[np.bool_] | None,
                   config: FlowNormalConfig) -> FrameFlowMap | None:
    """The magnitude map of analysed frame ``i`` (``width`` x ``height`` working pixels), people masked out by
    ``occluder`` (bool (height, width) or None); None for a video of one frame."""
    ij = _flow_pair(flow, i, config.gap_s)
    if ij is None:
        return None
    pair = flow.pair(*ij)
    mag = pair.residual_magnitude()
    h, w = mag.shape
    dt = abs(float(flow.times_s[ij[1]] - flow.times_s[ij[0]]))
    scale = config.reference_side_px / max(h, w) * (config.gap_s / dt if dt > 0 else 1.0)
    valid = np.ones((h, w), dtype=bool)
    if occluder is not None and occluder.any():
        people = cv2.resize(occluder.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
        grow = round(config.person_margin * max(h, w))
        if grow > 0:
            people = cv2.dilate(people, np.ones((2 * grow + 1, 2 * grow + 1), np.uint8))
        valid = people == 0
    return FrameFlowMap(pair=pair, magnitude=(mag * scale).astype(np.float32), valid=valid, width=width,
                        height=height)


# --------------------------------------------------------------------------------------------- recognition
def recognition_features(fmap: FrameFlowMap, thresholds_px: Sequence[float]) -> NDArray[np.float64]:
    """Fraction (K,) of the unmasked pixels whose magnitude is above each of the K thresholds (0 when every
    pixel is masked)."""
    values = fmap.magnitude[fmap.valid]
    if values.size == 0:
        return np.zeros(len(thresholds_px))
    return np.array([float(np.mean(values > t)) for t in thresholds_px])


def recognition_score(features: ArrayLike, weights: ArrayLike, bias: float) -> float:
    """Logistic regression: ``1 / (1 + exp(-(w . f + b)))`` in [0, 1].

    >>> recognition_score([0.5, 0.0], [2.0, 1.0], -1.0)
    0.5
    """
    z = float(np.dot(np.asarray(features, dtype=np.float64), np.asarray(weights, dtype=np.float64)) + bias)
    return float(0.5 * (1.0 + math.tanh(0.5 * z)))  # the logistic function, without overflow


def fit_recognition_weights(features: ArrayLike, labels: ArrayLike, l2: float = 1e-3, iterations: int = 50
                            ) -> tuple[tuple[float, ...], float]:
    """Fit the logistic regression of :func:`recognition_score` by Newton's method (IRLS).

    Features (N, K) are standardised for the fit (an ``l2`` penalty on the standardised weights, none on the
    bias) and the weights mapped back to the raw features. Returns (weights (K,), bias).

    Raises:
        ValueError: shapes disagree, or the labels hold one class only.
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(labels, dtype=np.float64).reshape(-1)
    if x.ndim != 2 or x.shape[0] != y.size:
        raise ValueError(f"features must be (N, K) with N = len(labels) = {y.size}. Got {x.shape}")
    if y.min(initial=1.0) == y.max(initial=0.0):
        raise ValueError("labels must hold both classes (0 and 1)")
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std > 0, std, 1.0)
    z = np.concatenate([(x - mean) / std, np.ones((y.size, 1))], axis=1)
    beta = np.zeros(z.shape[1])
    penalty = np.diag([l2] * (z.shape[1] - 1) + [0.0]) * y.size
    for _ in range(iterations):
        p = 0.5 * (1.0 + np.tanh(0.5 * (z @ beta)))
        grad = z.T @ (p - y) + penalty @ beta
        hess = (z * (p * (1 - p))[:, None]).T @ z + penalty + 1e-9 * np.eye(z.shape[1])
        step = np.linalg.solve(hess, grad)
        beta -= step
        if float(np.max(np.abs(step))) < 1e-10:
            break
    w = beta[:-1] / std
    return tuple(float(v) for v in w), float(beta[-1] - np.dot(w, mean))


# --------------------------------------------------------------------------------------------- boxes, axes
def _components(fmap: FrameFlowMap, config: FlowNormalConfig) -> list[NDArray[np.bool_]]:
    above = ((fmap.magnitude > config.box_threshold_px) & fmap.valid).astype(np.uint8)
    moving = cast("NDArray[np.uint8]", cv2.morphologyEx(above, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)))
    _, labels, stats, _ = cv2.connectedComponentsWithStats(moving, connectivity=8)
    min_area = max(1.0, config.min_box_area * moving.size)
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = [int(k) + 1 for k in np.argsort(-areas, kind="stable") if areas[k] >= min_area]
    return [labels == k for k in order[:config.max_boxes]]


def _overlap_normal(box: tuple[float, float, float, float], detections: Sequence[FrameDetection]
                    ) -> tuple[float, float, float] | None:
    dets = [d for d in detections if d.plane_normal is not None]
    if not dets:
        return None
    iou = box_iou(np.array([box]), np.array([d.box_xyxy_px for d in dets]))[0]
    weights = iou * np.array([d.score for d in dets])
    if not np.any(weights > 0):
        return None
    mean = (weights[:, None] * np.array([d.plane_normal for d in dets], dtype=np.float64)).sum(axis=0)
    norm = float(np.linalg.norm(mean))
    return None if norm == 0.0 else (float(mean[0] / norm), float(mean[1] / norm), float(mean[2] / norm))


def _detection(fmap: FrameFlowMap, component: NDArray[np.bool_], frame_index: int, score: float,
               detections: Sequence[FrameDetection], config: FlowNormalConfig) -> FrameDetection:
    s = fmap.pair.scale  # analysis pixels per working pixel
    rows, cols = np.nonzero(component)
    box = (float(cols.min() / s), float(rows.min() / s), min(float((cols.max() + 1) / s), float(fmap.width)),
           min(float((rows.max() + 1) / s), float(fmap.height)))
    center = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    points = np.stack([(cols + 0.5) / s - 0.5, (rows + 0.5) / s - 0.5], axis=1)  # working pixel centres
    m = fmap.magnitude[rows, cols].astype(np.float64)
    design = np.concatenate([np.ones((m.size, 1)), points - center], axis=1)
    (a, gx, gy), *_ = np.linalg.lstsq(design, m, rcond=None)
    g = np.array([gx, gy])
    g_norm = float(np.linalg.norm(g))
    rotation_axis = None
    kind: MotionType = "translation"
    if g_norm > 0:
        u = g / g_norm
        extent = abs(u[0]) * (box[2] - box[0]) + abs(u[1]) * (box[3] - box[1])
        if g_norm * extent >= config.rotation_min_change * float(m.mean()):
            kind = "rotation"
        depth = float(np.clip(a / g_norm, 0.5, max(0.5, extent / 2)))  # hinge: where the fit reaches 0, in the box
        hinge = center - depth * u
        rotation_axis = line_params_from_points(hinge, hinge + np.array([-u[1], u[0]]), center)
    step = max(1, int(math.sqrt(m.size / 4000)))
    mean_flow = fmap.pair.residual_px(points[::step]).mean(axis=0)
    translation_axis = None
    if float(np.linalg.norm(mean_flow)) > 0:
        translation_axis = encode_translation_axis(np.concatenate([center, center + mean_flow]), center)
    full = cv2.resize(component.astype(np.uint8), (fmap.width, fmap.height), interpolation=cv2.INTER_NEAREST)
    return FrameDetection(frame_index=frame_index, box_xyxy_px=box, score=score, kind=kind,
                          mask=mask_to_rle(full.astype(bool)), plane_normal=_overlap_normal(box, detections),
                          rotation_axis=rotation_axis, translation_axis=translation_axis)


def detect_frame(fmap: FrameFlowMap, frame_index: int, detections: Sequence[FrameDetection],
                 config: FlowNormalConfig) -> list[FrameDetection]:
    """The baseline's detections of one frame (steps 2-7 of the module docstring); ``detections`` are the
    detector's of the same frame, used for their normals only."""
    score = recognition_score(recognition_features(fmap, config.thresholds_px), config.weights, config.bias)
    return [_detection(fmap, c, frame_index, score, detections, config) for c in _components(fmap, config)]


def flow_normal_detections(flow: PairSource, frame_indices: Sequence[int], width: int, height: int,
                           detections: Sequence[Sequence[FrameDetection]] | None = None,
                           occluders: Sequence[NDArray[np.bool_] | None] | None = None,
                           config: FlowNormalConfig | None = None) -> list[list[FrameDetection]]:
    """The Flow+Normal baseline on every analysed frame.

    Args:
        flow: the flow between the analysed frames (``arti3d.flow.VideoFlow``; people should be kept out of its
            camera homography).
        frame_indices: the video frame index of each analysed frame.
        width, height: the working frames' size, pixels.
        detections: the detector's detections per analysed frame (their normals only), or None.
        occluders: person masks (bool (height, width) or None) per analysed frame, or None.
        config: settings (default :class:`FlowNormalConfig()`).

    Returns:
        One list of :class:`FrameDetection` per analysed frame, in working pixels.

    Raises:
        ValueError: ``frame_indices``, ``detections`` or ``occluders`` do not have one entry per analysed frame.
    """
    cfg = config or FlowNormalConfig()
    n = len(flow)
    for name, seq in (("frame_indices", frame_indices), ("detections", detections), ("occluders", occluders)):
        if seq is not None and len(seq) != n:
            raise ValueError(f"flow_normal_detections: {name} must have one entry per analysed frame ({n}). "
                             f"Got {len(seq)}")
    out: list[list[FrameDetection]] = []
    for i in range(n):
        fmap = frame_flow_map(flow, i, width, height, None if occluders is None else occluders[i], cfg)
        dets = () if detections is None else detections[i]
        out.append([] if fmap is None else detect_frame(fmap, int(frame_indices[i]), dets, cfg))
    return out
