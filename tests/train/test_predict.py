"""predict_keyframes: one result.json per clip of a cached_set, at the key frames' offsets, scored by arti3d eval."""

from __future__ import annotations

import dataclasses
import json

import torch

from arti3d.detect import PRESETS, Detector, build_model
from arti3d.eval import evaluate_paths
from arti3d.results import VideoResult
from arti3d.train import predict_keyframes
from tests.train.toydata import write_toy_dataset


def test_predict_keyframes_writes_one_result_per_clip(tmp_path):
    toy = write_toy_dataset(tmp_path / "toy", num_images=3, width=128, height=96)
    torch.manual_seed(0)
    config = dataclasses.replace(PRESETS["lite"], input_max_size_px=(128, 96), score_threshold=0.0,
                                 detections_per_image=3)
    detector = Detector(build_model(config).eval())
    written = predict_keyframes(detector, toy, tmp_path / "pred", progress=False)
    assert sorted(p.parent.name for p in written) == ["toy000", "toy001", "toy002"]
    for path in written:
        result = VideoResult.load(path)
        assert result.video.source == path.parent.name  # how arti3d eval names the clip
        assert result.video.frame_indices == (5,)  # the key frame's offset, not its position
        assert (result.video.width, result.video.height) == (128, 96)
        assert len(result.detections[0]) == 3 and result.config["keyframes_only"] is True
    # The key frames of the JSON are exactly what arti3d eval expects (a copy without the toy clips/ folder).
    alone = tmp_path / "alone" / "cached_set_train.json"
    alone.parent.mkdir()
    alone.write_text(json.dumps(json.loads(toy.read_text())))
    report = evaluate_paths(tmp_path / "pred", alone)
    assert report.coverage.frames == 3
