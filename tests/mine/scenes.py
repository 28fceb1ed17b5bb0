"""Synthetic footage for the mining tests: textured scenes, a cut, a pan, and a fake hand counter."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from tests.io.media import write_video


def texture(rng: np.random.Generator, height: int, width: int) -> NDArray[np.uint8]:
    """A cluttered scene: smooth colour noise plus random rectangles and discs (plenty of ORB corners)."""
    base = cv2.resize(rng.integers(0, 255, (height // 16, width // 16, 3), dtype=np.uint8), (width, height),
                      interpolation=cv2.INTER_CUBIC)
    for _ in range(60):
        colour = tuple(int(c) for c in rng.integers(0, 255, 3))
        x, y = int(rng.integers(0, width)), int(rng.integers(0, height))
        if rng.random() < 0.5:
            cv2.rectangle(base, (x, y), (x + int(rng.integers(8, 50)), y + int(rng.integers(8, 50))), colour, -1)
        else:
            cv2.circle(base, (x, y), int(rng.integers(4, 20)), colour, -1)
    return base


def noisy(rng: np.random.Generator, rgb: NDArray[np.uint8], sigma: float = 2.0) -> NDArray[np.uint8]:
    """Sensor noise, so that static frames are not bit-identical."""
    return np.clip(rgb + rng.normal(0, sigma, rgb.shape), 0, 255).astype(np.uint8)


def cut_and_pan_frames(rng: np.random.Generator, width: int = 320, height: int = 240) -> list[NDArray[np.uint8]]:
    """Frames 0-59 scene A (static), 60-119 scene B (static), 120-164 a pan over B at 6 px/frame,
    165-224 static at the pan's end."""
    scene_a = texture(rng, height, width)
    wide_b = texture(rng, height, width + 300)
    frames = [noisy(rng, scene_a) for _ in range(60)]
    frames += [noisy(rng, wide_b[:, :width]) for _ in range(60)]
    frames += [noisy(rng, wide_b[:, 6 * (k + 1): 6 * (k + 1) + width]) for k in range(45)]
    frames += [noisy(rng, wide_b[:, 270: 270 + width]) for _ in range(60)]
    return frames


def write_cut_and_pan(path: Path, rng: np.random.Generator, fps: int = 30) -> Path:
    """The cut-and-pan video as H.264."""
    return write_video(path, cut_and_pan_frames(rng), fps=fps, codec="libx264")


def static_video(path: Path, rng: np.random.Generator, seconds: float, fps: int = 30, width: int = 160,
                 height: int = 120) -> Path:
    """One static shot of ``seconds``."""
    scene = texture(rng, height, width)
    return write_video(path, [noisy(rng, scene) for _ in range(round(seconds * fps))], fps=fps, codec="libx264")


class CountBrightSpots:
    """A picklable stand-in for mediapipe Hands: 'a hand' when the frame has a saturated white patch."""

    def __call__(self, rgb: NDArray[np.uint8]) -> int:
        return int((rgb.min(axis=2) > 250).mean() > 0.01)
