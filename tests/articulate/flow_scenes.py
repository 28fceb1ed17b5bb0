"""Rendered frames whose optical flow is real: a textured rectangle moving over a textured background."""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

W, H, N = 240, 180, 8
#: The rectangle's true box: columns 80-159, rows 50-129.
X0, Y0, X1, Y1 = 80, 50, 160, 130


def texture(rng: np.random.Generator, h: int, w: int) -> NDArray[np.uint8]:
    noise = rng.uniform(0, 255, (h, w)).astype(np.float32)
    return np.clip(cv2.GaussianBlur(noise, (0, 0), 1.5) * 2.5 - 190, 0, 255).astype(np.uint8)


def render_frames(motion: Callable[[int], NDArray[np.float64]], seed: int = 0) -> list[NDArray[np.uint8]]:
    """N RGB frames: a static textured background and a textured rectangle moved by the 2x3 affine map
    ``motion(k)`` (rectangle pixels -> image pixels) in frame k."""
    rng = np.random.default_rng(seed)
    background = texture(rng, H, W)
    part = texture(rng, Y1 - Y0, X1 - X0)
    frames = []
    for k in range(N):
        a = motion(k)
        warped = cv2.warpAffine(part, a, (W, H), flags=cv2.INTER_LINEAR)
        inside = cv2.warpAffine(np.ones_like(part), a, (W, H), flags=cv2.INTER_NEAREST) > 0
        grey = np.where(inside, warped, background)
        frames.append(np.repeat(grey[:, :, None], 3, axis=2))
    return frames


def slide(k: int) -> NDArray[np.float64]:
    """Slides right by 3 px per frame (30 fps: 9 px per 0.1 s)."""
    return np.array([[1.0, 0.0, X0 + 3.0 * k], [0.0, 1.0, Y0]])


def swing(k: int) -> NDArray[np.float64]:
    """A door seen from the front closing about its left edge (x = X0): its width shrinks by 4 % a frame."""
    return np.array([[1.0 - 0.04 * k, 0.0, X0], [0.0, 1.0, Y0]])


def static(k: int) -> NDArray[np.float64]:
    return slide(0)
