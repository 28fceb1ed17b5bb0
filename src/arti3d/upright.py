"""The room's axes in the camera frame (its up direction and its two horizontal directions), from its straight
edges. Frame: working pixels; camera frame (x right, y down, z forward; ``arti3d.conventions``).

Rooms are built upright: cabinet sides, door and window frames, appliance corners and wall corners are vertical,
and their images meet at the vertical vanishing point, whose viewing ray is the world's vertical in the camera
frame. :func:`up_from_segments` finds it from line segments (RANSAC over pairs of segments within
``max_tilt_deg`` of the image's columns, inliers those whose line passes within ``inlier_deg`` of the candidate
direction, weighted by length; then the least-squares direction of the inliers). A camera pitched down onto a
drawer sees its vertical edges converge below the image: the up direction then leans towards the camera
(negative z), which camera-frame rules (the image's y axis as "vertical") miss.

Rooms are also rectangular (a Manhattan world): walls, counters, cabinet fronts and the drawers and doors in them
run along two horizontal directions at right angles. :func:`horizontal_axes` finds them from the segments that do
not meet at the vertical vanishing point: each such segment's plane through the camera centre meets the horizontal
plane in one direction, and the directions, folded modulo 90 deg, pile up at the room's axes (a length-weighted
histogram of 0.5 deg bins, its peak refined to the weighted mean within 1 deg).

:class:`SceneAxes` detects the segments (OpenCV's LSD) on the analysed frame asked for and its neighbours (the
camera barely moves among them) and keeps each answer. It gives no up direction where too few segments agree, and
no horizontal axes where too small a share of the other segments' length agrees: a scene without that structure
gives no prior rather than a wrong one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.io.images import grey_at_most

__all__ = ["RoomAxes", "SceneAxes", "UprightConfig", "horizontal_axes", "up_from_segments"]


@dataclass(frozen=True, slots=True, kw_only=True)
class UprightConfig:
    """Settings of the up-direction estimate.

    Attributes:
        enabled: estimate it at all (False: no upright prior anywhere).
        neighbours: analysed frames on each side of the asked-for one whose segments are pooled with its own.
        analysis_side_px: segments are detected on frames downscaled to at most this many pixels on the longer
            side.
        min_length_frac: shortest segment used, as a fraction of the image diagonal.
        max_tilt_deg: a segment is a candidate vertical edge when it is within this angle of the image's
            columns; the up direction found may lean at most this far from the camera's -y axis (a camera pitched
            down onto a drawer by 45 deg, or rolled).
        inlier_deg: a segment agrees with a direction when its line's plane through the camera centre passes
            within this angle of it.
        min_inliers: fewest agreeing segments for an answer.
        min_share: least share of the candidate segments' total length that agrees.
        iterations: RANSAC samples.
        seed: RANSAC's random seed (the estimate is reproducible).
        horizontal_min_share: least share of the non-vertical segments' length (each weighted by how well it fixes
            a horizontal direction) that must agree with the room's horizontal axes for them to be given.
    """

    enabled: bool = True
    neighbours: int = 2
    analysis_side_px: int = 640
    min_length_frac: float = 0.04
    max_tilt_deg: float = 50.0
    inlier_deg: float = 1.5
    min_inliers: int = 15
    min_share: float = 0.25
    iterations: int = 300
    seed: int = 0
    horizontal_min_share: float = 0.3

    def __post_init__(self) -> None:
        if not (self.neighbours >= 0 and self.analysis_side_px >= 64 and 0 < self.min_length_frac < 1
                and 0 < self.max_tilt_deg < 90 and 0 < self.inlier_deg < 45 and self.min_inliers >= 2
                and 0 <= self.min_share <= 1 and self.iterations >= 1 and 0 <= self.horizontal_min_share <= 1):
            raise ValueError("UprightConfig: neighbours >= 0, analysis_side_px >= 64, 0 < min_length_frac < 1, "
                             "0 < max_tilt_deg < 90, 0 < inlier_deg < 45, min_inliers >= 2, 0 <= min_share <= 1 "
                             "iterations >= 1 and 0 <= horizontal_min_share <= 1 are needed")


def _segment_planes(segments_px: NDArray[np.float64], camera: Camera) -> NDArray[np.float64]:
    """(N, 3) unit normals of the segments' planes through the camera centre."""
    normals = np.cross(camera.rays(segments_px[:, :2]), camera.rays(segments_px[:, 2:]))
    return np.asarray(normals / np.linalg.norm(normals, axis=1, keepdims=True), dtype=np.float64)


