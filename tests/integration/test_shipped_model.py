"""End to end with the SHIPPED model on a generated clip: the articulation is found, right type, axis < 15 deg.

The shipped model must find the articulation of a generated door clip (seed 1, the demo's clip until the demo clip
was chosen by a criterion on the ground truth alone; shortened here to keep the suite fast). ``arti3d demo`` grades
the shipped model on its own clip with a verdict instead of asserting it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arti3d.pipeline import RunConfig, analyze
from arti3d.results import VideoResult
from arti3d.synth import SynthConfig, generate_clip

#: The generated clip of this check: a door closing from 40 to 18 degrees of opening.
CHECK_SEED = 1


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[VideoResult, VideoResult]:
    root = tmp_path_factory.mktemp("shipped")
    cfg = SynthConfig(width=640, height=480, num_frames=45, negative_fraction=0.0, write_frames=False)
    summary = generate_clip(cfg, seed=CHECK_SEED, outdir=root / "synth")
    gt = VideoResult.load(summary.path / "gt.json")
    result = analyze(summary.path / "clip.mp4", root / "out", RunConfig(person_mask=False), progress=False)
    return result, gt


def test_shipped_model_finds_the_demo_articulation(demo_run: tuple[VideoResult, VideoResult]) -> None:
    result, gt = demo_run
    truth = gt.articulations[0]
    assert result.articulations, "no articulation found"
    art = max(result.articulations, key=lambda a: a.confidence)
    assert art.kind == truth.kind
    c = abs(float(np.dot(art.axis.d, truth.axis.d)))
    assert math.degrees(math.acos(min(1.0, c))) < 15.0


def test_shipped_model_outputs_are_complete(demo_run: tuple[VideoResult, VideoResult]) -> None:
    result, _ = demo_run
    assert len(result.video.frame_indices) == 45
    assert any(len(f) for f in result.detections), "the shipped model detected nothing on its own kind of data"
