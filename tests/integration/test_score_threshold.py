"""The run's score threshold is the one threshold: a model whose own threshold is higher does not hide what it
asks for (the official preset's 0.7 used to make ``--score-threshold 0.3`` a no-op)."""

from __future__ import annotations

import dataclasses

import torch

from arti3d.articulate import ArticulationConfig
from arti3d.detect import PRESETS, Detector, build_model, save_weights
from arti3d.pipeline import RunConfig, analyze

#: The lite network at 224 px, with the authors' threshold 0.7 (random weights score about 1/3 per class).
HIGH = dataclasses.replace(PRESETS["lite"], input_max_size_px=(224, 224), score_threshold=0.7,
                           detections_per_image=5)
#: Output scores as the detector gave them (unexplained detections are not scaled down).
KEEP_SCORES = ArticulationConfig(unexplained_score_factor=1.0)


def _scores(result) -> list[float]:
    return [d.score for frame in result.detections for d in frame]


def test_run_threshold_below_the_models_own_is_applied(synthetic_clip, tmp_path):
    clip, _ = synthetic_clip
    torch.manual_seed(0)
    path = save_weights(build_model(HIGH), tmp_path / "high.pt")
    run = RunConfig(model=str(path), end=3, person_mask=False, score_threshold=0.3, video_score=None,
                    articulation=KEEP_SCORES)
    low = _scores(analyze(clip, None, run, progress=False))
    assert low and all(0.3 <= s < 0.7 for s in low)  # the model alone (0.7) keeps none of these
    high = _scores(analyze(clip, None, dataclasses.replace(run, score_threshold=0.9), progress=False))
    assert high == []


def test_a_detector_passed_in_gets_the_run_threshold_and_keeps_its_own(synthetic_clip, tmp_path):
    clip, _ = synthetic_clip
    torch.manual_seed(0)
    detector = Detector(build_model(HIGH))
    run = RunConfig(end=3, person_mask=False, score_threshold=0.3, video_score=None, articulation=KEEP_SCORES)
    assert _scores(analyze(clip, None, run, progress=False, detector=detector))
    assert detector.model.roi_heads.score_thresh == 0.7  # restored after the run
    assert detector(*_first_frame(clip)) == [[]]  # on its own, the model still drops scores <= 0.7


def _first_frame(clip):
    from arti3d.io.video import open_video

    frame = next(iter(open_video(clip, end=1)))
    return [frame.rgb], [frame.index]
