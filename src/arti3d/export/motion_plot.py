"""``motion.png``: each articulation's angle (degrees) or displacement (metres) against time, one panel each.

Time is the clip's clock (:func:`arti3d.export.frames.export_times_s`: real timestamps from the first analysed
frame, in seconds). The moving window (``Articulation.moving_frames``) is shaded in the articulation's colour
(rotation blue, translation pink, as in ``overlay.mp4``); values interpolated over detection gaps are drawn
as dots instead of a line. The panel title names the track, the type, the axis in words
(:func:`arti3d.export.descriptions.describe_axis`) and the first and last values. Drawn with OpenCV (no
plotting library), :data:`WIDTH_PX` wide and :data:`PANEL_HEIGHT_PX` a panel.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.export.descriptions import describe_axis, format_range
from arti3d.export.frames import FrameProvider, export_times_s
from arti3d.export.overlay_video import KIND_RGB
from arti3d.io.atomic import write_bytes_atomic
from arti3d.results import Articulation, VideoResult

__all__ = ["MOTION_NAME", "PANEL_HEIGHT_PX", "WIDTH_PX", "MotionSeries", "motion_series", "render_motion_plot",
           "write_motion_plot"]

_LOG = logging.getLogger(__name__)

MOTION_NAME = "motion.png"
WIDTH_PX = 800
PANEL_HEIGHT_PX = 300
_MARGIN = (70, 20, 50, 45)  # left, right, top, bottom (px)


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionSeries:
    """One articulation's curve, as plotted (and embedded in ``viewer.html``).

    Attributes:
        track_id: the articulation's track.
        kind: "rotation" or "translation".
        unit: "deg" or "m".
        title: "#track kind: axis words, first -> last".
        times_s: (N,) seconds of the articulation's frames on the clip's clock.
        values: (N,) angle in degrees or displacement in metres.
        interpolated: (N,) True where the value was interpolated over a detection gap.
        moving_s: (start, end) seconds of the moving window, or None when the part never moves.
    """

    track_id: int
    kind: str
    unit: str
    title: str
    times_s: tuple[float, ...]
    values: tuple[float, ...]
    interpolated: tuple[bool, ...]
    moving_s: tuple[float, float] | None


def _series(result: VideoResult, art: Articulation, clock: NDArray[np.float64]) -> MotionSeries:
    indices = np.asarray(result.video.frame_indices)
    frames = np.asarray(art.frames)
    if indices.size > 1:  # gap frames of a track may lie between analysed frames (stride): interpolate the clock
        times = np.interp(frames, indices, clock)
    else:
        times = np.zeros(frames.size)
    moving = None
    if art.moving_frames is not None:
        a, b = (float(np.interp(f, indices, clock)) if indices.size > 1 else 0.0 for f in art.moving_frames)
        moving = (a, b)
    values = art.angle_deg if art.kind == "rotation" else art.displacement_m
    words = describe_axis(art.kind, art.axis.direction, art.up_direction)
    title = f"#{art.track_id} {art.kind}: {words}, {format_range(art)}"
    return MotionSeries(track_id=art.track_id, kind=art.kind, unit="deg" if art.kind == "rotation" else "m",
                        title=title, times_s=tuple(float(t) for t in times), values=tuple(values or ()),
                        interpolated=tuple(art.interpolated), moving_s=moving)


def motion_series(result: VideoResult) -> list[MotionSeries]:
    """One :class:`MotionSeries` per articulation, in result order."""
    clock = export_times_s(result.video)
    return [_series(result, a, clock) for a in result.articulations]


def _nice_ticks(lo: float, hi: float, count: int = 5) -> NDArray[np.float64]:
    span = max(hi - lo, 1e-9)
    raw = span / count
    step = 10 ** np.floor(np.log10(raw))
    for m in (1, 2, 5, 10):
        if m * step >= raw:
            step = m * step
            break
    return np.arange(np.ceil(lo / step) * step, hi + 1e-9 * span, step)


def _text(img: NDArray[np.uint8], text: str, org: tuple[int, int], scale: float = 0.45,
          rgb: tuple[int, int, int] = (40, 40, 40)) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, rgb, 1, cv2.LINE_AA)


def _panel(series: MotionSeries, duration_s: float) -> NDArray[np.uint8]:
    img = np.full((PANEL_HEIGHT_PX, WIDTH_PX, 3), 255, dtype=np.uint8)
    left, right, top, bottom = _MARGIN
    x0, x1, y0, y1 = left, WIDTH_PX - right, PANEL_HEIGHT_PX - bottom, top  # y0 is the bottom (value lo)
    t = np.asarray(series.times_s)
    v = np.asarray(series.values)
    lo, hi = float(min(v.min(), 0.0)), float(max(v.max(), 0.0))
    pad = 0.08 * max(hi - lo, 1.0 if series.unit == "deg" else 0.01)
    lo, hi = lo - pad, hi + pad
    t_hi = max(duration_s, float(t.max()) if t.size else 0.0, 1e-3)

    def px(tt: NDArray[np.float64] | float, vv: NDArray[np.float64] | float) -> NDArray[np.int32]:
        xs = x0 + (np.asarray(tt) / t_hi) * (x1 - x0)
        ys = y0 + (np.asarray(vv) - lo) / (hi - lo) * (y1 - y0)
        return np.stack([np.round(xs), np.round(ys)], axis=-1).astype(np.int32)

    colour = KIND_RGB[series.kind]  # type: ignore[index]
    if series.moving_s is not None:
        a, b = px(series.moving_s[0], hi)[0], px(series.moving_s[1], lo)[0]
        shade = img.copy()
        cv2.rectangle(shade, (int(a), y1), (max(int(b), int(a) + 1), y0), colour, -1)
        img[:] = cv2.addWeighted(shade, 0.15, img, 0.85, 0)
    for tick in _nice_ticks(lo, hi):
        y = int(px(0.0, tick)[1])
        cv2.line(img, (x0, y), (x1, y), (225, 225, 225), 1)
        _text(img, f"{tick + 0.0:g}", (5, y + 4))
    for tick in _nice_ticks(0.0, t_hi):
        x = int(px(tick, lo)[0])
        cv2.line(img, (x, y0), (x, y1), (225, 225, 225), 1)
        _text(img, f"{tick:g}", (x - 8, y0 + 18))
    cv2.rectangle(img, (x0, y1), (x1, y0), (0, 0, 0), 1)
    zero = int(px(0.0, 0.0)[1])
    cv2.line(img, (x0, zero), (x1, zero), (150, 150, 150), 1)
    pts = px(t, v)
    interp = np.asarray(series.interpolated, dtype=bool)
    for i in range(len(pts) - 1):
        if not (interp[i] and interp[i + 1]):
            cv2.line(img, tuple(int(c) for c in pts[i]), tuple(int(c) for c in pts[i + 1]), colour, 2, cv2.LINE_AA)
    for k in np.flatnonzero(interp):
        cv2.circle(img, tuple(int(c) for c in pts[k]), 2, colour, -1, cv2.LINE_AA)
    _text(img, series.title[:100], (x0, 22), 0.5, (0, 0, 0))
    _text(img, "time (s)" + ("; shaded: moving" if series.moving_s is not None else ""), (x1 - 200, y0 + 38))
    _text(img, "angle (deg)" if series.unit == "deg" else "displacement (m)", (x0 + 6, y1 + 16))
    return img


def render_motion_plot(result: VideoResult) -> NDArray[np.uint8] | None:
    """The plot as RGB uint8 ``(300 * n, 800, 3)``; None without articulations."""
    series = motion_series(result)
    if not series:
        return None
    clock = export_times_s(result.video)
    duration = float(clock[-1]) if clock.size else 0.0
    return np.concatenate([_panel(s, duration) for s in series], axis=0)


def write_motion_plot(result: VideoResult, outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write ``outdir/motion.png`` atomically; ``[]`` (logged) when the result has no articulation."""
    img = render_motion_plot(result)
    if img is None:
        _LOG.info("%s: skipped, the result has no articulation", MOTION_NAME)
        return []
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("PNG encoding of the motion plot failed")
    return [write_bytes_atomic(Path(outdir) / MOTION_NAME, buf.tobytes())]
