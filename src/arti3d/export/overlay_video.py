"""``overlay.mp4``: the analysed frames annotated as in the paper. Frame: the video's own pixels.

Per detection: a translucent mask and the box in the class colour (rotation blue (0, 130, 200),
translation pink (230, 25, 75): the official ``arti_rot`` / ``arti_tran`` colours, spec sections 7.1 / 8.1)
and a "R 0.93" / "T 0.93" label (type and score). Axes are arrows: where the detection belongs to an
articulation, the articulation's re-projected 3D axis of that frame (``Articulation.axis_lines_px``),
pointing along the projected 3D direction (the right-hand-rule axis, or the opening direction of a
drawer); otherwise the detection's own 2D axis (spec section 8.1; its sign is ambiguous). Both are clipped
to the box enlarged by 2 px + 15 % of its longer side per side, since a hinge often lies on the box's edge
(the official code clips to the box, its GT drawing to the box + 20 px). On articulation frames without a
detection (gaps) the re-projected axis is drawn over the whole image. A legend in the bottom-left corner
gives each articulation's value in that frame: the angle in degrees or the displacement in metres.

Encoding: H.264 (libx264, yuv420p, CRF 20) through PyAV; if PyAV's FFmpeg has no software H.264 encoder,
MPEG-4 part 2 with a logged warning. Each frame keeps its real timestamp (``video.timestamps_s`` minus the
first one, 1/90000 s time base; 1/60000 s for MPEG-4; stills without timestamps are spaced evenly, see
``arti3d.export.frames.export_times_s``). yuv420p needs even sizes, so an odd width or height
is padded by one replicated pixel column/row on the right/bottom. Frames the encoder cannot take (libx264:
wider or taller than 16384 px, or more than about 8192 x 8192 px in all, e.g. a 20000 x 20 panorama) are
drawn at the video's size and scaled down, aspect kept, to fit :data:`FALLBACK_MAX_SIDE_PX` (with a logged
warning); :func:`overlay_size` says which size that is, or raises when even that cannot be encoded.
"""

from __future__ import annotations

import logging
from fractions import Fraction
from functools import cache
from pathlib import Path
from typing import cast

import av
import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.errors import Arti3dError
from arti3d.export.descriptions import format_value
from arti3d.export.frames import STILLS_FPS, FrameProvider, export_times_s
from arti3d.geometry.camera import Camera
from arti3d.io.atomic import atomic_write
from arti3d.results import Articulation, FrameDetection, MotionType, VideoResult

__all__ = ["FALLBACK_MAX_SIDE_PX", "KIND_RGB", "OVERLAY_NAME", "draw_overlay", "overlay_size", "pick_encoder",
           "write_overlay"]

_LOG = logging.getLogger(__name__)

OVERLAY_NAME = "overlay.mp4"
#: Class colours of the official code (spec 7.1): arti_rot blue, arti_tran pink/red.
KIND_RGB: dict[MotionType, tuple[int, int, int]] = {"rotation": (0, 130, 200), "translation": (230, 25, 75)}
MASK_ALPHA = 0.45
#: Software H.264 encoders tried in order, then the MPEG-4 part 2 fallback.
H264_ENCODERS = ("libx264", "libopenh264")
FALLBACK_ENCODER = "mpeg4"
_TIME_BASE = Fraction(1, 90000)
#: MPEG-4 part 2 allows time-base denominators up to 65535 only.
_FALLBACK_TIME_BASE = Fraction(1, 60000)
#: Longer side (px) of an overlay scaled down because the encoder refused the video's own size.
FALLBACK_MAX_SIDE_PX = 4096


@cache
def pick_encoder() -> str:
    """The first H.264 encoder PyAV's FFmpeg can open, else ``"mpeg4"`` (with a warning)."""
    for name in H264_ENCODERS:
        try:
            ctx = cast(av.VideoCodecContext, av.CodecContext.create(name, "w"))
            ctx.width, ctx.height, ctx.pix_fmt = 64, 64, "yuv420p"
            ctx.time_base = Fraction(1, 25)
            ctx.open()
        except (av.FFmpegError, ValueError):
            continue
        return name
    _LOG.warning("PyAV's FFmpeg has no H.264 encoder (tried %s); writing %s with MPEG-4 part 2 instead",
                 ", ".join(H264_ENCODERS), OVERLAY_NAME)
    return FALLBACK_ENCODER


