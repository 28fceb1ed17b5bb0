"""Fixtures of the bad-input corpus: a random detector file and tiny inputs, all written by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from arti3d.detect import PRESETS, build_model, save_weights
from tests.io.media import write_video


@pytest.fixture(scope="session")
def model_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A randomly initialised lite detector written by the test (no shipped weights needed), made blind (its
    classifier always says background) so that runs that get as far as detection stay fast."""
    torch.manual_seed(0)
    model = build_model(PRESETS["lite"])
    with torch.no_grad():
        model.roi_heads.box_predictor.cls_score.weight.zero_()
        model.roi_heads.box_predictor.cls_score.bias.fill_(-20.0)
        model.roi_heads.box_predictor.cls_score.bias[0] = 20.0
    path = tmp_path_factory.mktemp("model") / "random-lite.pt"
    save_weights(model, path, half=True)
    return path


def tiny_frames(n: int, w: int = 64, h: int = 48) -> list[np.ndarray]:
    """``n`` random RGB frames."""
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (h, w, 3), dtype=np.uint8) for _ in range(n)]


@pytest.fixture(scope="session")
def tiny_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-frame 64x48 H.264 clip (shared, never written to)."""
    return write_video(tmp_path_factory.mktemp("video") / "clip.mp4", tiny_frames(2), codec="libx264")


class NoDetections:
    """A detector that finds nothing (the pipeline still writes every file)."""

    def __call__(self, frames: list[np.ndarray], frame_indices: list[int] | None = None,
                 camera: object = None) -> list[list[object]]:
        return [[] for _ in frames]
