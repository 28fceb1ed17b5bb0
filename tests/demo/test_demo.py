"""The demo: the clips are described from their ground truth, the verdicts follow the stated tolerances, the
demo clip is chosen by the ground truth alone, outputs name their kept inputs, the real clip ships legally."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import av
import numpy as np
import pytest

from arti3d.cli.main import main
from arti3d.datasets.realvideo import RealVideoFrame
from arti3d.demo import DEMO_SEED, demo_clip_criterion, describe_clip
from arti3d.demo.checks import (
    AXIS_DIRECTION_MAX_DEG,
    AXIS_POSITION_MAX_M,
    COVERAGE_MIN,
    real_checks,
    synthetic_checks,
)
from arti3d.demo.footage import ANNOTATION_NAME, CLIP_NAME, MEDIA_DIR, NUM_FRAMES, real_clip_annotation
from arti3d.demo.synthetic import demo_synth_config
from arti3d.eval.metrics3d import ANGLE_THRESHOLDS_DEG, DISTANCE_THRESHOLDS_M, ArticulationErrors
from arti3d.eval.realvideo import RealVideoClip, read_realvideo_clips
from arti3d.results import VideoResult
from arti3d.synth import generate_clip
from tests.badinput.conftest import NoDetections, model_path  # noqa: F401 - a fixture
from tests.export.scenes import door_scene


def _with_values(result: VideoResult, values: list[float], moving: tuple[int, int] | None) -> VideoResult:
    art = result.articulations[0]
    return replace(result, articulations=(replace(art, angle_deg=tuple(values), moving_frames=moving),))


def test_describe_clip_says_what_the_ground_truth_shows() -> None:
    r = door_scene().result  # opens 0 -> 55 deg
    n = len(r.articulations[0].frames)
    assert "opens from 0.0 to 55.0 deg of opening" in describe_clip(r)
    oven = replace(r, config={**r.config, "category": "oven"}) if isinstance(r.config, dict) else r
    assert ": an oven (rotation" in describe_clip(oven)
    assert "vertical hinge" in describe_clip(r)
    assert f"focal length {r.camera.fx:.0f} px" in describe_clip(r)
    closing = _with_values(r, list(np.linspace(40.0, 18.0, n)), (0, n - 1))
    assert "closes from 40.0 to 18.0 deg of opening" in describe_clip(closing)
    both = _with_values(r, list(np.r_[np.linspace(0, 50, n // 2), np.linspace(50, 10, n - n // 2)]), (0, n - 1))
    assert "opens and closes from 0.0 to 50.0 and back to 10.0 deg" in describe_clip(both)


def test_demo_clip_criterion_reads_the_ground_truth() -> None:
    r = door_scene().result
    n = len(r.articulations[0].frames)
    assert demo_clip_criterion(r)[0]
    small = _with_values(r, list(np.linspace(0, 20, n)), (0, n - 1))
    assert demo_clip_criterion(small) == (False, "moves 20 deg (at least 30 deg wanted)")
    short = _with_values(r, list(np.r_[np.zeros(n - 3), [10.0, 30.0, 45.0]]), (n - 3, n - 1))
    assert "during 3 of" in demo_clip_criterion(short)[1]
    back = _with_values(r, list(np.r_[np.linspace(0, 50, n // 2), np.linspace(50, 0, n - n // 2)]), (0, n - 1))
    assert demo_clip_criterion(back) == (False, "opens and closes again (one stroke wanted)")


def test_the_demo_seed_is_the_first_that_meets_the_criterion(tmp_path: Path) -> None:
    # the criterion sees only the ground truth: the seed is not chosen by any model's result
    for seed in range(DEMO_SEED + 1):
        summary = generate_clip(replace(demo_synth_config(), write_video=False), seed=seed, outdir=tmp_path / str(seed))
        ok, reason = demo_clip_criterion(VideoResult.load(summary.path / "gt.json"))
        assert ok == (seed == DEMO_SEED), (seed, reason)
        if seed == 0:  # a laptop lid seen from behind, closing 44 deg mostly in depth: its pixels move 2.0 %
            assert reason.startswith("its pixels move 2.0 % of the image"), reason


def test_tolerances_are_the_evaluation_thresholds() -> None:
    assert AXIS_DIRECTION_MAX_DEG == max(ANGLE_THRESHOLDS_DEG) and AXIS_POSITION_MAX_M == max(DISTANCE_THRESHOLDS_M)
    assert COVERAGE_MIN == 0.5


def _errors(**kw: object) -> ArticulationErrors:
    base = dict(clip="c", gt_track_id=0, kind="rotation", pred_track_id=0, pred_kind="rotation",
                axis_direction_deg=2.0, axis_position_m=0.04, angle_rmse_deg=3.0, displacement_rmse_m=None,
                moving_iou=0.8)
    return ArticulationErrors(**(base | kw))  # type: ignore[arg-type]


def test_synthetic_checks_pass_and_fail() -> None:
    art = door_scene().result.articulations[0]
    good = synthetic_checks(_errors(), art, art, 0)
    assert all(c.passed for c in good) and [c.measure for c in good][:3] == [
        "type", "axis direction error", "hinge position error"]
    # the case: a small angle RMSE over a third of the frames, the hinge on the free edge
    k = len(art.frames) // 3
    part = replace(art, frames=art.frames[:k], angle_deg=art.angle_deg[:k], interpolated=art.interpolated[:k],
                   inliers=art.inliers[:k], iou=art.iou[:k], axis_lines_px=art.axis_lines_px[:k])
    bad = {c.measure: c for c in synthetic_checks(_errors(axis_position_m=1.04, moving_iou=0.23), art, part, 0)}
    assert not bad["hinge position error"].passed and bad["hinge position error"].value == "1.040 m"
    assert not bad["frames covered (share of the true ones)"].passed and not bad["moving window IoU"].passed
    assert bad["angle RMSE (common frames)"].passed
    missed = synthetic_checks(_errors(pred_track_id=None, pred_kind=None, axis_direction_deg=None,
                                      axis_position_m=None, angle_rmse_deg=None, moving_iou=None), art, None, 1)
    assert [c.passed for c in missed] == [False] * 7 and missed[0].value == "missed"


def _clip_matching(result: VideoResult, shift_px: float = 0.0) -> RealVideoClip:
    art = result.articulations[0]
    position = {f: i for i, f in enumerate(result.video.frame_indices)}
    track = result.tracks[0]
    frames = []
    for f, j in zip(track.frames, track.detection_indices, strict=True):
        box = tuple(v + shift_px for v in result.detections[position[f]][j].box_xyxy_px)
        frames.append(RealVideoFrame(index=f, positive=True, box_xyxy_px=box,  # type: ignore[arg-type]
                                     axis_px=art.axis_lines_px[art.frames.index(f)]))
    return RealVideoClip(name="door", video_path=Path("door.mp4"), width=result.video.width,
                         height=result.video.height, kind="rotation", motion_window=art.moving_frames,  # type: ignore[arg-type]
                         keyframe_window=art.moving_frames, unannotated_motion=(), confidence="high",  # type: ignore[arg-type]
                         frames=tuple(frames), dropped_frames=())


def test_real_checks_pass_and_fail() -> None:
    result = door_scene().result
    assert all(c.passed for c in real_checks(_clip_matching(result), result))
    shifted = {c.measure: c for c in real_checks(_clip_matching(result, shift_px=60.0), result)}
    assert not shifted["box IoU >= 0.5 on annotated frames"].passed
    empty = replace(result, articulations=(), tracks=())
    checks = real_checks(_clip_matching(result), empty)
    assert [c.passed for c in checks] == [False] * 4 and checks[0].value == "missed"


def test_real_checks_score_the_models_part_box_where_there_is_one() -> None:
    result = door_scene().result
    art = result.articulations[0]
    clip = _clip_matching(result, shift_px=60.0)
    boxes = {f.index: f.box_xyxy_px for f in clip.frames}
    moved = replace(art, part_boxes_px=tuple(boxes.get(f) for f in art.frames))
    with_boxes = replace(result, articulations=(moved,))
    assert {c.measure: c for c in real_checks(clip, with_boxes)}["box IoU >= 0.5 on annotated frames"].passed
    unshifted = {c.measure: c for c in real_checks(_clip_matching(result), with_boxes)}
    assert not unshifted["box IoU >= 0.5 on annotated frames"].passed


def test_shipped_real_clip_and_annotation() -> None:
    clip_path, notes = MEDIA_DIR / CLIP_NAME, MEDIA_DIR / "ATTRIBUTION.md"
    assert clip_path.stat().st_size <= 3 * 2**20
    assert "CC BY 4.0" in notes.read_text() and "Martín-Martín" in notes.read_text()
    with av.open(str(clip_path)) as c:
        assert sum(1 for _ in c.decode(video=0)) == NUM_FRAMES
    (clip,) = read_realvideo_clips(MEDIA_DIR / ANNOTATION_NAME)
    assert clip.kind == "rotation" and len([f for f in clip.frames if f.positive]) == 9


def test_shipped_annotation_is_derived_from_the_dev_set(shared_data: Path) -> None:
    clips = {c.name: c for c in read_realvideo_clips(shared_data / "realvideo_dev.json")}
    expected = real_clip_annotation(clips["rbo_laptop01"])
    assert json.loads((MEDIA_DIR / ANNOTATION_NAME).read_text()) == json.loads(json.dumps(expected))


def test_cli_demo_prints_both_verdicts(tmp_path: Path, model_path: Path,  # noqa: F811
                                       capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    import arti3d.pipeline

    monkeypatch.setattr(arti3d.pipeline, "load_detector",  # fast
                        lambda model, device="cpu", precision="auto": NoDetections())
    out = tmp_path / "demo_out"
    code = main(["demo", "-o", str(out), "--frames", "3", "--model", str(model_path), "--no-progress"])
    text = capsys.readouterr().out
    assert code == 0
    assert text.count("verdict: FAIL") == 2 and "== generated clip (seed" in text and "== real clip ==" in text
    assert json.loads((out / "result.json").read_text())["video"]["source"] == str(out / "input" / "clip.mp4")
    # the generated clip is analysed with its own camera, which its description names
    gt_camera = VideoResult.load(out / "input" / "gt.json").camera
    assert VideoResult.load(out / "result.json").camera == gt_camera
    assert f"focal length {gt_camera.fx:.0f} px" in text
    kept = out / "real" / "input" / CLIP_NAME  # the real clip's result names the copy it keeps, with its credit
    assert VideoResult.load(out / "real" / "result.json").video.source == str(kept) and kept.is_file()
    assert (kept.parent / "ATTRIBUTION.md").is_file() and (kept.parent / ANNOTATION_NAME).is_file()
    assert main(["demo", "-o", str(out), "--frames", "3", "--model", str(model_path), "--no-progress",
                 "--only", "synthetic", "--check"]) == 1  # --check: a failed verdict is exit status 1
    assert (out / "real" / "result.json").is_file()  # the real clip's folder is arti3d's own: kept