# --------------------------------------------------------------------------------------------- drawing
def _clip_segment(p0: NDArray[np.float64], p1: NDArray[np.float64],
                  rect: tuple[float, float, float, float]) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Liang-Barsky: the part of segment p0-p1 inside rect (x1, y1, x2, y2), or None."""
    d = p1 - p0
    lo, hi = 0.0, 1.0
    for axis, (a, b) in enumerate(((rect[0], rect[2]), (rect[1], rect[3]))):
        if abs(d[axis]) < 1e-12:
            if not a <= p0[axis] <= b:
                return None
            continue
        t0, t1 = (a - p0[axis]) / d[axis], (b - p0[axis]) / d[axis]
        lo, hi = max(lo, min(t0, t1)), min(hi, max(t0, t1))
    if lo > hi:
        return None
    return p0 + lo * d, p0 + hi * d


def _axis_rect(det: FrameDetection, width: int, height: int) -> tuple[float, float, float, float]:
    """The detection's box enlarged by 2 px + 15 % of its longer side, clipped to the image."""
    x1, y1, x2, y2 = det.box_xyxy_px
    m = 2.0 + 0.15 * max(x2 - x1, y2 - y1)
    return (max(x1 - m, 0.0), max(y1 - m, 0.0), min(x2 + m, width - 1.0), min(y2 + m, height - 1.0))


def _oriented_line(art: Articulation, line: tuple[float, float, float, float], camera: Camera) -> NDArray[np.float64]:
    """``line`` with its end points ordered along the image direction of the 3D axis (when it projects)."""
    seg = np.asarray(line, dtype=np.float64)
    ends = camera.project(np.stack([art.axis.p, art.axis.p + 0.05 * art.axis.d]))
    if np.all(np.isfinite(ends)) and float(np.dot(ends[1] - ends[0], seg[2:] - seg[:2])) < 0:
        seg = np.concatenate([seg[2:], seg[:2]])
    return seg


def _detection_axis(det: FrameDetection, width: int, height: int) -> NDArray[np.float64] | None:
    """The detection's own axis segment (x1, y1, x2, y2) near its box, or None."""
    if det.kind == "rotation" and det.rotation_axis is not None and det.rotation_axis[:2] != (0.0, 0.0):
        line = det.rotation_axis_line(width, height)
    elif det.kind == "translation" and det.translation_axis is not None and det.translation_axis != (0.0, 0.0):
        c = det.center_px
        d = det.translation_direction()
        assert d is not None
        half = float(np.hypot(width, height))
        line = np.concatenate([c - half * d, c + half * d])
    else:
        return None
    if line is None:
        return None
    seg = _clip_segment(line[:2], line[2:], _axis_rect(det, width, height))
    return None if seg is None else np.concatenate(seg)


def _arrow(img: NDArray[np.uint8], seg: NDArray[np.float64], rgb: tuple[int, int, int], thick: int) -> None:
    p0 = tuple(int(round(v)) for v in seg[:2])
    p1 = tuple(int(round(v)) for v in seg[2:])
    if p0 == p1:
        return
    length = float(np.hypot(seg[2] - seg[0], seg[3] - seg[1]))
    tip = min(0.25, 12.0 * thick / max(length, 1.0))
    cv2.arrowedLine(img, p0, p1, rgb, thick + 1, cv2.LINE_AA, tipLength=tip)


def _text(img: NDArray[np.uint8], text: str, org: tuple[int, int], rgb: tuple[int, int, int], scale: float) -> None:
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = org
    y = max(y, th + 2)
    cv2.rectangle(img, (x - 1, y - th - 2), (x + tw + 1, y + base), (0, 0, 0), -1)
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, rgb, 1, cv2.LINE_AA)


def _value_text(art: Articulation, j: int) -> str:
    if art.kind == "rotation":
        return f"#{art.track_id} rotation {format_value(art.values_deg_or_m[j], 'deg')}"
    return f"#{art.track_id} translation {format_value(art.values_deg_or_m[j], 'm')}"


