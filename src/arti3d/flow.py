"""Camera-compensated dense optical flow between analysed frames, computed once per pair and shared.

Pixels: the working frames' own (the pipeline's analysed frames; (u, v) with integer values at pixel
centres, ``arti3d.conventions``). Flow is computed on grey images downscaled to at most
``FlowConfig.analysis_side_px`` on their longer side and reported back in working pixels.

For a pair of analysed frames (source ``i``, target ``j``):

* ``flow``: OpenCV DIS optical flow from ``i`` to ``j`` (where each source pixel went);
* ``homography``: the camera's own motion, a homography fitted with RANSAC on the flow of background pixels
  (pixels outside the exclusion mask of the source frame: detected parts, people), mapping source pixels to
  where the static scene went in ``j`` (the identity when too few background pixels agree);
* ``residual``: flow minus the homography's displacement, i.e. what moved relative to the room.

:class:`VideoFlow` computes a pair the first time it is asked for and keeps it (up to a memory cap,
least recently used first out), so the articulation fit, the video-level scores and the motion evidence
share one computation per pair. Its ``partner(i)`` is the analysed frame about ``FlowConfig.gap_s`` after
``i``: at 30 fps a door opening over 1-2 s sweeps several pixels in 0.1 s, well above the flow's noise.

DIS assumes a pixel keeps its brightness. Where a frame's exposure jumps (a camera still settling at the start of a
clip, a corrupted frame) its flow is tens of pixels of nothing, so a frame has no partner across such a jump
(:meth:`VideoFlow.steady`, ``FlowConfig.exposure_ratio_max``).
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.io.images import grey_at_most

__all__ = ["FlowConfig", "FrameProvider", "PairFlow", "VideoFlow", "background_homography", "dense_flow"]

_LOG = logging.getLogger(__name__)

#: RGB (H, W, 3) uint8 of analysed frame ``i`` (a position, not a video frame index).
FrameProvider = Callable[[int], NDArray[np.uint8]]

_PRESETS = {"ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST, "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
            "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}


@dataclass(frozen=True, slots=True, kw_only=True)
class FlowConfig:
    """Settings of the optical flow stage.

    Attributes:
        gap_s: time between the two frames of a pair, seconds (the partner of a frame is the analysed frame
            nearest to this much later, at least the next one).
        analysis_side_px: flow is computed at most this many pixels on the longer side (DIS "medium" takes
            about 20 ms per pair at 480x360 on one core).
        preset: OpenCV DIS preset.
        background_step_px: grid step (analysis pixels) of the background samples the homography is fitted on.
        ransac_px: RANSAC reprojection threshold, analysis pixels.
        min_background_inliers: fewest RANSAC inliers that make the homography trusted (else the identity).
        cache_mb: most megabytes of flow fields kept (float16); the least recently used pair goes first.
        exposure_ratio_max: two frames whose mean grey levels differ by more than this factor are not paired
            (:meth:`VideoFlow.steady`). The RBO clips open on the camera's exposure settling: mean grey 38, 26,
            169, 169, 82, 82, 35 over frames 0-6, then a steady climb of under 12 % per 0.1 s. Flow across those
            jumps moved a still microwave door by 25-30 px (the mirrored rbo_microwave01: a track "moving" over
            frames 0-33 was stitched onto the door's motion). inf: frames are always paired.
    """

    gap_s: float = 0.1
    analysis_side_px: int = 480
    preset: Literal["ultrafast", "fast", "medium"] = "medium"
    background_step_px: int = 8
    ransac_px: float = 1.0
    min_background_inliers: int = 40
    cache_mb: float = 768.0
    exposure_ratio_max: float = 1.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gap_s) and self.gap_s > 0):
            raise ValueError(f"FlowConfig.gap_s must be a positive number of seconds. Got {self.gap_s}")
        if self.analysis_side_px < 32:
            raise ValueError(f"FlowConfig.analysis_side_px must be >= 32. Got {self.analysis_side_px}")
        if self.preset not in _PRESETS:
            raise ValueError(f"FlowConfig.preset must be one of {sorted(_PRESETS)}. Got {self.preset!r}")
        if self.background_step_px < 1 or self.min_background_inliers < 4:
            raise ValueError("FlowConfig: background_step_px >= 1 and min_background_inliers >= 4 are needed. "
                             f"Got {self.background_step_px}, {self.min_background_inliers}")
        if not self.exposure_ratio_max > 1.0:  # inf allowed; NaN refused
            raise ValueError(f"FlowConfig.exposure_ratio_max must be > 1 (inf: always pair). Got "
                             f"{self.exposure_ratio_max}")
        if not (self.ransac_px > 0 and self.cache_mb >= 0):
            raise ValueError(f"FlowConfig: ransac_px > 0 and cache_mb >= 0 are needed. Got {self.ransac_px}, "
                             f"{self.cache_mb}")


def dense_flow(source_grey: NDArray[np.uint8], target_grey: NDArray[np.uint8],
               preset: Literal["ultrafast", "fast", "medium"] = "medium") -> NDArray[np.float32]:
    """DIS optical flow (H, W, 2) from ``source_grey`` to ``target_grey`` (same size), pixels (du, dv)."""
    if source_grey.shape != target_grey.shape:
        raise ValueError(f"frames must have the same size. Got {source_grey.shape} and {target_grey.shape}")
    dis = cv2.DISOpticalFlow.create(_PRESETS[preset])
    return cast("NDArray[np.float32]", dis.calc(source_grey, target_grey, None))  # type: ignore[call-overload]


def background_homography(flow: NDArray[np.float32], exclude: NDArray[np.bool_] | None, step_px: int,
                          ransac_px: float, min_inliers: int) -> tuple[NDArray[np.float64], int]:
    """Homography (3x3, source -> target pixels of ``flow``) fitted with RANSAC on the flow of a grid of
    background pixels (not ``exclude``); returns it and its inlier count ((identity, 0) when it fails)."""
    h, w = flow.shape[:2]
    rows, cols = np.mgrid[step_px // 2:h:step_px, step_px // 2:w:step_px]
    keep = np.ones(rows.shape, dtype=bool) if exclude is None else ~exclude[rows, cols]
    src = np.stack([cols[keep], rows[keep]], axis=1).astype(np.float32)
    if src.shape[0] < min_inliers:
        return np.eye(3), 0
    dst = src + flow[rows[keep], cols[keep]]
    hom, inliers = cv2.findHomography(src, dst, cv2.RANSAC, ransac_px, maxIters=500)
    count = 0 if inliers is None else int(inliers.sum())
    if hom is None or count < min_inliers or not np.all(np.isfinite(hom)):
        return np.eye(3), 0
    return np.asarray(hom, dtype=np.float64), count


@dataclass(frozen=True, slots=True, eq=False)
class PairFlow:
    """The flow between two analysed frames (see the module docstring).

    Attributes:
        source, target: positions of the two frames.
        flow: (h, w, 2) float16 flow at the analysis size, analysis pixels.
        scale: analysis pixels per working pixel.
        homography: (3, 3) the camera's motion, source -> target working pixels.
        background_inliers: RANSAC inliers of ``homography`` (0: identity used).
        texture: (h, w) float16 smallest eigenvalue of the source image's structure tensor (grey levels^2,
            3x3 window) at the analysis size: where it is small (a blank screen, a plain door) the flow is
            only propagated from the surroundings and says little about the pixel's own motion.
    """

    source: int
    target: int
    flow: NDArray[np.float16]
    scale: float
    homography: NDArray[np.float64]
    background_inliers: int
    texture: NDArray[np.float16]
    _residual: NDArray[np.float32] | None = field(default=None, init=False, repr=False)

    def texture_at(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """:attr:`texture` at working-pixel points (N, 2) (nearest analysis pixel)."""
        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2) * self.scale
        h, w = self.texture.shape
        cols = np.clip(np.rint(pts[:, 0]).astype(np.int64), 0, w - 1)
        rows = np.clip(np.rint(pts[:, 1]).astype(np.int64), 0, h - 1)
        return self.texture[rows, cols].astype(np.float64)

    def displacement_px(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """Flow (N, 2) at working-pixel points (N, 2) (bilinear; points outside are clamped), working pixels."""
        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2) * self.scale
        h, w = self.flow.shape[:2]
        x = np.clip(pts[:, 0], 0.0, w - 1.0)
        y = np.clip(pts[:, 1], 0.0, h - 1.0)
        x0 = np.minimum(np.floor(x).astype(np.int64), w - 2) if w > 1 else np.zeros(x.size, np.int64)
        y0 = np.minimum(np.floor(y).astype(np.int64), h - 2) if h > 1 else np.zeros(y.size, np.int64)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]
        x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
        f = self.flow
        top = f[y0, x0].astype(np.float64) * (1 - fx) + f[y0, x1].astype(np.float64) * fx
        bottom = f[y1, x0].astype(np.float64) * (1 - fx) + f[y1, x1].astype(np.float64) * fx
        return (top * (1 - fy) + bottom * fy) / self.scale

    def camera_displacement_px(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """Where the homography moves working-pixel points (N, 2), minus the points."""
        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
        moved = np.concatenate([pts, np.ones((pts.shape[0], 1))], axis=1) @ self.homography.T
        with np.errstate(divide="ignore", invalid="ignore"):
            out = moved[:, :2] / moved[:, 2:3] - pts
        return np.where(np.isfinite(out), out, 0.0)

    def residual_px(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """Flow minus the camera's motion at working-pixel points (N, 2): how they moved relative to the room."""
        return self.displacement_px(points_px) - self.camera_displacement_px(points_px)

    def residual_field(self) -> NDArray[np.float32]:
        """Residual flow (h, w, 2) at the analysis size, analysis pixels: :meth:`residual_px` at every analysis
        pixel centre, times ``scale`` (the homography applied by broadcasting over rows and columns; float32
        arithmetic). Not kept: a consumer that needs the direction of the motion (``articulate.motion_tracks``)
        asks for it once."""
        du, dv = self._residual_uv(np.float32)
        out = np.empty((*du.shape, 2), dtype=np.float32)
        out[..., 0], out[..., 1] = du, dv
        return out

    def _residual_uv(self, dtype: type[np.floating]) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
        """The residual's (u, v) components (h, w) computed in ``dtype``."""
        h, w = self.flow.shape[:2]
        x = (np.arange(w, dtype=dtype) / dtype(self.scale))[None, :]
        y = (np.arange(h, dtype=dtype) / dtype(self.scale))[:, None]
        m = self.homography.astype(dtype)
        with np.errstate(divide="ignore", invalid="ignore"):
            den = m[2, 0] * x + m[2, 1] * y + m[2, 2]
            du = (m[0, 0] * x + m[0, 1] * y + m[0, 2]) / den - x
            dv = (m[1, 0] * x + m[1, 1] * y + m[1, 2]) / den - y
        scale = dtype(self.scale)
        cam_u = np.where(np.isfinite(du), du, dtype(0.0)) * scale
        cam_v = np.where(np.isfinite(dv), dv, dtype(0.0)) * scale
        f = self.flow.astype(np.float32)
        return f[..., 0] - cam_u, f[..., 1] - cam_v

    def residual_magnitude(self) -> NDArray[np.float32]:
        """|residual| (h, w) at the analysis size, analysis pixels (the norm of :meth:`residual_field`).
        Computed once per pair: the motion regions and the video-level scores both read it."""
        if self._residual is not None:
            return self._residual
        du, dv = self._residual_uv(np.float64)
        residual = cast("NDArray[np.float32]", np.hypot(du, dv).astype(np.float32))
        residual.setflags(write=False)  # shared by every caller
        object.__setattr__(self, "_residual", residual)
        return residual


