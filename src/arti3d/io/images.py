"""Still images as RGB uint8 HxWx3 arrays (pixel grid of ``arti3d.conventions``: integer (u, v) = pixel centre).

Reads one image with Pillow (EXIF orientation applied, so portrait photos stay portrait), optionally downscaled
with the aspect ratio kept so that its longer side is at most ``max_side_px``; JPEGs are decoded at a reduced
scale directly (Pillow's ``draft``), so an 8000x8000 photo never needs a full-size buffer.
Every unreadable input raises :class:`arti3d.errors.InputError` with one line naming the file.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import cast

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageOps, UnidentifiedImageError

from arti3d.errors import InputError

__all__ = ["IMAGE_SUFFIXES", "fit_size", "grey_at_most", "image_header", "list_images", "natural_key", "read_image"]

#: File suffixes (lower case) treated as still images. GIFs are read as videos (they can be animated).
IMAGE_SUFFIXES: frozenset[str] = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"})

_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple[tuple[int, int | str], ...]:
    """Sort key that orders ``frame2.png`` before ``frame10.png`` (digit runs compare as numbers)."""
    parts = _DIGITS.split(name)
    return tuple((0, int(p)) if p.isdigit() else (1, p.lower()) for p in parts if p != "")


def list_images(folder: str | os.PathLike[str]) -> list[Path]:
    """The image files directly inside ``folder``, sorted naturally by name (hidden files skipped).

    Raises:
        InputError: the folder holds no image file.
    """
    root = Path(folder)
    files = [p for p in root.iterdir()
             if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in IMAGE_SUFFIXES]
    if not files:
        raise InputError(f"{root}: folder holds no images ({', '.join(sorted(IMAGE_SUFFIXES))})")
    return sorted(files, key=lambda p: natural_key(p.name))


def fit_size(width: int, height: int, max_side_px: int | None) -> tuple[int, int]:
    """(width, height) scaled down (never up) so the longer side is <= ``max_side_px``, aspect kept, each >= 1."""
    if max_side_px is None or max(width, height) <= max_side_px:
        return width, height
    scale = max_side_px / max(width, height)
    return max(1, round(width * scale)), max(1, round(height * scale))


def grey_at_most(rgb: NDArray[np.uint8], max_side_px: int) -> NDArray[np.uint8]:
    """The grey image of ``rgb`` (H, W, 3), downscaled (area average, never up) to :func:`fit_size`'s size."""
    import cv2  # here, not at import: reading image headers (the CLI's start-up) needs no OpenCV

    grey = cast("NDArray[np.uint8]", cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    height, width = grey.shape
    size = fit_size(width, height, max_side_px)
    if size != (width, height):
        grey = cast("NDArray[np.uint8]", cv2.resize(grey, size, interpolation=cv2.INTER_AREA))
    return grey


def _open(path: Path) -> Image.Image:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            return Image.open(path)
    except (UnidentifiedImageError, Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        raise InputError(f"{path}: not an image Pillow can read ({exc})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot open image ({exc})") from None


def image_header(path: str | os.PathLike[str]) -> tuple[int, int, str, str]:
    """(width, height, format, mode) read from the header only; the size is as displayed (EXIF orientation)."""
    p = Path(path)
    with _open(p) as img:
        width, height = img.size
        orientation = img.getexif().get(0x0112, 1)
        fmt, mode = (img.format or "unknown").lower(), img.mode
    if orientation in (5, 6, 7, 8):
        width, height = height, width
    return width, height, fmt, mode


def _to_rgb(img: Image.Image, path: Path) -> NDArray[np.uint8]:
    mode = img.mode
    if mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        arr = np.asarray(img, dtype=np.float64)
        peak = 65535.0 if mode.startswith("I;16") else max(float(arr.max()), 1.0)
        grey = np.clip(np.rint(arr * (255.0 / peak)), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(np.repeat(grey[:, :, None], 3, axis=2))
    if mode in ("F",) or mode.startswith("I;") or mode.startswith("BGR"):
        raise InputError(f"{path}: unsupported pixel format {mode!r} (expected 8-bit or 16-bit colour or grey)")
    if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in img.info):
        img = img.convert("RGBA")
        background = Image.new("RGBA", img.size, (0, 0, 0, 255))
        img = Image.alpha_composite(background, img)
    return np.ascontiguousarray(np.asarray(img.convert("RGB"), dtype=np.uint8))


def read_image(path: str | os.PathLike[str], *, max_side_px: int | None = None) -> NDArray[np.uint8]:
    """Read ``path`` as RGB uint8 ``(H, W, 3)``; transparent pixels are composited on black.

    Args:
        path: an image file Pillow decodes (see :data:`IMAGE_SUFFIXES`).
        max_side_px: when set, downscale (area filter, aspect kept) so that max(H, W) <= this.

    Raises:
        InputError: missing, unreadable, truncated or in an unsupported pixel format.
    """
    p = Path(path)
    if max_side_px is not None and max_side_px < 1:
        raise ValueError(f"max_side_px must be >= 1. Got {max_side_px}")
    try:
        with _open(p) as img:
            target = fit_size(*img.size, max_side_px)
            if target != img.size and img.format == "JPEG":
                img.draft("RGB", target)  # decode at 1/2, 1/4 or 1/8 scale, still >= target
            img.load()
            oriented = ImageOps.exif_transpose(img)
            target = fit_size(*oriented.size, max_side_px)
            if target == oriented.size:
                return _to_rgb(oriented, p)
            if oriented.mode not in ("RGB", "L"):
                oriented = Image.fromarray(_to_rgb(oriented, p))
            return _to_rgb(oriented.resize(target, Image.Resampling.BOX), p)
    except InputError:
        raise
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"{p}: cannot decode image ({exc})") from None
