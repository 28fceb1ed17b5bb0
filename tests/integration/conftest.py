"""Fixtures for end-to-end runs: a small synthetic clip with ground truth, and an oracle detector."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.results import FrameDetection, VideoResult
from arti3d.synth import SynthConfig, generate_clip


class OracleDetector:
    """Returns the ground-truth parts of a synthetic clip as detections (score 0.9), by frame index.

    It stands in for the network so that the pipeline's other stages are tested on exact inputs.
    """

    def __init__(self, gt: VideoResult) -> None:
        self._by_frame = {i: frame for i, frame in zip(gt.video.frame_indices, gt.detections, strict=True)}

    def __call__(self, frames: Sequence[NDArray[np.uint8]],
                 frame_indices: Sequence[int] | None = None, camera: object = None) -> list[list[FrameDetection]]:
        idx = list(frame_indices) if frame_indices is not None else list(range(len(frames)))
        return [[replace(d, score=0.9) for d in self._by_frame.get(i, ())] for i in idx]


@pytest.fixture(scope="session")
def synthetic_clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, VideoResult]:
    """(clip.mp4, ground truth) of a 30-frame 320x240 positive clip with a fixed seed."""
    root = tmp_path_factory.mktemp("synth")
    cfg = SynthConfig(width=320, height=240, num_frames=30, negative_fraction=0.0, write_frames=False)
    summary = generate_clip(cfg, seed=1, outdir=root)
    gt = VideoResult.load(summary.path / "gt.json")
    assert gt.articulations, "the fixture clip must contain an articulation"
    return summary.path / "clip.mp4", gt
