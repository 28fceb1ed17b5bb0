"""``arti3d eval --score raw|video``: the per-frame score by default (the paper's protocol), the video score on ask."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from arti3d.cli.main import main
from arti3d.eval import EvalConfig, EvalInputError, evaluate_paths
from arti3d.results import VideoResult
from tests.eval.factories import det, random_dataset, save_predictions, save_synthetic


def _with_scores(result: VideoResult, score: float, video_score: float | None) -> VideoResult:
    return dataclasses.replace(result, detections=tuple(
        tuple(dataclasses.replace(d, score=score, video_score=video_score) for d in frame)
        for frame in result.detections))


def _data(tmp_path: Path, rng: np.random.Generator, negative_video_score: float | None = 0.1) -> tuple[Path, Path]:
    """Ground truth, and predictions whose raw scores rank every negative frame first (a false detection at
    0.9 against true ones at 0.4) while their video scores rank every positive frame first (0.9 vs 0.1)."""
    gt = random_dataset(rng, n_pos=4, n_neg=2, frames=5)
    pred = {}
    for clip, result in gt.items():
        if result.articulations or any(result.detections):
            pred[clip] = _with_scores(result, 0.4, 0.9)
        else:
            false = [[dataclasses.replace(det(0, (10, 10, 200, 200)), score=0.9, video_score=negative_video_score)]
                     for _ in result.detections]
            pred[clip] = dataclasses.replace(result, detections=tuple(
                tuple(dataclasses.replace(d, frame_index=f) for d in ds)
                for f, ds in zip(result.video.frame_indices, false, strict=True)))
    return save_synthetic(tmp_path / "gt", gt), save_predictions(tmp_path / "pred", pred)


def test_raw_is_the_default_and_video_reranks(tmp_path: Path, rng: np.random.Generator) -> None:
    gt, pred = _data(tmp_path, rng)
    raw = evaluate_paths(pred, gt)
    assert raw.config.score == "raw" and raw.recognition.auroc == 0.0
    video = evaluate_paths(pred, gt, EvalConfig(score="video"))
    assert video.recognition.auroc == 1.0
    assert video.to_dict()["score"] == "video" and video.to_dict()["config"]["score"] == "video"
    # the matching does not depend on the score: the same parts are found at bbox level
    assert video.ap.npos == raw.ap.npos
    with pytest.raises(ValueError, match="EvalConfig.score"):
        EvalConfig(score="best")  # type: ignore[arg-type]


def test_cli_score_flag(tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]) -> None:
    gt, pred = _data(tmp_path, rng)
    assert main(["eval", "--pred", str(pred), "--gt", str(gt), "--out", str(tmp_path / "raw")]) == 0
    assert "video score" not in capsys.readouterr().out
    assert main(["eval", "--pred", str(pred), "--gt", str(gt), "--score", "video", "--out", str(tmp_path / "v")]) == 0
    assert "ranked by the video score" in capsys.readouterr().out
    raw = json.loads((tmp_path / "raw" / "metrics.json").read_text(encoding="utf-8"))
    video = json.loads((tmp_path / "v" / "metrics.json").read_text(encoding="utf-8"))
    assert (raw["score"], raw["recognition"]["auroc"]) == ("raw", 0.0)
    assert (video["score"], video["recognition"]["auroc"]) == ("video", 1.0)
    assert main(["eval", "--pred", str(pred), "--gt", str(gt), "--score", "best"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_video_score_of_a_file_without_one_is_a_one_line_error(tmp_path: Path, rng: np.random.Generator,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    gt, pred = _data(tmp_path, rng, negative_video_score=None)
    assert evaluate_paths(pred, gt).recognition.auroc == 0.0  # raw still works
    with pytest.raises(EvalInputError, match=r"result.json: detections\[0\]\[0\] has no video_score"):
        evaluate_paths(pred, gt, EvalConfig(score="video"))
    assert main(["eval", "--pred", str(pred), "--gt", str(gt), "--score", "video"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--score raw" in err


def test_a_schema_1_0_prediction_is_scored_raw(tmp_path: Path) -> None:
    old = tmp_path / "pred" / "clip" / "result.json"  # named by its folder: its source "clip.mp4" is generic
    old.parent.mkdir(parents=True)
    old.write_bytes((Path(__file__).parents[1] / "data" / "result_v1_0.json").read_bytes())
    result = VideoResult.load(old)
    gt = save_synthetic(tmp_path / "gt", {"clip": result})
    assert evaluate_paths(old, gt).coverage.frames == 3
    with pytest.raises(EvalInputError, match="no video_score"):
        evaluate_paths(old, gt, EvalConfig(score="video"))
