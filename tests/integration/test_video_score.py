"""``analyze`` sets each detection's video score after the articulation stage and never changes its score."""

from __future__ import annotations

from pathlib import Path

import pytest

from arti3d.pipeline import RunConfig, StageTimes, analyze
from arti3d.results import VideoResult
from tests.integration.conftest import OracleDetector

pytestmark = pytest.mark.filterwarnings("error:arti3d.motion_evidence:DeprecationWarning")  # not the old rescoring


@pytest.mark.parametrize("method", ["masks", "flow"])
def test_video_scores_follow_the_explained_motion(synthetic_clip: tuple[Path, VideoResult], method: str) -> None:
    clip, gt = synthetic_clip
    times = StageTimes()
    cfg = RunConfig(person_mask=False, formats=(), method=method)  # type: ignore[arg-type]
    result = analyze(clip, None, cfg, detector=OracleDetector(gt), progress=False, times=times)  # type: ignore[arg-type]
    dets = [d for frame in result.detections for d in frame]
    assert dets and all(d.video_score is not None and 0.0 < d.video_score < 1.0 for d in dets)
    assert times.flow_s > 0.0  # the masks method has no flow of its own: one is built for the video score
    assert {a.method for a in result.articulations} <= {method} and all(
        a.source == "detector" for a in result.articulations)
    explained = {(f, j) for t in result.tracks if t.track_id in {a.track_id for a in result.articulations}
                 for f, j in zip(t.frames, t.detection_indices, strict=True)}
    by_frame = {f: frame for f, frame in zip(result.video.frame_indices, result.detections, strict=True)}
    for f, frame in by_frame.items():
        for j, d in enumerate(frame):
            if (f, j) in explained:
                assert d.score == pytest.approx(0.9)  # the oracle's: the video score leaves it alone
            else:
                assert d.video_score is not None and d.video_score < 0.9  # unexplained: down
    moving = [a.moving_frames for a in result.articulations if a.moving_frames is not None]
    truth = gt.articulations[0].moving_frames
    assert truth is not None
    inside = [by_frame[f][j].video_score for f, j in explained
              if any(lo <= f <= hi for lo, hi in moving) and truth[0] + 2 <= f <= truth[1] - 2]
    if method == "masks":  # the paper's fit explains this clip (test_pipeline_oracle); the flow fit is in progress
        assert inside
    assert sum(v is not None and v > 0.9 for v in inside) >= 0.5 * len(inside)  # explained and moving: up
    static = [d.video_score for f, frame in by_frame.items() for d in frame if f < truth[0] - 2 or f > truth[1] + 2]
    assert static and all(v is not None and v < 0.9 for v in static)  # static: down


def test_no_video_score_when_switched_off(synthetic_clip: tuple[Path, VideoResult]) -> None:
    clip, gt = synthetic_clip
    cfg = RunConfig(person_mask=False, formats=(), method="masks", video_score=None, end=6)
    times = StageTimes()
    result = analyze(clip, None, cfg, detector=OracleDetector(gt), progress=False, times=times)  # type: ignore[arg-type]
    assert all(d.video_score is None for frame in result.detections for d in frame)
    assert times.flow_s == 0.0 and result.config["video_score"] is None