def _long_segments(segments_px: NDArray[np.float64], camera: Camera, cfg: UprightConfig
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The segments (N, 4) at least ``min_length_frac`` of the image diagonal long, and their lengths."""
    seg = np.asarray(segments_px, dtype=np.float64).reshape(-1, 4)
    length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    long = length >= cfg.min_length_frac * math.hypot(camera.width, camera.height)
    return seg[long], length[long]


def up_from_segments(segments_px: NDArray[np.float64], camera: Camera,
                     config: UprightConfig | None = None) -> NDArray[np.float64] | None:
    """The world's up direction (unit, camera frame, pointing up: negative y) from line segments (N, 4) of
    (x1, y1, x2, y2) in ``camera``'s pixels; None where fewer than ``min_inliers`` segments, or less than
    ``min_share`` of the candidates' length, agree (see the module docstring)."""
    cfg = config or UprightConfig()
    seg, length = _long_segments(segments_px, camera, cfg)
    upright = np.degrees(np.arctan2(np.abs(seg[:, 2] - seg[:, 0]), np.abs(seg[:, 3] - seg[:, 1]))) <= cfg.max_tilt_deg
    seg, length = seg[upright], length[upright]
    if seg.shape[0] < max(2, cfg.min_inliers):
        return None
    normals = _segment_planes(seg, camera)
    tolerance = math.sin(math.radians(cfg.inlier_deg))
    lowest_up = math.cos(math.radians(cfg.max_tilt_deg))
    rng = np.random.default_rng(cfg.seed)
    best: NDArray[np.bool_] | None = None
    best_weight = 0.0
    for _ in range(cfg.iterations):
        i, j = rng.choice(seg.shape[0], 2, replace=False)
        v = np.cross(normals[i], normals[j])
        size = float(np.linalg.norm(v))
        if size < 1e-9:
            continue
        v /= size
        if abs(float(v[1])) < lowest_up:  # leans too far from the camera's vertical
            continue
        inliers = np.abs(normals @ v) < tolerance
        weight = float(length[inliers].sum())
        if weight > best_weight:
            best, best_weight = inliers, weight
    if best is None or int(best.sum()) < cfg.min_inliers or best_weight < cfg.min_share * float(length.sum()):
        return None
    scatter = (normals[best] * length[best, None]).T @ normals[best]
    up = np.linalg.eigh(scatter)[1][:, 0]  # the direction nearest to every inlier's plane
    up = -up if up[1] > 0 else up
    return np.asarray(up / np.linalg.norm(up), dtype=np.float64)


def horizontal_axes(segments_px: NDArray[np.float64], camera: Camera, up: NDArray[np.float64],
                    config: UprightConfig | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """The room's two horizontal axes (unit, camera frame, at right angles to each other and to ``up``) from line
    segments (N, 4) in ``camera``'s pixels; None where less than ``horizontal_min_share`` of the segments' weight
    agrees (see the module docstring)."""
    cfg = config or UprightConfig()
    seg, length = _long_segments(segments_px, camera, cfg)
    if seg.shape[0] < cfg.min_inliers:
        return None
    normals = _segment_planes(seg, camera)
    a = np.cross(up, [0.0, 0.0, 1.0]) if abs(float(up[2])) < 0.9 else np.cross(up, [1.0, 0.0, 0.0])
    a /= float(np.linalg.norm(a))
    b = np.cross(up, a)
    na, nb = normals @ a, normals @ b
    # the horizontal direction cos(t) a + sin(t) b lying in a segment's plane, folded modulo 90 deg; its weight, the
    # segment's length times how well its plane fixes t (a plane nearly horizontal itself fixes none); segments of
    # the vertical vanishing point hold every horizontal direction's share and are left out
    folded = np.arctan2(-na, nb) % (math.pi / 2)
    vertical = np.abs(normals @ up) < math.sin(math.radians(cfg.inlier_deg))
    weight = np.where(vertical, 0.0, length * np.hypot(na, nb))
    if float(weight.sum()) <= 0:
        return None
    hist, edges = np.histogram(folded, bins=180, range=(0.0, math.pi / 2), weights=weight)
    smooth = hist + np.roll(hist, 1) + np.roll(hist, -1)  # circular: folded angles wrap at 90 deg
    k = int(np.argmax(smooth))
    peak = 0.5 * float(edges[k] + edges[k + 1])
    offset = (folded - peak + math.pi / 4) % (math.pi / 2) - math.pi / 4
    near = np.abs(offset) < math.radians(1.0)
    if float(weight[near].sum()) > 0:
        peak += float(np.average(offset[near], weights=weight[near]))
        offset = (folded - peak + math.pi / 4) % (math.pi / 2) - math.pi / 4
    share = float(weight[np.abs(offset) < math.radians(cfg.inlier_deg)].sum() / weight.sum())
    if share < cfg.horizontal_min_share:
        return None
    first = math.cos(peak) * a + math.sin(peak) * b
    return np.asarray(first, dtype=np.float64), np.asarray(np.cross(up, first), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class RoomAxes:
    """The room's axes at one frame (camera frame, unit): ``up``, and its two ``horizontal`` directions, or None
    where they were not found."""

    up: NDArray[np.float64]
    horizontal: tuple[NDArray[np.float64], NDArray[np.float64]] | None


class SceneAxes:
    """The room's axes at analysed frames, from the segments of each and of its ``neighbours`` (kept once found).

    Args:
        frame: RGB (H, W, 3) uint8 of analysed frame ``i`` at the working size.
        count: number of analysed frames.
        camera: the working camera.
        config: settings.
    """

    def __init__(self, frame: Callable[[int], NDArray[np.uint8]], count: int, camera: Camera,
                 config: UprightConfig | None = None) -> None:
        self.config = config or UprightConfig()
        self._frame = frame
        self._count = count
        self._camera = camera
        self._segments: dict[int, NDArray[np.float64]] = {}
        self._axes: dict[int, RoomAxes | None] = {}
        self._lsd = cv2.createLineSegmentDetector()

    def _segments_of(self, i: int) -> NDArray[np.float64]:
        if i not in self._segments:
            rgb = self._frame(i)
            scale = min(1.0, self.config.analysis_side_px / max(rgb.shape[:2]))
            found = self._lsd.detect(grey_at_most(rgb, self.config.analysis_side_px))[0]
            seg = np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(np.float64) / scale
            # downscaled pixel centre k is working pixel (k + 0.5) / scale - 0.5 (the resize's own mapping)
            self._segments[i] = seg + 0.5 / scale - 0.5
        return self._segments[i]

    def __call__(self, i: int) -> RoomAxes | None:
        """The room's axes at analysed frame ``i``, or None without an up direction (see the module docstring)."""
        if not self.config.enabled or not 0 <= i < self._count:
            return None
        if i not in self._axes:
            lo, hi = max(0, i - self.config.neighbours), min(self._count - 1, i + self.config.neighbours)
            segments = np.concatenate([self._segments_of(k) for k in range(lo, hi + 1)])
            up = up_from_segments(segments, self._camera, self.config)
            self._axes[i] = None if up is None else RoomAxes(
                up=up, horizontal=horizontal_axes(segments, self._camera, up, self.config))
        return self._axes[i]
