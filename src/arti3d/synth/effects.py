"""Camera effects applied to the shaded linear image: exposure, vignetting, blur, noise, gamma. Units: pixels.

All parameters are drawn once per clip (:func:`sample_effects`) so frames are consistent; the noise is
drawn per frame from the clip's generator. Compression (JPEG for frames, H.264 for the video) happens
in the writer.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.synth.shapes import Sampler

__all__ = ["Effects", "apply_effects", "motion_kernel", "sample_effects"]


@dataclass(frozen=True, slots=True)
class Effects:
    """Per-clip camera effect parameters.

    Attributes:
        exposure: multiplier of the linear image (set from the first frame).
        vignette: darkening at the image corners (0 = none).
        defocus_px: Gaussian blur sigma in pixels.
        noise_dn: read-noise sigma in 8-bit levels.
        shot_noise: shot-noise scale (sigma = shot_noise * sqrt(level)).
        gamma: display gamma.
        blur_fraction: exposure time as a fraction of the frame interval (motion blur length).
        contrast: strength of the S-shaped tone curve (0 = plain gamma).
        saturation: colour saturation multiplier (1 = unchanged).
        jpeg_quality: JPEG quality of the written frames.
        crf: H.264 constant rate factor of the written video.
    """

    exposure: float
    vignette: float
    defocus_px: float
    noise_dn: float
    shot_noise: float
    gamma: float
    blur_fraction: float
    contrast: float
    saturation: float
    jpeg_quality: int
    crf: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def sample_effects(sampler: Sampler, first_linear: NDArray[np.float32]) -> Effects:
    """Random effects; the exposure puts the 97th percentile of the first frame at 0.8 to 1.05."""
    p97 = float(np.percentile(first_linear.max(axis=2), 97))
    return Effects(
        exposure=sampler.uniform("exposure_target", 0.8, 1.05) / max(p97, 1e-3),
        vignette=sampler.uniform("vignette", 0.0, 0.45),
        defocus_px=sampler.uniform("defocus_px", 0.3, 1.1),
        noise_dn=sampler.uniform("noise_dn", 0.5, 4.0),
        shot_noise=sampler.uniform("shot_noise", 0.0, 0.6),
        gamma=sampler.uniform("gamma", 2.0, 2.4),
        blur_fraction=sampler.uniform("blur_fraction", 0.0, 0.6),
        contrast=sampler.uniform("contrast", 0.0, 0.8),
        saturation=sampler.uniform("saturation", 0.85, 1.3),
        jpeg_quality=sampler.integer("jpeg_quality", 72, 95),
        crf=sampler.integer("crf", 17, 28),
    )


def motion_kernel(shift_px: NDArray[np.float64]) -> NDArray[np.float32] | None:
    """A normalised line kernel along ``shift_px`` (du, dv), or None when shorter than 1 px."""
    length = float(np.hypot(*shift_px))
    if length < 1.0:
        return None
    size = int(math.ceil(length)) | 1
    k = np.zeros((size, size), np.float32)
    c = size // 2
    d = shift_px / length
    for s in np.linspace(-length / 2, length / 2, max(2, int(length * 2))):
        k[int(round(c + s * d[1])), int(round(c + s * d[0]))] = 1.0
    return k / k.sum()


@functools.cache
def _vignette(height: int, width: int, strength: float) -> NDArray[np.float32]:
    yy, xx = np.ogrid[0:height, 0:width]
    r2 = ((xx - width / 2) / (width / 2)) ** 2 + ((yy - height / 2) / (height / 2)) ** 2
    return (1.0 - strength * 0.5 * r2).astype(np.float32)[..., None]


@functools.cache
def _gamma_lut(gamma: float, contrast: float = 0.0) -> NDArray[np.uint8]:
    """12-bit linear -> 8-bit display: gamma, then a blend towards the smoothstep S-curve (contrast)."""
    y = (np.arange(4096, dtype=np.float64) / 4095.0) ** (1.0 / gamma)
    y = (1.0 - contrast) * y + contrast * y * y * (3.0 - 2.0 * y)
    return np.round(y * 255.0).astype(np.uint8)


def apply_effects(linear: NDArray[np.float32], fx: Effects, rng: np.random.Generator,
                  blur_shift_px: NDArray[np.float64] | None = None,
                  object_blur: tuple[NDArray[np.float64], NDArray[np.bool_]] | None = None) -> NDArray[np.uint8]:
    """Linear RGB (H, W, 3) -> displayed RGB uint8 with the clip's effects and fresh noise.

    Order: exposure and vignetting (linear), gamma (12-bit table), camera motion blur along
    ``blur_shift_px``, object motion blur (``object_blur`` = (image shift of the moving part, its mask):
    the image blurred along the shift, blended in over the dilated mask), defocus (display values, uint8),
    then read and shot noise. Ground-truth masks stay those of the sharp geometry.
    """
    h, w = linear.shape[:2]
    img = linear * np.float32(fx.exposure * 4095.0)
    if fx.saturation != 1.0:
        # out = lum + s (in - lum), as one 3x3 colour matrix.
        weights = np.array([0.2126, 0.7152, 0.0722], np.float32)
        mat = np.float32(fx.saturation) * np.eye(3, dtype=np.float32) + \
            np.float32(1.0 - fx.saturation) * np.ones((3, 1), np.float32) * weights[None, :]
        img = cast("NDArray[np.floating[Any]]", cv2.transform(img, mat))
    if fx.vignette > 0:
        img *= _vignette(h, w, round(fx.vignette, 6))
    codes = np.clip(img + np.float32(0.5), 0, 4095).astype(np.uint16)
    out = _gamma_lut(round(fx.gamma, 6), round(fx.contrast, 6))[codes]
    if blur_shift_px is not None:
        kernel = motion_kernel(blur_shift_px * fx.blur_fraction)
        if kernel is not None:
            out = cv2.filter2D(out, -1, kernel, borderType=cv2.BORDER_REFLECT)
    if object_blur is not None:
        # A linear kernel is only a fair stand-in for short streaks: cap it at 8 px.
        shift = object_blur[0] * fx.blur_fraction
        length = float(np.hypot(*shift))
        kernel = motion_kernel(shift * min(1.0, 8.0 / length) if length > 0 else shift)
        rows = np.flatnonzero(object_blur[1].any(axis=1))
        cols = np.flatnonzero(object_blur[1].any(axis=0))
        if kernel is not None and rows.size:
            grow = kernel.shape[0] | 1
            y0, y1 = max(0, rows[0] - 2 * grow), min(h, rows[-1] + 2 * grow + 1)
            x0, x1 = max(0, cols[0] - 2 * grow), min(w, cols[-1] + 2 * grow + 1)
            mask = object_blur[1][y0:y1, x0:x1].astype(np.uint8)
            soft = cv2.dilate(mask, np.ones((grow, grow), np.uint8)).astype(np.float32)
            soft = cast("NDArray[np.float32]", cv2.blur(soft, (grow, grow)))[..., None]
            roi = out[y0:y1, x0:x1]
            moved = cv2.filter2D(roi, -1, kernel, borderType=cv2.BORDER_REFLECT).astype(np.float32)
            out = out.copy()
            out[y0:y1, x0:x1] = (roi.astype(np.float32) * (1.0 - soft) + moved * soft + 0.5).astype(np.uint8)
    if fx.defocus_px > 0.25:
        out = cv2.GaussianBlur(out, (0, 0), fx.defocus_px)
    noise = _noise_field(rng, out.shape)
    sigma = np.sqrt(np.float32(fx.noise_dn ** 2) + np.float32(fx.shot_noise ** 2) * np.arange(256, dtype=np.float32))
    noisy = sigma[out]
    noisy *= noise
    noisy += out
    np.clip(noisy, 0, 255, out=noisy)
    return noisy.astype(np.uint8)


_POOL: dict[tuple[int, ...], NDArray[np.float32]] = {}


def _noise_field(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.float32]:
    """Unit Gaussian noise of ``shape``: a random window of a fixed pool, flipped at random (4x faster).

    The pool comes from a fixed seed (not from ``rng``, so the noise never depends on the order in which a
    process generates clips); the window offset and the flips are drawn from ``rng``.
    """
    h, w = shape[0], shape[1]
    key = tuple(shape)
    if key not in _POOL:
        pool_rng = np.random.default_rng(20220)
        _POOL[key] = pool_rng.standard_normal((h + 64, w + 64) + tuple(shape[2:]), dtype=np.float32)
    pool = _POOL[key]
    dy, dx = (int(v) for v in rng.integers(0, 65, size=2))
    field = pool[dy:dy + h, dx:dx + w]
    flips = int(rng.integers(0, 4))
    if flips & 1:
        field = field[::-1]
    if flips & 2:
        field = field[:, ::-1]
    return field
