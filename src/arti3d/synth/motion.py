"""Opening/closing timelines and hand-held camera motion. Units: frames, radians or metres, seconds.

A timeline gives the part's opening value (radians for rotations, metres for translations) at every
frame: opening, closing, or opening then partly closing again, each stroke with a minimum-jerk profile
under a random time warp (so the velocity is never constant), with pauses before, between and after
the strokes, and partial ranges. It also says when a hand holds the part. Camera shake is a sum of a
few smooth random sinusoids in rotation and translation, zero at frame 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.motion import rotation_matrices
from arti3d.synth.shapes import Sampler

__all__ = ["Timeline", "camera_shake", "sample_timeline", "static_timeline"]


@dataclass(frozen=True, slots=True)
class Timeline:
    """Per-frame state of the part and the hand.

    Attributes:
        values: (N,) opening per frame (radians or metres; 0 = closed).
        holding: (N,) True where the hand holds the handle.
        reach: (N,) in [0, 1], how far the hand is from its rest pose towards the handle (1 = on it).
        pattern: "open", "close", "open_close" or "static".
    """

    values: NDArray[np.float64]
    holding: NDArray[np.bool_]
    reach: NDArray[np.float64]
    pattern: str


def _min_jerk(s: NDArray[np.float64]) -> NDArray[np.float64]:
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def _stroke(sampler: Sampler, n: int, v0: float, v1: float) -> NDArray[np.float64]:
    """``n`` values from v0 to v1 with a warped minimum-jerk profile (ends at rest)."""
    s = np.linspace(0.0, 1.0, n)
    warp = sampler.uniform("stroke_warp", -0.12, 0.12)
    s = np.clip(s + warp * np.sin(2 * math.pi * s) + sampler.uniform("stroke_wobble", 0.0, 0.03) *
                np.sin(6 * math.pi * s), 0.0, 1.0)
    s = np.maximum.accumulate(s)
    return v0 + (v1 - v0) * _min_jerk(s)


def sample_timeline(sampler: Sampler, num_frames: int, max_value: float, min_low: float = 0.0) -> Timeline:
    """A random opening/closing timeline over ``num_frames`` frames for a part opening up to ``max_value``.

    ``min_low`` (a fraction of ``max_value``) keeps the part at least that open: lids (laptops, boxes)
    seen from the front turn edge-on near the closed state, so their clips start or end partly open.
    """
    n = num_frames
    pattern = sampler.choice("pattern", ("open", "close", "open_close"), p=(0.5, 0.3, 0.2))
    if min_low > 0:
        lo = max_value * sampler.uniform("range_low", min_low, min_low + 0.2)
    else:
        lo = max_value * sampler.uniform("range_low", 0.0, 0.35) if sampler.chance("partial_start", 0.4) else 0.0
    hi = max_value * sampler.uniform("range_high", 0.55, 1.0)
    strokes = [(lo, hi)] if pattern == "open" else [(hi, lo)] if pattern == "close" else \
        [(lo, hi), (hi, lo + (hi - lo) * sampler.uniform("reclose_to", 0.0, 0.7))]
    total = sampler.uniform("motion_fraction", 0.45, 0.9) * n
    start = int(round(sampler.uniform("pause_before", 0.0, 0.6) * (n - total)))
    gap = int(round(sampler.uniform("pause_between", 0.05, 0.2) * n)) if len(strokes) == 2 else 0
    lengths = [max(3, int(round((total - gap) / len(strokes))))] * len(strokes)
    values = np.empty(n)
    values[:] = strokes[0][0]
    holding = np.zeros(n, dtype=bool)
    f = start
    for (a, b), length in zip(strokes, lengths, strict=True):
        if f >= n:  # very short clips: the second stroke does not fit
            break
        seg = _stroke(sampler, length, a, b)
        end = min(n, f + length)
        values[f:end] = seg[:end - f]
        values[end:] = b
        holding[f:end] = True
        f = end + gap
        if gap and f <= n:
            holding[end:f] = True
    first, last = int(np.argmax(holding)), n - 1 - int(np.argmax(holding[::-1]))
    lead = sampler.integer("reach_frames", 4, 15)
    reach = np.zeros(n)
    for i in range(n):
        if first <= i <= last:
            reach[i] = 1.0
        elif i < first:
            reach[i] = float(_min_jerk(np.array([1.0 - (first - i) / lead]))[0])
        else:
            reach[i] = float(_min_jerk(np.array([1.0 - (i - last) / lead]))[0])
    return Timeline(values=values, holding=holding, reach=reach, pattern=pattern)


def static_timeline(sampler: Sampler, num_frames: int) -> Timeline:
    """A negative clip: the part never moves; the hand may touch a handle for a while."""
    n = num_frames
    reach = np.zeros(n)
    if sampler.chance("touches", 0.5):
        a = sampler.integer("touch_start", 0, n // 2)
        b = min(n - 1, a + sampler.integer("touch_length", n // 5, n // 2))
        ramp = max(2, (b - a) // 4)
        for i in range(a, b + 1):
            reach[i] = float(_min_jerk(np.array([min(i - a, b - i) / ramp]))[0])
    return Timeline(values=np.zeros(n), holding=reach >= 1.0, reach=reach, pattern="static")


def camera_shake(sampler: Sampler, num_frames: int, fps: float, scale: float
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R (N, 3, 3), t (N, 3) metres): per-frame motion of the camera relative to frame 0, T_camf_cam0.

    Zero when ``scale`` is 0 or for tripod clips; otherwise rotations of a few tenths of a degree and
    translations of a few millimetres, smooth (0.2 to 2 Hz).
    """
    n = num_frames
    tripod = scale == 0.0 or sampler.chance("tripod", 0.25)
    if tripod:
        return np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3))
    time_s = np.arange(n) / fps
    rot_amp = math.radians(sampler.uniform("shake_rot_deg", 0.05, 0.6)) * scale
    trans_amp = sampler.uniform("shake_trans_m", 0.0005, 0.008) * scale
    out = np.zeros((n, 6))
    for k in range(6):
        for _ in range(3):
            freq = sampler.uniform("shake_hz", 0.2, 2.0)
            phase = sampler.uniform("shake_phase", 0.0, 2 * math.pi)
            out[:, k] += np.sin(2 * math.pi * freq * time_s + phase) / 3.0
    out -= out[0]
    rvec = out[:, :3] * rot_amp
    trans = out[:, 3:] * trans_amp
    rots = np.stack([rotation_matrices(r / max(np.linalg.norm(r), 1e-15) if np.linalg.norm(r) > 0 else [0, 0, 1],
                                       [np.linalg.norm(r)])[0] for r in rvec])
    return rots, trans
