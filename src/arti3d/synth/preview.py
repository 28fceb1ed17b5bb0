"""Contact sheet of generated clips with their ground truth drawn on. Units: pixels.

For each clip (up to ``max_clips``) three key frames (first, middle, last) are tiled in a row, with the
visible mask (green tint and outline), the amodal outline (yellow), the box (cyan), the 2D axis (red for
rotation, magenta arrow for translation), the person mask outline (blue), and a caption with the
category, motion type and per-frame angle or displacement. Negative clips say "negative".
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.errors import InputError
from arti3d.io.atomic import write_bytes_atomic
from arti3d.results import VideoResult

__all__ = ["draw_frame", "write_preview"]

_TILE_W = 320


def _outline(img: NDArray[np.uint8], mask: NDArray[np.bool_], colour: tuple[int, int, int]) -> None:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(img, contours, -1, colour, 1, lineType=cv2.LINE_AA)


def draw_frame(rgb: NDArray[np.uint8], result: VideoResult, extra: dict[str, NDArray], pos: int) -> NDArray[np.uint8]:
    """One annotated frame (RGB uint8) at position ``pos`` of the clip."""
    img = rgb.copy()
    visible = extra["visible"][pos]
    img[visible] = (0.6 * img[visible] + 0.4 * np.array([40, 220, 60])).astype(np.uint8)
    _outline(img, extra["amodal"][pos], (255, 230, 0))
    _outline(img, extra["person"][pos], (60, 120, 255))
    h, w = img.shape[:2]
    caption = f"{result.config.get('category', '?')} "
    for det in result.detections[pos]:
        x1, y1, x2, y2 = (int(round(v)) for v in det.box_xyxy_px)
        cv2.rectangle(img, (x1, y1), (x2 - 1, y2 - 1), (0, 230, 230), 1)
        if det.kind == "rotation":
            line = det.rotation_axis_line(w, h)
            if line is not None:
                cv2.line(img, (int(line[0]), int(line[1])), (int(line[2]), int(line[3])), (255, 40, 40), 2)
        else:
            d = det.translation_direction()
            c = det.center_px
            if d is not None:
                end = c + d * 0.3 * min(x2 - x1, y2 - y1)
                cv2.arrowedLine(img, (int(c[0]), int(c[1])), (int(end[0]), int(end[1])), (255, 0, 255), 2)
    if result.articulations:
        art = result.articulations[0]
        value = art.values_deg_or_m[pos]
        caption += f"{art.kind} {value:.1f} deg" if art.kind == "rotation" else f"{art.kind} {value:.3f} m"
    else:
        caption += "negative"
    caption += f" f{result.video.frame_indices[pos]}"
    cv2.putText(img, caption, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, caption, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def write_preview(outdir: str | os.PathLike[str], path: str | os.PathLike[str] | None = None,
                  max_clips: int = 12) -> Path:
    """Write a contact sheet PNG of the clips under ``outdir/clips`` (default ``outdir/preview.png``)."""
    root = Path(outdir)
    clips = sorted(p for p in (root / "clips").glob("*") if (p / "gt.json").is_file())[:max_clips]
    if not clips:
        raise InputError(f"{root}: no clips/*/gt.json to preview")
    rows = []
    for folder in clips:
        result = VideoResult.load(folder / "gt.json")
        try:
            with np.load(folder / "extra.npz") as data:
                extra = {k: data[k] for k in ("visible", "amodal", "person")}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            raise InputError(f"{folder / 'extra.npz'}: not a readable extra.npz ({type(exc).__name__}: "
                             f"{exc})") from None
        n = len(result.video.frame_indices)
        tiles = []
        for pos in (0, n // 2, n - 1):
            frame_path = folder / "frames" / f"{result.video.frame_indices[pos]:06d}.jpg"
            bgr = cv2.imread(str(frame_path))
            if bgr is None:
                key = root / "keyframes" / f"{folder.name}_{result.video.frame_indices[pos]}.jpg"
                bgr = cv2.imread(str(key))
            if bgr is None:
                bgr = np.zeros((result.video.height, result.video.width, 3), np.uint8)
            tile = draw_frame(cast("NDArray[np.uint8]", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)), result, extra, pos)
            scale = _TILE_W / tile.shape[1]
            tiles.append(cv2.resize(tile, (_TILE_W, int(round(tile.shape[0] * scale))), interpolation=cv2.INTER_AREA))
        rows.append(np.concatenate(tiles, axis=1))
    sheet = np.concatenate(rows, axis=0)
    out = Path(path) if path is not None else root / "preview.png"
    ok, buf = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return write_bytes_atomic(out, buf.tobytes())
