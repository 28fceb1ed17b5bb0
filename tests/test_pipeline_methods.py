"""``RunConfig.method``: the paper's baselines ("detector", "flow-normal") through ``analyze``."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.pipeline import METHODS, RunConfig, StageTimes, analyze
from arti3d.results import FrameDetection, validate_result_dict
from tests.articulate.flow_scenes import X0, X1, Y0, Y1, H, N, W, render_frames, slide

#: A static front beside the sliding part (the detector's false positive) and the part where it starts.
STATIC = (10.0, 10.0, 60.0, 60.0)
PART = (float(X0), float(Y0), float(X1), float(Y1))


class FixedDetector:
    """The same two detections in every frame: the part (0.9, normal tilted) and a static front (0.2)."""

    def __call__(self, frames: Sequence[NDArray[np.uint8]],
                 frame_indices: Sequence[int] | None = None, camera: object = None) -> list[list[FrameDetection]]:
        idx = list(frame_indices) if frame_indices is not None else list(range(len(frames)))
        return [[FrameDetection(frame_index=i, box_xyxy_px=PART, score=0.9, kind="translation",
                                plane_normal=(0.6, 0.0, 0.8), translation_axis=(0.0, 1.0)),
                 FrameDetection(frame_index=i, box_xyxy_px=STATIC, score=0.2, kind="rotation",
                                plane_normal=(0.0, 0.0, 1.0))] for i in idx]


@pytest.fixture(scope="module")
def sliding_frames(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("slide")
    for k, rgb in enumerate(render_frames(slide)):
        cv2.imwrite(str(folder / f"{k:03d}.png"), rgb)
    return folder


def _analyze(folder: Path, method: str) -> tuple[object, StageTimes]:
    times = StageTimes()
    cfg = RunConfig(method=method, person_mask=False, score_threshold=0.5, formats=())  # type: ignore[arg-type]
    return analyze(folder, None, cfg, detector=FixedDetector(), progress=False, times=times), times  # type: ignore[arg-type]


def test_methods_listed() -> None:
    assert METHODS == ("flow", "masks", "detector", "flow-normal")
    with pytest.raises(ValueError, match="RunConfig.method must be one of"):
        RunConfig(method="raft")  # type: ignore[arg-type]


def test_detector_method_keeps_the_detections_as_given(sliding_frames: Path) -> None:
    result, times = _analyze(sliding_frames, "detector")
    assert result.articulations == () and result.tracks == ()  # type: ignore[attr-defined]
    expected = FixedDetector()([np.zeros((H, W, 3), np.uint8)] * N, list(range(N)))
    # above the run threshold (0.5), scores and axes untouched (no tracking, no motion re-scoring)
    assert [list(f) for f in result.detections] == [[d for d in f if d.score >= 0.5] for f in expected]  # type: ignore[attr-defined]
    assert times.flow_s == 0.0
    validate_result_dict(result.to_dict())  # type: ignore[attr-defined]


def test_flow_normal_method_finds_the_moving_part(sliding_frames: Path) -> None:
    result, times = _analyze(sliding_frames, "flow-normal")
    assert result.articulations == () and result.tracks == ()  # type: ignore[attr-defined]
    assert result.config["method"] == "flow-normal" and "weights" in result.config["flow_normal"]  # type: ignore[attr-defined]
    dets = [d for f in result.detections for d in f]  # type: ignore[attr-defined]
    assert len(dets) == N  # one moving region per frame, none on the static front
    for d in dets:
        x1, y1, x2, y2 = d.box_xyxy_px
        assert x1 > 60 and abs(y1 - Y0) < 8 and abs(y2 - Y1) < 8
        assert d.kind == "translation"
    # the normal comes from the overlapping detection only (the static front does not overlap)
    assert dets[0].plane_normal == pytest.approx((0.6, 0.0, 0.8))
    assert times.flow_s > 0.0
    validate_result_dict(result.to_dict())  # type: ignore[attr-defined]


def test_run_method_flag_fills_the_config() -> None:
    from arti3d.cli.main import build_parser
    from arti3d.cli.run import config_from_args

    parser = build_parser()
    assert config_from_args(parser.parse_args(["run", "x.mp4", "-o", "out"])).method == "flow"
    args = parser.parse_args(["run", "x.mp4", "-o", "out", "--method", "flow-normal"])
    assert config_from_args(args).method == "flow-normal"
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "x.mp4", "-o", "out", "--method", "raft"])


@pytest.mark.parametrize(("image_fps", "warned"), [(5.0, True), (30.0, False)])
def test_the_flow_method_warns_when_few_frames_a_second_are_analysed(
        sliding_frames: Path, caplog: pytest.LogCaptureFixture, image_fps: float, warned: bool) -> None:
    cfg = RunConfig(person_mask=False, score_threshold=0.5, formats=(), image_fps=image_fps, hand_every=0,
                    flip_rescue=False)
    with caplog.at_level(logging.WARNING, logger="arti3d.pipeline"):
        analyze(sliding_frames, None, cfg, detector=FixedDetector(), progress=False)  # type: ignore[arg-type]
    sparse = [r.getMessage() for r in caplog.records if "frames a second are analysed" in r.getMessage()]
    assert bool(sparse) == warned, sparse
    if warned:
        assert f"{image_fps:.1f} frames a second" in sparse[0] and "--stride 1" in sparse[0]
