"""Motion evidence: how much each detected part moves between nearby frames, the camera's own motion removed.

Pixels: each frame's own (boxes xyxy); the analysis runs on grey images downscaled to at most
``MotionEvidenceConfig.analysis_side_px`` (aspect kept), and residuals are grey levels (0-255).

For a frame t and a neighbour n (an earlier or later frame), n is warped onto t by a homography fitted on ORB
features with RANSAC (the static background dominates the matches, so this removes camera shake and pans;
the identity when no homography can be fitted), and the residual is ``|I_t - warp(I_n)|``, blurred. The
evidence of a box is the mean residual inside it minus the median residual of the whole frame (what the
homography leaves everywhere: sensor noise, compression, parallax), averaged over the neighbours.

A part that articulates moves; a closed door or drawer front that only looks like one does not. The pipeline
multiplies each detection's score by :func:`motion_factor` of its evidence, between ``static_factor`` (no
motion) and 1 (clear motion), so that per-frame scores say "a part that is being articulated here".
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.results import FrameDetection

__all__ = ["MotionEvidenceConfig", "box_evidence", "motion_factor", "neighbour_positions", "rescore_by_motion",
           "rescore_frame", "residual_map"]


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionEvidenceConfig:
    """Settings of the motion evidence and of the rescoring it drives."""

    gap_s: float = 0.1
    """Time between a frame and the neighbours it is compared with, seconds (a door opening over 1-2 s sweeps
    several percent of its width in 0.1 s; camera parallax stays small)."""
    analysis_side_px: int = 320
    """Frames are analysed at most this many pixels on their longer side."""
    orb_features: int = 600
    """ORB keypoints per frame for the camera homography."""
    min_inliers: int = 15
    """RANSAC inliers needed to trust the homography (else the identity)."""
    blur_px: int = 5
    """Box-blur size of the residual, analysis pixels (odd)."""
    static_grey: float = 1.0
    """Evidence (grey levels above the frame's median residual) at or below which a part counts as static."""
    moving_grey: float = 5.0
    """Evidence at or above which a part counts as clearly moving."""
    static_factor: float = 0.35
    """Score multiplier of a static detection (1 for a clearly moving one, linear in between)."""

    def __post_init__(self) -> None:
        if not self.gap_s > 0:
            raise ValueError(f"MotionEvidenceConfig.gap_s must be positive. Got {self.gap_s}")
        if self.analysis_side_px < 32 or self.orb_features < 10 or self.min_inliers < 4:
            raise ValueError("MotionEvidenceConfig: analysis_side_px >= 32, orb_features >= 10 and min_inliers >= 4"
                             f" are needed. Got {self.analysis_side_px}, {self.orb_features}, {self.min_inliers}")
        if self.blur_px < 1 or self.blur_px % 2 == 0:
            raise ValueError(f"MotionEvidenceConfig.blur_px must be a positive odd integer. Got {self.blur_px}")
        if not 0.0 <= self.static_grey < self.moving_grey:
            raise ValueError(f"MotionEvidenceConfig needs 0 <= static_grey < moving_grey. Got "
                             f"{self.static_grey}, {self.moving_grey}")
        if not 0.0 <= self.static_factor <= 1.0:
            raise ValueError(f"MotionEvidenceConfig.static_factor must be in [0, 1]. Got {self.static_factor}")


def _grey(rgb: NDArray[np.uint8], side_px: int) -> NDArray[np.uint8]:
    h, w = rgb.shape[:2]
    s = min(1.0, side_px / max(h, w))
    grey = cast("NDArray[np.uint8]", cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    if s < 1.0:
        grey = cast("NDArray[np.uint8]", cv2.resize(grey, (max(1, round(w * s)), max(1, round(h * s))),
                                                    interpolation=cv2.INTER_AREA))
    return grey


def _homography(src: NDArray[np.uint8], dst: NDArray[np.uint8], cfg: MotionEvidenceConfig,
                mask: NDArray[np.uint8] | None) -> NDArray[np.float64]:
    """Homography mapping ``src`` pixels onto ``dst`` from features where ``mask`` is set (identity when it
    cannot be fitted)."""
    orb = cv2.ORB.create(nfeatures=cfg.orb_features)
    k1, d1 = orb.detectAndCompute(src, mask)
    k2, d2 = orb.detectAndCompute(dst, mask)
    if d1 is None or d2 is None or len(k1) < cfg.min_inliers or len(k2) < cfg.min_inliers:
        return np.eye(3)
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(d1, d2)
    if len(matches) < cfg.min_inliers:
        return np.eye(3)
    p1 = np.asarray([k1[m.queryIdx].pt for m in matches], dtype=np.float32)
    p2 = np.asarray([k2[m.trainIdx].pt for m in matches], dtype=np.float32)
    h, inliers = cv2.findHomography(p1, p2, cv2.RANSAC, 3.0)
    if h is None or inliers is None or int(inliers.sum()) < cfg.min_inliers:
        return np.eye(3)
    return np.asarray(h, dtype=np.float64)


def _background_mask(shape: tuple[int, int], boxes: Sequence[Sequence[float]], scale: float) -> NDArray[np.uint8]:
    """255 outside the (10 % enlarged) boxes, 0 inside: where camera-motion features may come from."""
    mask = np.full(shape, 255, np.uint8)
    for x1, y1, x2, y2 in boxes:
        pad_x, pad_y = 0.1 * (x2 - x1), 0.1 * (y2 - y1)
        c1, r1 = max(0, int((x1 - pad_x) * scale)), max(0, int((y1 - pad_y) * scale))
        c2, r2 = int(np.ceil((x2 + pad_x) * scale)), int(np.ceil((y2 + pad_y) * scale))
        mask[r1:r2, c1:c2] = 0
    return mask


def residual_map(frame_rgb: NDArray[np.uint8], neighbour_rgb: NDArray[np.uint8],
                 cfg: MotionEvidenceConfig = MotionEvidenceConfig(),
                 exclude_boxes_xyxy_px: Sequence[Sequence[float]] = ()) -> NDArray[np.float32]:
    """Blurred ``|I_t - warp(I_n)|`` at the analysis size (grey levels); pixels the warp leaves empty are NaN.

    The camera homography is fitted on features outside ``exclude_boxes_xyxy_px`` (frame pixels: the
    detected parts, which may move and would otherwise pull the fit when they are the most textured thing)."""
    if frame_rgb.shape != neighbour_rgb.shape:
        raise ValueError(f"frames must have the same size. Got {frame_rgb.shape} and {neighbour_rgb.shape}")
    a = _grey(frame_rgb, cfg.analysis_side_px)
    b = _grey(neighbour_rgb, cfg.analysis_side_px)
    mask = _background_mask(a.shape, exclude_boxes_xyxy_px, a.shape[1] / frame_rgb.shape[1]) \
        if len(exclude_boxes_xyxy_px) else None
    hom = _homography(b, a, cfg, mask)
    size = (a.shape[1], a.shape[0])
    warped = cv2.warpPerspective(b, hom, size, flags=cv2.INTER_LINEAR)
    valid = cv2.warpPerspective(np.ones_like(b), hom, size, flags=cv2.INTER_NEAREST) > 0
    diff = cast("NDArray[np.float32]", cv2.blur(cv2.absdiff(a, warped).astype(np.float32), (cfg.blur_px, cfg.blur_px)))
    diff[~valid] = np.nan
    return diff


def box_evidence(residual: NDArray[np.float32], box_xyxy_px: Sequence[float], frame_size: tuple[int, int]) -> float:
    """Mean residual inside the box (frame pixels) minus the frame's median residual, grey levels (>= 0 mostly)."""
    width, height = frame_size
    h, w = residual.shape
    sx, sy = w / width, h / height
    x1, y1, x2, y2 = (float(v) for v in box_xyxy_px)
    c1, c2 = int(np.clip(np.floor(x1 * sx), 0, w - 1)), int(np.clip(np.ceil(x2 * sx), 1, w))
    r1, r2 = int(np.clip(np.floor(y1 * sy), 0, h - 1)), int(np.clip(np.ceil(y2 * sy), 1, h))
    inside = residual[r1:max(r2, r1 + 1), c1:max(c2, c1 + 1)]
    if not np.isfinite(inside).any():
        return 0.0
    return float(np.nanmean(inside) - np.nanmedian(residual))


def motion_factor(evidence: float, cfg: MotionEvidenceConfig = MotionEvidenceConfig()) -> float:
    """Score multiplier for a box with ``evidence``: ``static_factor`` when static, 1 when clearly moving."""
    t = (evidence - cfg.static_grey) / (cfg.moving_grey - cfg.static_grey)
    return float(cfg.static_factor + (1.0 - cfg.static_factor) * np.clip(t, 0.0, 1.0))


def rescore_frame(detections: Sequence[FrameDetection], rgb: NDArray[np.uint8],
                  neighbours: Sequence[NDArray[np.uint8]], cfg: MotionEvidenceConfig = MotionEvidenceConfig(),
                  ) -> list[FrameDetection]:
    """The detections of one frame, each score times :func:`motion_factor` of its evidence against
    ``neighbours`` (frames about ``cfg.gap_s`` before and after); unchanged without neighbours."""
    if not detections or not neighbours:
        return list(detections)
    size = (rgb.shape[1], rgb.shape[0])
    boxes = [d.box_xyxy_px for d in detections]
    maps = [residual_map(rgb, n, cfg, boxes) for n in neighbours]
    out = []
    for det in detections:
        evidence = float(np.mean([box_evidence(m, det.box_xyxy_px, size) for m in maps]))
        out.append(replace(det, score=det.score * motion_factor(evidence, cfg)))
    return out


def neighbour_positions(times_s: Sequence[float], i: int, gap_s: float) -> list[int]:
    """Positions of the frames nearest to ``times_s[i] - gap_s`` (before ``i``) and ``+ gap_s`` (after it)."""
    t = np.asarray(times_s, dtype=np.float64)
    out = []
    if i > 0:
        out.append(int(np.argmin(np.abs(t[:i] - (t[i] - gap_s)))))
    if i + 1 < len(t):
        out.append(i + 1 + int(np.argmin(np.abs(t[i + 1:] - (t[i] + gap_s)))))
    return out


def rescore_by_motion(detections: Sequence[Sequence[FrameDetection]], frame: Callable[[int], NDArray[np.uint8]],
                      times_s: Sequence[float], cfg: MotionEvidenceConfig = MotionEvidenceConfig(),
                      ) -> list[list[FrameDetection]]:
    """:func:`rescore_frame` for every analysed frame of a video.

    Args:
        detections: per analysed frame, in order (the pipeline's list).
        frame: RGB of analysed frame ``i`` (position in ``detections``, not the video frame index).
        times_s: timestamp of each analysed frame, seconds; the neighbours of frame ``i`` are the analysed
            frames nearest to ``cfg.gap_s`` before and after it.

    A video of one analysed frame has no motion to measure: its detections are returned unchanged.
    """
    if len(times_s) != len(detections):
        raise ValueError(f"one timestamp per analysed frame is needed. Got {len(times_s)} for {len(detections)}")
    return [rescore_frame(dets, frame(i), [frame(j) for j in neighbour_positions(times_s, i, cfg.gap_s)], cfg)
            if dets else list(dets) for i, dets in enumerate(detections)]