@dataclass(slots=True)
class FlowStats:
    """Work done by a :class:`VideoFlow`: pairs computed and seconds spent."""

    pairs: int = 0
    seconds: float = 0.0


class VideoFlow:
    """Lazily computed, cached :class:`PairFlow` of a video's analysed frames.

    Args:
        frame: RGB of analysed frame ``i`` at the working size.
        times_s: timestamp of every analysed frame, seconds (increasing).
        config: settings.
        exclude: optional bool (H, W) mask of analysed frame ``i`` (working pixels) whose pixels may move on
            their own (detected parts, people): kept out of the camera homography; None for none.
    """

    def __init__(self, frame: FrameProvider, times_s: Sequence[float], config: FlowConfig | None = None,
                 exclude: Callable[[int], NDArray[np.bool_] | None] | None = None) -> None:
        self.config = config or FlowConfig()
        self._frame = frame
        self._times = np.asarray(times_s, dtype=np.float64)
        self._exclude = exclude
        self._grey: OrderedDict[int, tuple[NDArray[np.uint8], float]] = OrderedDict()
        self._mean_grey: dict[int, float] = {}
        self._unpaired: set[int] = set()  # frames already logged as having no partner across an exposure jump
        self._pairs: OrderedDict[tuple[int, int], PairFlow] = OrderedDict()
        self._bytes = 0
        self.stats = FlowStats()

    def __len__(self) -> int:
        return int(self._times.size)

    @property
    def times_s(self) -> NDArray[np.float64]:
        """Timestamps of the analysed frames, seconds."""
        return self._times

    def partner(self, i: int) -> int | None:
        """The analysed frame nearest to ``config.gap_s`` after ``i`` (at least ``i + 1``); None at the end, and
        where the two are not :meth:`steady`."""
        if i + 1 >= self._times.size:
            return None
        later = self._times[i + 1:]
        j = i + 1 + int(np.argmin(np.abs(later - (self._times[i] + self.config.gap_s))))
        if self.steady(i, j):
            return j
        if i not in self._unpaired:
            self._unpaired.add(i)
            _LOG.debug("analysed frames %d and %d not paired: mean grey %.0f and %.0f (exposure jump over %g x)", i, j,
                       self._mean_of(i), self._mean_of(j), self.config.exposure_ratio_max)
        return None

    def motion_partner(self, i: int, gap_s: float | None = None) -> int | None:
        """The analysed frame whose flow with ``i`` measures its motion: :meth:`partner`, and at the last frame
        (which has none) the frame nearest to ``gap_s`` (None: ``config.gap_s``) before it; None for a video of one
        frame and across an exposure jump (:meth:`steady`)."""
        j = self.partner(i)
        if j is not None or i == 0 or i + 1 < self._times.size:
            return j
        gap = self.config.gap_s if gap_s is None else gap_s
        k = int(np.argmin(np.abs(self._times[:i] - (self._times[i] - gap))))
        return k if self.steady(k, i) else None

    def steady(self, i: int, j: int) -> bool:
        """Whether analysed frames ``i`` and ``j`` are alike enough in brightness for the flow between them: the
        mean grey levels of their analysis images (floored at 1) within ``config.exposure_ratio_max`` of each
        other."""
        if math.isinf(self.config.exposure_ratio_max):
            return True
        a, b = self._mean_of(i), self._mean_of(j)
        return max(a, b) <= self.config.exposure_ratio_max * min(a, b)

    def _mean_of(self, i: int) -> float:
        if i not in self._mean_grey:
            self._mean_grey[i] = max(1.0, float(self.grey(i)[0].mean()))
        return self._mean_grey[i]

    def grey(self, i: int) -> tuple[NDArray[np.uint8], float]:
        """The grey analysis image of analysed frame ``i`` (what the flow is computed on) and its scale (analysis
        pixels per working pixel); the last 8 are kept."""
        if i in self._grey:
            self._grey.move_to_end(i)
            return self._grey[i]
        rgb = self._frame(i)
        grey = grey_at_most(rgb, self.config.analysis_side_px)
        out = (grey, grey.shape[1] / rgb.shape[1])
        self._grey[i] = out
        while len(self._grey) > 8:
            self._grey.popitem(last=False)
        return out

    def pair(self, i: int, j: int) -> PairFlow:
        """The flow from analysed frame ``i`` to ``j`` (computed on first use)."""
        key = (int(i), int(j))
        hit = self._pairs.get(key)
        if hit is not None:
            self._pairs.move_to_end(key)
            return hit
        t0 = time.perf_counter()
        (a, scale), (b, _) = self.grey(key[0]), self.grey(key[1])
        flow = dense_flow(a, b, self.config.preset)
        exclude = None
        if self._exclude is not None:
            full = self._exclude(key[0])
            if full is not None:
                exclude = cv2.resize(full.astype(np.uint8), (a.shape[1], a.shape[0]),
                                     interpolation=cv2.INTER_NEAREST).astype(bool)
        hom_a, inliers = background_homography(flow, exclude, self.config.background_step_px, self.config.ransac_px,
                                               self.config.min_background_inliers)
        s = np.diag([scale, scale, 1.0])
        hom = np.linalg.inv(s) @ hom_a @ s
        texture = cv2.cornerMinEigenVal(a, 3, ksize=3) * (255.0 * 255.0)  # OpenCV scales the 0-255 gradients
        out = PairFlow(source=key[0], target=key[1], flow=flow.astype(np.float16), scale=scale, homography=hom,
                       background_inliers=inliers, texture=np.minimum(texture, 60000.0).astype(np.float16))
        self._store(key, out)
        self.stats.pairs += 1
        self.stats.seconds += time.perf_counter() - t0
        return out

    def _store(self, key: tuple[int, int], value: PairFlow) -> None:
        cap = self.config.cache_mb * 1e6
        self._pairs[key] = value
        self._bytes += value.flow.nbytes + value.texture.nbytes
        while self._bytes > cap and len(self._pairs) > 1:
            _, old = self._pairs.popitem(last=False)
            self._bytes -= old.flow.nbytes + old.texture.nbytes

