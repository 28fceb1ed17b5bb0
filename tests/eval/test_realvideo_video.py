"""Video-level scores of a result against a realvideo annotation (``arti3d.eval.realvideo_video``): hand-made
results and annotations with hand-computed answers, and the shared dev set's counts."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest

from arti3d.datasets.realvideo import RealVideoClip, parse_realvideo_clips, read_realvideo_clips
from arti3d.eval.realvideo_video import (
    VideoScoreConfig,
    interval_iou,
    line_direction_error_deg,
    rotation_axis_ea,
    score_video,
    summarize_video_scores,
)
from arti3d.geometry.axis3d import Axis3D
from arti3d.results import Articulation, MotionType, Track
from tests.eval.factories import articulation, det, video

Segment = tuple[float, float, float, float]

HINGE = [100.0, 60.0, 104.0, 400.0]  # a nearly vertical hinge line (x1, y1, x2, y2), 640x480 pixels
HINGE_SEG: Segment = (100.0, 60.0, 104.0, 400.0)
FAR: Segment = (500.0, 0.0, 500.0, 479.0)  # a vertical line 398 px away from it


def _clip(kind: MotionType, axis: list[float], *, width: int = 640, height: int = 480) -> RealVideoClip:
    """Motion in frames 10-30, positives at 12, 20, 28, negatives at 2, 40 and 50 (50 is inside the
    unannotated motion 45-55, so the reader drops it)."""
    def pos(i: int) -> dict[str, Any]:
        return {"index": i, "positive": True, "box": [90, 50, 300, 410], "axis": axis}

    doc = {"version": 1, "coords": "original pixels", "videos": [{
        "file": "video/clip.mp4", "width": width, "height": height, "type": kind, "motion_window": [10, 30],
        "keyframe_window": [10, 30], "unannotated_motion": [[45, 55]],
        "frames": [{"index": 2, "positive": False}, pos(12), pos(20), pos(28), {"index": 40, "positive": False},
                   {"index": 50, "positive": False}]}]}
    return parse_realvideo_clips(doc, Path("/data/realvideo_dev.json"))[0]


def _art(kind: MotionType, frames: range, moving: tuple[int, int] | None, lines: dict[int, Segment],
         *, confidence: float, track_id: int = 0) -> Articulation:
    art = articulation(kind, Axis3D.from_point_direction((0, 0, 2.0), (0, 1.0, 0)), list(frames),
                       [0.0] * len(frames), track_id=track_id, moving=moving, confidence=confidence)
    return dataclasses.replace(art, axis_lines_px=tuple(lines.get(f) for f in frames))


def _result(*arts: Articulation, frames: int = 60, width: int = 640, height: int = 480):
    return video("/videos/clip.mp4", [[] for _ in range(frames)], width=width, height=height, articulations=arts)


def test_scores_type_window_axis_and_negatives_by_hand() -> None:
    clip = _clip("rotation", HINGE)
    door = _art("rotation", range(10, 36), (12, 30), {12: HINGE_SEG, 20: HINGE_SEG, 28: FAR}, confidence=0.6)
    other = _art("translation", range(36, 44), (38, 42), {}, confidence=0.9, track_id=1)
    s = score_video(clip, _result(door, other))
    assert (s.top_kind, s.type_ok, s.articulations) == ("translation", False, 2)
    assert s.window_iou == pytest.approx(19 / 21)  # [12, 30] vs [10, 30], inclusive
    assert s.window_ok and s.scored_track_id == 0 and s.scored_moving_frames == (12, 30)
    assert [f.hit for f in s.axis_frames] == [True, True, False]
    assert s.axis_frames[0].ea == pytest.approx(1.0)
    assert s.axis_hits == 2
    assert s.negative_frames == (2, 40) and s.negatives_covered == (40,)  # 50 lies in the unannotated motion


def test_the_scored_articulation_is_the_best_window_of_the_right_type() -> None:
    clip = _clip("rotation", HINGE)
    early = _art("rotation", range(0, 40), (0, 5), {f: HINGE_SEG for f in range(40)}, confidence=0.95)
    right = _art("rotation", range(0, 40), (10, 30), {}, confidence=0.5, track_id=3)
    s = score_video(clip, _result(early, right))
    assert s.type_ok and s.window_iou == 1.0 and s.scored_track_id == 3
    assert s.axis_hits == 0  # its axis has no line at the annotated frames: misses


def test_no_articulation_misses_everything() -> None:
    s = score_video(_clip("translation", [200, 230, 320, 300]), _result())
    assert (s.top_kind, s.type_ok, s.window_iou, s.window_ok, s.scored_track_id) == (None, False, 0.0, False, None)
    assert [f.hit for f in s.axis_frames] == [False] * 3 and all(f.direction_error_deg is None for f in s.axis_frames)
    assert s.negatives_covered == ()


def _line_at(deg: float, reverse: bool = False) -> Segment:
    dx, dy = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    x2, y2 = 300.0 + 100 * dx, 300.0 + 100 * dy
    return (x2, y2, 300.0, 300.0) if reverse else (300.0, 300.0, x2, y2)


@pytest.mark.parametrize(("off_deg", "reverse", "hit"), [(0.0, True, True), (15.0, False, True),
                                                          (-19.5, True, True), (25.0, False, False)])
def test_translation_direction_is_sign_free_within_20_deg(off_deg: float, reverse: bool, hit: bool) -> None:
    clip = _clip("translation", [200.0, 230.0, *_line_at(30.0)[2:]])  # from the box centre, 30 deg below +u
    clip = dataclasses.replace(clip, frames=tuple(
        dataclasses.replace(f, axis_px=_line_at(30.0)) if f.positive else f for f in clip.frames))
    drawer = _art("translation", range(10, 31), (10, 30), {f: _line_at(30.0 + off_deg, reverse) for f in (12, 20)},
                  confidence=0.8)
    s = score_video(clip, _result(drawer))
    assert [f.hit for f in s.axis_frames] == [hit, hit, False]  # frame 28 has no line
    assert s.axis_frames[0].direction_error_deg == pytest.approx(abs(off_deg), abs=1e-9)


def test_rotation_ea_is_scored_at_640x480_by_hand() -> None:
    # vertical lines 64 px apart at 640x480: S_A = 1, S_E = (1 - 64 / 640)^2 = 0.81; in a 1280x720 video the
    # same lines are 128 px apart and map onto the same 640x480 lines
    assert rotation_axis_ea((164, 0, 164, 479), (640, 480), (100, 10, 100, 300), (640, 480)) == pytest.approx(0.81)
    assert rotation_axis_ea((328, 0, 328, 719), (1280, 720), (200, 5, 200, 600), (1280, 720)) == pytest.approx(0.81)
    clip = _clip("rotation", [200.0, 5.0, 200.0, 600.0], width=1280, height=720)
    door = _art("rotation", range(10, 31), (10, 30), {f: (328.0, 0.0, 328.0, 719.0) for f in (12, 20, 28)},
                confidence=0.8)
    s = score_video(clip, _result(door, width=1280, height=720))
    assert [f.ea for f in s.axis_frames] == pytest.approx([0.81] * 3)
    assert s.axis_hits == 3
    assert score_video(clip, _result(door, width=1280, height=720), VideoScoreConfig(ea_min=0.9)).axis_hits == 0


def test_stride_uses_the_nearest_covered_frame() -> None:
    clip = _clip("rotation", HINGE)
    door = _art("rotation", range(10, 31, 3), (10, 28), {f: HINGE_SEG for f in range(10, 31, 3)}, confidence=0.8)
    result = video("/videos/clip.mp4", [[] for _ in range(0, 60, 3)], list(range(0, 60, 3)), articulations=(door,))
    s = score_video(clip, result)  # tolerance 3 // 2 = 1 frame: 12 -> 13, 20 -> 19, 28 -> 28
    assert s.axis_hits == 3


def test_part_boxes_are_scored_beside_the_track_detection_boxes_by_hand() -> None:
    # annotated box (90, 50, 300, 410) at 12, 20, 28. The model's box equals it at 12 and 20 and is
    # (90, 50, 195, 410) at 28 (IoU 0.5, a hit); the track's detection exists at 12 (the same box) and 20
    # (shifted 105 px right: IoU 105 * 360 / (2 * 210 * 360 - 105 * 360) = 1/3), none at 28.
    clip = _clip("rotation", HINGE)
    frames = range(10, 31)
    full, half = (90.0, 50.0, 300.0, 410.0), (90.0, 50.0, 195.0, 410.0)
    door = dataclasses.replace(_art("rotation", frames, (10, 30), {}, confidence=0.8),
                               part_boxes_px=tuple(half if f == 28 else full for f in frames))
    dets: list[list[Any]] = [[] for _ in range(60)]
    dets[12] = [det(12, full)]
    dets[20] = [det(20, (195.0, 50.0, 405.0, 410.0))]
    track = Track(track_id=0, kind="rotation", frames=(12, 20), detection_indices=(0, 0))
    s = score_video(clip, video("/videos/clip.mp4", dets, tracks=(track,), articulations=(door,)))
    assert [f.iou for f in s.box_frames] == pytest.approx([1.0, 1.0, 0.5])
    assert [f.detection_iou for f in s.box_frames] == pytest.approx([1.0, 1 / 3, None])
    assert (s.box_hits, s.detection_box_hits) == (3, 1)
    assert summarize_video_scores([s])["boxes"] == {"hits": 3, "detection_hits": 1, "frames": 3}
    # an older result without part boxes: the model's box is a miss on every frame
    old = dataclasses.replace(door, part_boxes_px=None)
    s = score_video(clip, video("/videos/clip.mp4", dets, tracks=(track,), articulations=(old,)))
    assert [f.iou for f in s.box_frames] == [None] * 3 and s.box_hits == 0 and s.detection_box_hits == 1


def test_helpers_by_hand_and_bad_config() -> None:
    assert interval_iou((0, 9), (5, 14)) == pytest.approx(5 / 15)
    assert interval_iou((0, 4), (5, 9)) == 0.0 and interval_iou((0, 4), None) == 0.0
    assert line_direction_error_deg((0, 0, 10, 10), (0, 0, -10, 10)) == pytest.approx(90.0)
    with pytest.raises(ValueError, match="ea_min must be in"):
        VideoScoreConfig(ea_min=1.5)
    with pytest.raises(ValueError, match="direction_max_deg"):
        VideoScoreConfig(direction_max_deg=-1.0)


def test_summary_adds_up_per_type() -> None:
    rot = score_video(_clip("rotation", HINGE), _result(_art("rotation", range(10, 31), (10, 30),
                                                             {12: HINGE_SEG}, confidence=0.9)))
    tra = score_video(_clip("translation", [200, 230, 320, 300]), _result())
    summary = summarize_video_scores([rot, tra])
    assert summary["type_ok"] == 1 and summary["window_ok"] == 1
    assert summary["window_iou_mean"] == pytest.approx(0.5)
    assert summary["axis"]["rotation"] == {"videos": 1, "hits": 1, "frames": 3, "fraction": pytest.approx(1 / 3)}
    assert summary["axis"]["translation"]["hits"] == 0 and summary["axis"]["translation"]["frames"] == 3
    assert summary["negatives"] == 4 and summary["negatives_covered"] == 0


def test_shared_dev_set_empty_results_score_every_frame_as_missed(shared_data: Path) -> None:
    clips = read_realvideo_clips(shared_data / "realvideo_dev.json")
    scores = [score_video(c, video(str(c.video_path), [[]], width=c.width, height=c.height)) for c in clips]
    summary = summarize_video_scores(scores)
    assert summary["videos"] == 8 and summary["type_ok"] == 0 and summary["window_ok"] == 0
    axis = summary["axis"]
    assert axis["rotation"]["frames"] + axis["translation"]["frames"] == 72
    assert axis["rotation"]["hits"] == axis["translation"]["hits"] == 0
    assert summary["negatives"] == 24 and summary["negatives_covered"] == 0