def _articulated_detections(result: VideoResult, frame: int) -> dict[int, tuple[Articulation, int]]:
    """Detection index in ``frame`` -> (articulation, index into its frames) for articulated detections."""
    arts = {a.track_id: a for a in result.articulations}
    out: dict[int, tuple[Articulation, int]] = {}
    for track in result.tracks:
        art = arts.get(track.track_id)
        if art is None or frame not in track.frames or frame not in art.frames:
            continue
        out[track.detection_indices[track.frames.index(frame)]] = (art, art.frames.index(frame))
    return out


def draw_overlay(rgb: NDArray[np.uint8], result: VideoResult, position: int) -> NDArray[np.uint8]:
    """The frame at ``position`` of ``result.video.frame_indices`` with its detections and articulations drawn.

    Args:
        rgb: (H, W, 3) uint8 RGB frame at the video's own size.
        result: the analysis result.
        position: index into ``result.video.frame_indices`` (and ``result.detections``).

    Returns:
        A new (H, W, 3) uint8 RGB image.
    """
    img = np.ascontiguousarray(rgb, dtype=np.uint8).copy()
    h, w = img.shape[:2]
    thick = max(1, round(min(w, h) / 240))
    scale = max(0.3, min(w, h) / 480 * 0.5)
    frame = result.video.frame_indices[position]
    dets = result.detections[position]
    for det in dets:  # masks first, so that boxes, axes and text stay crisp
        if det.mask is None or (det.mask.height, det.mask.width) != (h, w):
            continue
        m = det.mask.decode()
        tint = np.asarray(KIND_RGB[det.kind], dtype=np.float32)
        img[m] = ((1.0 - MASK_ALPHA) * img[m] + MASK_ALPHA * tint).astype(np.uint8)
    articulated = _articulated_detections(result, frame)
    for k, det in enumerate(dets):
        colour = KIND_RGB[det.kind]
        x1, y1, x2, y2 = det.box_xyxy_px
        cv2.rectangle(img, (int(round(x1)), int(round(y1))), (int(round(x2)), int(round(y2))), colour, thick)
        _text(img, f"{det.kind[0].upper()} {det.score:.2f}", (int(round(x1)) + 1, int(round(y1)) - 3), colour, scale)
        seg: NDArray[np.float64] | None
        if k in articulated:
            art, j = articulated[k]
            line = art.axis_lines_px[j]
            full = None if line is None else _oriented_line(art, line, result.camera)
            clipped = None if full is None else _clip_segment(full[:2], full[2:], _axis_rect(det, w, h))
            seg = None if clipped is None else np.concatenate(clipped)
        else:
            seg = _detection_axis(det, w, h)
        if seg is not None:
            _arrow(img, seg, colour, thick)
    drawn = {a.track_id for a, _ in articulated.values()}
    y = 0  # legend rows from the bottom
    for art in result.articulations:
        if frame not in art.frames:
            continue
        j = art.frames.index(frame)
        line = art.axis_lines_px[j]
        if art.track_id not in drawn and line is not None:
            _arrow(img, _oriented_line(art, line, result.camera), KIND_RGB[art.kind], thick)
        box = None if art.part_boxes_px is None or art.track_id in drawn else art.part_boxes_px[j]
        if box is not None:  # no detection of the part here: where the fitted model puts it, thinner
            cv2.rectangle(img, (int(round(box[0])), int(round(box[1]))), (int(round(box[2])), int(round(box[3]))),
                          KIND_RGB[art.kind], max(1, thick // 2))
        (_, th), base = cv2.getTextSize("Ag", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        _text(img, _value_text(art, j), (3, h - 2 - base - y), KIND_RGB[art.kind], scale)
        y += th + base + 4
    return img


# --------------------------------------------------------------------------------------------- encoding
@cache
def _encoder_accepts(codec: str, width: int, height: int) -> bool:
    try:
        ctx = cast(av.VideoCodecContext, av.CodecContext.create(codec, "w"))
        ctx.width, ctx.height, ctx.pix_fmt = width, height, "yuv420p"
        ctx.time_base = Fraction(1, 25)
        ctx.open()
    except (av.FFmpegError, ValueError, OverflowError):
        return False
    return True


def overlay_size(width: int, height: int) -> tuple[int, int]:
    """The (even) size ``overlay.mp4`` is encoded at for a ``width`` x ``height`` video.

    Raises:
        Arti3dError: the encoder takes neither the video's size nor its scaled-down fallback.
    """
    even = (width + width % 2, height + height % 2)
    codec = pick_encoder()
    if _encoder_accepts(codec, *even):
        return even
    s = FALLBACK_MAX_SIDE_PX / max(width, height)
    scaled = tuple(max(2, 2 * round(v * min(s, 1.0) / 2)) for v in (width, height))
    if _encoder_accepts(codec, scaled[0], scaled[1]):
        return scaled[0], scaled[1]
    raise Arti3dError(f"{OVERLAY_NAME} cannot be written for a {width}x{height} video: the {codec} encoder takes "
                      f"neither that size nor {scaled[0]}x{scaled[1]} (leave overlay out of --formats)")


def _pts(times_s: NDArray[np.float64], time_base: Fraction) -> list[int]:
    """Strictly increasing presentation times in ``time_base`` units."""
    out: list[int] = []
    for t in times_s:
        p = int(round(float(t) / time_base))
        out.append(max(p, out[-1] + 1) if out else max(p, 0))
    return out


def _frame_rate(result: VideoResult) -> Fraction:
    """The stream's nominal rate (players show it; the real times are in the timestamps)."""
    if result.video.fps > 0:
        return Fraction(result.video.fps).limit_denominator(1001)
    steps = np.diff(export_times_s(result.video))
    return Fraction(float(1.0 / np.median(steps))).limit_denominator(1001) if steps.size else Fraction(STILLS_FPS)


def write_overlay(result: VideoResult, outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write ``outdir/overlay.mp4`` (atomically) and return ``[path]``; ``[]`` when there are no frames."""
    n = len(result.video.frame_indices)
    if n == 0:
        _LOG.warning("%s: the result has no analysed frames; nothing to write", OVERLAY_NAME)
        return []
    w, h = result.video.width, result.video.height
    even_w, even_h = w + (w % 2), h + (h % 2)
    enc_w, enc_h = overlay_size(w, h)
    if (enc_w, enc_h) != (even_w, even_h):
        _LOG.warning("%s: written at %dx%d; the encoder cannot take the video's %dx%d", OVERLAY_NAME, enc_w, enc_h,
                     w, h)
    codec = pick_encoder()
    time_base = _FALLBACK_TIME_BASE if codec == FALLBACK_ENCODER else _TIME_BASE
    path = Path(outdir) / OVERLAY_NAME
    with atomic_write(path) as tmp:
        with av.open(str(tmp), "w", format="mp4") as container:
            stream = cast(av.VideoStream, container.add_stream(codec, rate=_frame_rate(result)))
            stream.width, stream.height, stream.pix_fmt = enc_w, enc_h, "yuv420p"
            stream.codec_context.time_base = time_base
            stream.time_base = time_base
            stream.options = {"crf": "20", "preset": "veryfast"} if codec == "libx264" else {}
            if codec == FALLBACK_ENCODER:
                stream.bit_rate = 4 * enc_w * enc_h
            for i, pts in enumerate(_pts(export_times_s(result.video), time_base)):
                rgb = frames(i)
                if rgb.shape != (h, w, 3):
                    raise ValueError(f"frame provider gave shape {rgb.shape} at position {i}; expected {(h, w, 3)}")
                img = draw_overlay(rgb, result, i)
                if (enc_w, enc_h) != (even_w, even_h):
                    img = cast("NDArray[np.uint8]", cv2.resize(img, (enc_w, enc_h), interpolation=cv2.INTER_AREA))
                elif (even_w, even_h) != (w, h):
                    img = cast("NDArray[np.uint8]", cv2.copyMakeBorder(img, 0, even_h - h, 0, even_w - w,
                                                                       cv2.BORDER_REPLICATE))
                vf = av.VideoFrame.from_ndarray(img, format="rgb24")
                vf.pts, vf.time_base = pts, time_base
                for packet in stream.encode(vf):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
    return [path]
