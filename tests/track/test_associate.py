"""Tracking (spec 5.1): IoU chaining, gap bridging, minimum length, matching rules, errors.

These test the association alone (``merge_fragments=False`` where merging would change the answer);
fragment merging is tested in test_merge.py.
"""

from __future__ import annotations

import pytest

from arti3d.errors import InputError
from arti3d.results import FrameDetection
from arti3d.track import PRESETS, TrackerConfig, build_tracks, detection_frame_indices


def _det(frame: int, x: float, kind: str = "rotation", w: float = 100.0) -> FrameDetection:
    return FrameDetection(frame_index=frame, box_xyxy_px=(x, 50.0, x + w, 150.0), score=0.9, kind=kind)  # type: ignore[arg-type]


def _video(n: int, step_px: float = 2.0, missing: set[int] | None = None) -> list[list[FrameDetection]]:
    return [[] if missing and f in missing else [_det(f, 100 + step_px * f)] for f in range(n)]


def test_one_moving_box_makes_one_track() -> None:
    tracks = build_tracks(_video(20))
    assert len(tracks) == 1
    assert tracks[0].frames == tuple(range(20))
    assert tracks[0].detection_indices == (0,) * 20
    assert tracks[0].kind == "rotation"


def test_gaps_up_to_the_step_are_bridged() -> None:
    # missing 1..4 -> step 5 from frame 0 to 5: bridged (spec: idx - latest > 5 closes the track)
    tracks = build_tracks(_video(20, missing={1, 2, 3, 4}))
    assert len(tracks) == 1 and tracks[0].frames[:2] == (0, 5)


def test_a_longer_gap_splits_the_track() -> None:
    video = _video(30, missing={10, 11, 12, 13, 14})
    tracks = build_tracks(video, TrackerConfig(min_track_frames=5, merge_fragments=False))
    assert [t.frames[0] for t in tracks] == [0, 15]
    assert tracks[0].frames[-1] == 9
    # the default merges the two fragments again (gap 6 <= merge_max_gap, same place)
    assert [t.span for t in build_tracks(video, TrackerConfig(min_track_frames=5))] == [(0, 29)]


def test_short_tracks_are_dropped() -> None:
    assert build_tracks(_video(9)) == []
    assert len(build_tracks(_video(9), TrackerConfig(min_track_frames=9))) == 1


def test_iou_threshold_is_strict() -> None:
    # boxes of width 120 shifted by 40 px: intersection 80 x 100, union 160 x 100 -> IoU exactly 0.5, not joined
    video = [[_det(f, 100 + f * 40.0, w=120.0)] for f in range(12)]
    assert build_tracks(video, TrackerConfig(min_track_frames=2, merge_fragments=False)) == []
    assert len(build_tracks(video, TrackerConfig(min_track_frames=2, merge_fragments=False, iou_min=0.49))) == 1


def test_kinds_are_tracked_separately() -> None:
    video = [[_det(f, 100, "rotation"), _det(f, 100, "translation")] for f in range(12)]
    tracks = build_tracks(video, TrackerConfig(separate_kinds=True))
    assert sorted(t.kind for t in tracks) == ["rotation", "translation"]
    assert {t.detection_indices for t in tracks} == {(0,) * 12, (1,) * 12}
    mixed = build_tracks(video, TrackerConfig(separate_kinds=False, merge_fragments=False))
    assert len(mixed) == 2  # one detection per track and frame even when kinds mix


def test_best_matching_keeps_overlapping_parts_apart_official_merges_them() -> None:
    # two overlapping parts (box IoU 70/130 = 0.54) visible in every frame
    video = [[_det(f, 100), _det(f, 130)] for f in range(12)]
    best = build_tracks(video)
    assert sorted(t.detection_indices for t in best) == [(0,) * 12, (1,) * 12]
    # official first-match (spec 5.1 quirk): the second detection of a frame joins the track the first one
    # just updated and overwrites it, so a single track of second detections remains
    official = build_tracks(video, PRESETS["official"])
    assert [t.detection_indices for t in official] == [(1,) * 12]


def test_frame_indices_must_increase() -> None:
    video = [[_det(3, 100)], [_det(2, 100)]]
    with pytest.raises(InputError, match=r"detections\[1\]: frame_index 2 does not increase"):
        build_tracks(video)
    assert detection_frame_indices([[], [_det(4, 0)], []]) == [None, 4, None]


@pytest.mark.parametrize(("field", "value"), [("iou_min", 1.0), ("max_frame_step", 0), ("min_track_frames", 0),
                                              ("matching", "nearest"), ("merge_max_gap", 0),
                                              ("merge_max_overlap", -1), ("merge_iou_min", 1.0),
                                              ("merge_box_frames", 0), ("duplicate_iou_min", -0.1)])
def test_config_rejects_bad_values(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"TrackerConfig.{field}"):
        TrackerConfig(**{field: value})  # type: ignore[arg-type]
