"""Stationary continuous shots: homographies fitted on ORB features between strided frames (paper §3, supplement).

Frames are analysed at a reduced resolution (``ShotConfig.max_side_px``); motions are measured in fractions of
the analysed image's diagonal, so the thresholds do not depend on the video's size. Times are container
timestamps in seconds (``arti3d.io.video``). A shot ends where

* the homography between two analysed frames cannot be fitted (too few ORB matches or RANSAC inliers: a cut,
  a fade, a flash), or
* the camera moves faster than ``max_speed_per_s`` between two analysed frames (a pan), or
* the frame has moved by more than ``max_drift`` from the shot's first frame (a slow pan or zoom), measured
  against that first frame directly (re-anchored, with the drift so far carried over, when it stops matching).

Motions are the median displacement of the RANSAC inliers under the fitted homography (robust: the homography is
never extrapolated to image corners that no feature supports).

Textureless frames (too few keypoints on both sides) count as the same shot when they look alike (mean
absolute grey difference below ``flat_diff_max``), as a cut otherwise. Shots shorter than ``min_shot_s``
are reported with the reason and not used.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.io.images import grey_at_most
from arti3d.io.video import Frame

__all__ = ["Shot", "ShotConfig", "ShotDetector", "StepResult", "detect_shots"]

EndReason = Literal["cut", "motion", "drift", "end"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ShotConfig:
    """Settings of shot detection.

    Attributes:
        stride: analyse every ``stride``-th frame (frames).
        max_side_px: analysis resolution: the longer image side in pixels.
        orb_features: ORB keypoints per analysed frame.
        min_matches: ratio-test matches needed to fit a homography.
        min_inlier_ratio: RANSAC inliers / matches needed to accept it (0..1).
        ransac_px: RANSAC reprojection threshold in analysed pixels.
        max_speed_per_s: largest camera motion between analysed frames, in image diagonals per second.
        max_drift: largest motion from the shot's first frame, in image diagonals.
        min_shot_s: shorter shots are reported but not used (seconds).
        flat_diff_max: textureless frames whose mean absolute grey difference (0..255) is below this are the same
            shot.
    """

    stride: int = 3
    max_side_px: int = 480
    orb_features: int = 500
    min_matches: int = 20
    min_inlier_ratio: float = 0.3
    ransac_px: float = 3.0
    max_speed_per_s: float = 0.25
    max_drift: float = 0.12
    min_shot_s: float = 1.0
    flat_diff_max: float = 12.0

    def __post_init__(self) -> None:
        for name in ("stride", "max_side_px", "orb_features", "min_matches"):
            if getattr(self, name) < 1:
                raise ValueError(f"ShotConfig.{name} must be >= 1. Got {getattr(self, name)}")
        if self.min_matches < 4:
            raise ValueError(f"ShotConfig.min_matches must be >= 4 (a homography needs 4). Got {self.min_matches}")
        if not 0.0 <= self.min_inlier_ratio <= 1.0:
            raise ValueError(f"ShotConfig.min_inlier_ratio must be in [0, 1]. Got {self.min_inlier_ratio}")
        for name in ("ransac_px", "max_speed_per_s", "max_drift", "flat_diff_max"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ShotConfig.{name} must be > 0. Got {getattr(self, name)}")
        if self.min_shot_s < 0:
            raise ValueError(f"ShotConfig.min_shot_s must be >= 0. Got {self.min_shot_s}")


@dataclass(frozen=True, slots=True, kw_only=True)
class Shot:
    """One stationary continuous shot.

    Attributes:
        shot_id: 0, 1, ... in the order of the video (short shots included).
        start_frame: index of the first analysed frame of the shot.
        end_frame: index of the last analysed frame of the shot (inclusive).
        start_s: timestamp of ``start_frame`` in seconds.
        end_s: timestamp of ``end_frame`` in seconds.
        analysed_frames: how many analysed frames the shot holds.
        ended_by: why the shot ended: ``cut`` (no homography), ``motion`` (too fast), ``drift`` (moved too far
            from its first frame) or ``end`` (end of the video).
        max_drift: largest motion from the first frame reached inside the shot, in image diagonals.
        usable: False when shorter than ``ShotConfig.min_shot_s``.
    """

    shot_id: int
    start_frame: int
    end_frame: int
    start_s: float
    end_s: float
    analysed_frames: int
    ended_by: EndReason
    max_drift: float
    usable: bool

    @property
    def duration_s(self) -> float:
        """``end_s - start_s`` in seconds (the span covered by analysed frames)."""
        return self.end_s - self.start_s

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"shot_id": self.shot_id, "start_frame": self.start_frame, "end_frame": self.end_frame,
                "start_s": self.start_s, "end_s": self.end_s, "analysed_frames": self.analysed_frames,
                "ended_by": self.ended_by, "max_drift": self.max_drift, "usable": self.usable}


@dataclass(frozen=True, slots=True)
class StepResult:
    """The comparison of two analysed frames: the homography from the first to the second (None if failed)."""

    homography: NDArray[np.float64] | None
    matches: int
    inliers: int
    motion: float  # median displacement of the inlier keypoints, in image diagonals


@dataclass(slots=True)
class _Features:
    grey: NDArray[np.uint8]
    keypoints: NDArray[np.float32]  # (N, 2) pixel coordinates
    descriptors: NDArray[np.uint8] | None


def _features(orb: cv2.ORB, grey: NDArray[np.uint8]) -> _Features:
    keypoints, descriptors = orb.detectAndCompute(grey, None)
    points = np.array([k.pt for k in keypoints], np.float32).reshape(-1, 2)
    return _Features(grey=grey, keypoints=points, descriptors=cast("NDArray[np.uint8] | None", descriptors))


def match_step(a: _Features, b: _Features, config: ShotConfig, matcher: cv2.BFMatcher) -> StepResult:
    """Fit the homography a -> b on ratio-tested ORB matches with RANSAC; None when it is not supported."""
    enough = config.min_matches
    if a.descriptors is None or b.descriptors is None or len(a.keypoints) < enough or len(b.keypoints) < enough:
        if min(len(a.keypoints), len(b.keypoints)) < enough and _looks_alike(a.grey, b.grey, config):
            return StepResult(np.eye(3), 0, 0, 0.0)  # textureless but unchanged (a wall, a dark frame)
        return StepResult(None, 0, 0, 0.0)
    pairs = matcher.knnMatch(a.descriptors, b.descriptors, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.75 * p[1].distance]
    if len(good) < enough:
        return StepResult(None, len(good), 0, 0.0)
    src = a.keypoints[[m.queryIdx for m in good]]
    dst = b.keypoints[[m.trainIdx for m in good]]
    homography, inlier_mask = cv2.findHomography(src, dst, cv2.RANSAC, config.ransac_px)
    inliers = int(inlier_mask.sum()) if inlier_mask is not None else 0
    if homography is None or inliers < max(enough, config.min_inlier_ratio * len(good)):
        return StepResult(None, len(good), inliers, 0.0)
    keep = inlier_mask.ravel().astype(bool)
    moved = cv2.perspectiveTransform(src[keep][None].astype(np.float64), homography)[0]
    height, width = b.grey.shape
    motion = float(np.median(np.linalg.norm(moved - src[keep], axis=1)) / np.hypot(width, height))
    return StepResult(homography.astype(np.float64), len(good), inliers, motion)


def _looks_alike(a: NDArray[np.uint8], b: NDArray[np.uint8], config: ShotConfig) -> bool:
    small_a = cv2.resize(a, (32, 32), interpolation=cv2.INTER_AREA).astype(np.float32)
    small_b = cv2.resize(b, (32, 32), interpolation=cv2.INTER_AREA).astype(np.float32)
    return float(np.abs(small_a - small_b).mean()) < config.flat_diff_max


@dataclass(slots=True)
class _OpenShot:
    start_frame: int
    start_s: float
    end_frame: int
    end_s: float
    anchor: _Features  # the frame drift is measured against (the first frame, until it stops matching)
    count: int = 1
    anchor_offset: float = 0.0  # drift of the anchor itself from the shot's first frame (diagonals)
    last_drift: float = 0.0
    max_drift: float = 0.0


class ShotDetector:
    """Streaming shot splitter: feed analysed frames in order with :meth:`update`, then call :meth:`finish`.

    Frames can be of any size; they are converted to grey and scaled to ``config.max_side_px``.
    """

    def __init__(self, config: ShotConfig | None = None) -> None:
        self.config = config or ShotConfig()
        self._orb = cv2.ORB.create(nfeatures=self.config.orb_features)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self._previous: _Features | None = None
        self._previous_s = 0.0
        self._open: _OpenShot | None = None
        self._shots: list[Shot] = []
        self.steps = 0
        self.failed_steps = 0

    def update(self, index: int, time_s: float, rgb: NDArray[np.uint8]) -> None:
        """Add the next analysed frame."""
        current = _features(self._orb, grey_at_most(rgb, self.config.max_side_px))
        if self._open is None or self._previous is None:
            self._open = _OpenShot(start_frame=index, start_s=time_s, end_frame=index, end_s=time_s, anchor=current)
        else:
            reason = self._step(self._previous, current, time_s - self._previous_s)
            if reason is None:
                self._open.end_frame, self._open.end_s = index, time_s
                self._open.count += 1
            else:
                self._close(reason)
                self._open = _OpenShot(start_frame=index, start_s=time_s, end_frame=index, end_s=time_s,
                                       anchor=current)
        self._previous, self._previous_s = current, time_s

    def _step(self, a: _Features, b: _Features, dt_s: float) -> EndReason | None:
        """Why the shot ends between a and b, or None when b continues it."""
        assert self._open is not None
        self.steps += 1
        step = match_step(a, b, self.config, self._matcher)
        if step.homography is None:
            self.failed_steps += 1
            return "cut"
        if step.motion / max(dt_s, 1e-6) > self.config.max_speed_per_s:
            return "motion"
        shot = self._open
        anchored = match_step(shot.anchor, b, self.config, self._matcher)
        if anchored.homography is None:  # the view changed (someone walked in): measure from b on
            shot.anchor_offset += shot.last_drift + step.motion
            shot.anchor, shot.last_drift = b, 0.0
        else:
            shot.last_drift = anchored.motion
        drift = shot.anchor_offset + shot.last_drift
        if drift > self.config.max_drift:
            return "drift"
        shot.max_drift = max(shot.max_drift, drift)
        return None

    def _close(self, reason: EndReason) -> None:
        shot = self._open
        assert shot is not None
        duration = shot.end_s - shot.start_s
        self._shots.append(Shot(shot_id=len(self._shots), start_frame=shot.start_frame, end_frame=shot.end_frame,
                                start_s=shot.start_s, end_s=shot.end_s, analysed_frames=shot.count, ended_by=reason,
                                max_drift=shot.max_drift, usable=duration >= self.config.min_shot_s))
        self._open = None

    def finish(self) -> list[Shot]:
        """Close the last shot and return all shots, in order (call once)."""
        if self._open is not None:
            self._close("end")
        return list(self._shots)


def detect_shots(frames: Iterable[Frame], config: ShotConfig | None = None) -> list[Shot]:
    """Split analysed frames (already strided, e.g. ``open_video(path, stride=config.stride)``) into shots."""
    detector = ShotDetector(config)
    for frame in frames:
        detector.update(frame.index, frame.time_s, frame.rgb)
    return detector.finish()
