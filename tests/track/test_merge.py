"""Fragment merging and kind-agnostic tracks (issue 12, item 5): one track per part, never two parts in one.

Synthetic detection sequences: one per analysed frame, frame_index = position. Boxes are 100 x 100 px unless
said otherwise, so a horizontal shift s gives IoU (100 - s) / (100 + s).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from arti3d.errors import InputError
from arti3d.geometry.boxes import box_iou
from arti3d.results import FrameDetection, Track
from arti3d.track import OFFICIAL, PRESETS, TrackerConfig, build_tracks, majority_kind, merge_tracks

Video = list[list[FrameDetection]]


def _det(frame: int, x: float, kind: str = "rotation", score: float = 0.9, y: float = 50.0,
         w: float = 100.0) -> FrameDetection:
    return FrameDetection(frame_index=frame, box_xyxy_px=(x, y, x + w, y + 100.0), score=score,
                          kind=kind)  # type: ignore[arg-type]


def _empty(n: int) -> Video:
    return [[] for _ in range(n)]


def _put(video: Video, frames: range, x: float, kind: str = "rotation", score: float = 0.9, y: float = 50.0,
         step_px: float = 0.0) -> None:
    for k, f in enumerate(frames):
        video[f].append(_det(f, x + step_px * k, kind, score, y))


def _boxes(track: Track, video: Video) -> np.ndarray:
    return np.array([video[f][j].box_xyxy_px for f, j in zip(track.frames, track.detection_indices, strict=True)])


def test_fragments_split_by_a_dropout_are_merged() -> None:
    video = _empty(50)
    _put(video, range(0, 15), 100, step_px=2)  # the part moves 2 px per frame and is missed for 15 frames
    _put(video, range(30, 50), 160, step_px=2)
    (track,) = build_tracks(video)
    assert track.frames == (*range(0, 15), *range(30, 50))
    assert track.detection_indices == (0,) * 35
    assert len(build_tracks(video, TrackerConfig(merge_fragments=False))) == 2
    assert len(build_tracks(video, TrackerConfig(merge_max_gap=15))) == 2  # gap 30 - 14 = 16 analysed frames


@pytest.mark.parametrize(("second_start", "merged"), [(41, True), (42, False)])
def test_the_gap_limit_is_inclusive_in_analysed_frames(second_start: int, merged: bool) -> None:
    video = _empty(60)
    _put(video, range(0, 12), 100)
    _put(video, range(second_start, second_start + 12), 100)  # gap second_start - 11 vs merge_max_gap 30
    assert len(build_tracks(video)) == (1 if merged else 2)


@pytest.mark.parametrize(("shift_px", "merged"), [(40.0, True), (60.0, False)])
def test_a_box_jump_is_bridged_only_when_the_boxes_still_agree(shift_px: float, merged: bool) -> None:
    # IoU 60/140 = 0.43: above merge_iou_min (0.3) but not iou_min (0.5); IoU 40/160 = 0.25: a different place
    video = _empty(30)
    _put(video, range(0, 15), 100)
    _put(video, range(15, 30), 100 + shift_px)
    assert len(build_tracks(video, TrackerConfig(merge_fragments=False))) == 2
    tracks = build_tracks(video)
    assert [t.span for t in tracks] == ([(0, 29)] if merged else [(0, 14), (15, 29)])


def test_the_junction_uses_median_boxes_so_one_jumpy_box_does_not_block_it() -> None:
    video = _empty(30)
    _put(video, range(0, 15), 100)
    video[14] = [_det(14, 130)]  # the last box moved right (IoU 0.54: still associated)
    _put(video, range(20, 30), 70)  # the part comes back left of it: IoU 0.25 with that box, 0.54 with the median
    (track,) = build_tracks(video)
    assert track.span == (0, 29)
    assert len(build_tracks(video, TrackerConfig(merge_box_frames=1))) == 2  # last box only: not merged


def test_kind_flips_stay_one_track_whose_kind_is_the_score_weighted_majority() -> None:
    video = _empty(32)
    _put(video, range(0, 12), 100, "rotation", 0.9)
    _put(video, range(12, 20), 100, "translation", 0.5)
    _put(video, range(20, 32), 100, "rotation", 0.9)
    (track,) = build_tracks(video)
    assert track.frames == tuple(range(32)) and track.kind == "rotation"
    # kinds apart: the translation stretch (8 frames) is too short; the two rotation fragments are merged
    (rot,) = build_tracks(video, TrackerConfig(separate_kinds=True))
    assert rot.kind == "rotation" and rot.frames == (*range(0, 12), *range(20, 32))
    assert len(build_tracks(video, TrackerConfig(separate_kinds=True, merge_fragments=False))) == 2


def test_the_kind_is_weighted_by_score_not_counted() -> None:
    video = _empty(20)
    for f in range(20):
        video[f].append(_det(f, 100, "rotation", 0.3) if f % 5 else _det(f, 100, "translation", 0.9))
    (track,) = build_tracks(video)
    # 16 rotation detections (sum 4.8) against 4 translation ones (sum 3.6): rotation; then 0.2 each: translation
    assert track.kind == "rotation"
    lower = [[dataclasses.replace(d, score=0.2) if d.kind == "rotation" else d for d in frame] for frame in video]
    assert build_tracks(lower)[0].kind == "translation"


def test_majority_kind_values_and_errors() -> None:
    assert majority_kind(["translation"], [0.1]) == "translation"
    assert majority_kind(["rotation", "translation"], [0.5, 0.5]) == "rotation"  # a tie goes to rotation
    assert majority_kind(["rotation", "translation", "translation"], [0.5, 0.3, 0.3]) == "translation"
    with pytest.raises(ValueError, match="majority_kind: expected as many scores as kinds"):
        majority_kind(["rotation"], [0.5, 0.5])
    with pytest.raises(ValueError, match="at least one"):
        majority_kind([], [])


def test_concurrent_duplicates_keep_the_higher_scoring_detection_per_frame() -> None:
    # the detector reports the part twice in every frame: a rotation and a translation box (IoU 97/103 = 0.94)
    video = [[_det(f, 100, "rotation", 0.6 if f % 2 == 0 else 0.4), _det(f, 103, "translation", 0.5)]
             for f in range(20)]
    (track,) = build_tracks(video)
    assert track.frames == tuple(range(20))
    assert track.detection_indices == tuple(0 if f % 2 == 0 else 1 for f in range(20))
    assert track.kind == "rotation"  # 10 x 0.6 = 6.0 against 10 x 0.5 = 5.0
    assert len(build_tracks(video, TrackerConfig(merge_fragments=False))) == 2
    assert sorted(t.kind for t in build_tracks(video, TrackerConfig(separate_kinds=True))) == ["rotation",
                                                                                                "translation"]


def test_overlapping_parts_are_not_duplicates() -> None:
    # two parts with box IoU 70/130 = 0.54 in every frame: below duplicate_iou_min (0.7)
    video = [[_det(f, 100), _det(f, 130, "translation")] for f in range(20)]
    tracks = build_tracks(video)
    assert sorted(t.detection_indices for t in tracks) == [(0,) * 20, (1,) * 20]


def test_fragments_that_overlap_by_a_few_frames_are_merged() -> None:
    video = _empty(31)
    _put(video, range(0, 16), 100, score=0.6)
    _put(video, range(13, 31), 140, score=0.8)  # IoU 0.43 with the first: a new track starts at frame 13
    assert len(build_tracks(video, TrackerConfig(merge_fragments=False))) == 2
    (track,) = build_tracks(video)
    assert track.frames == tuple(range(31))
    assert track.detection_indices == (0,) * 13 + (1,) * 3 + (0,) * 15  # frames 13-15: the 0.8 detections
    assert len(build_tracks(video, TrackerConfig(merge_max_overlap=2))) == 2  # 3 common frames, IoU < 0.7


def test_a_chain_of_fragments_becomes_one_track() -> None:
    video = _empty(60)
    _put(video, range(0, 10), 100, "rotation")
    _put(video, range(20, 30), 135, "translation")  # jumped (IoU 0.48) and flipped kind
    _put(video, range(42, 60), 160, "rotation")  # jumped again (IoU 0.60 with the previous, 0.25 with the first)
    (track,) = build_tracks(video)
    assert track.frames == (*range(0, 10), *range(20, 30), *range(42, 60))
    assert track.kind == "rotation"


def test_two_parts_side_by_side_are_never_merged() -> None:
    # two doors 20 px apart, both with dropouts, box jitter and kind flips
    video = _empty(60)
    for x, flip_at, missing in ((100, 25, range(30, 40)), (220, 35, range(10, 18))):
        for f in range(60):
            if f not in missing:
                kind = "rotation" if f < flip_at else "translation"
                video[f].append(_det(f, x + (3 if f % 3 == 0 else 0), kind, 0.5 + 0.01 * (f % 7)))
    tracks = build_tracks(video)
    assert len(tracks) == 2
    for t in tracks:
        lefts = _boxes(t, video)[:, 0]
        assert np.ptp(lefts) <= 3  # every detection of a track is of one door
    assert sum(len(t.frames) for t in tracks) == sum(len(f) for f in video)


def test_a_part_that_leaves_is_not_merged_with_one_appearing_elsewhere() -> None:
    video = _empty(45)
    _put(video, range(0, 20), 100)
    _put(video, range(25, 45), 400)  # another part, at another place, 5 analysed frames later
    assert [t.span for t in build_tracks(video)] == [(0, 19), (25, 44)]
    near = _empty(45)
    _put(near, range(0, 20), 100)
    _put(near, range(25, 45), 100, y=120)  # below it, boxes overlapping a little (IoU 30/170 = 0.18)
    assert [t.span for t in build_tracks(near)] == [(0, 19), (25, 44)]


def test_short_fragments_count_after_merging() -> None:
    video = _empty(40)
    for start in (0, 12, 24):  # three 6-frame fragments, each shorter than min_track_frames (10)
        _put(video, range(start, start + 6), 100)
    assert build_tracks(video, TrackerConfig(merge_fragments=False)) == []
    (track,) = build_tracks(video)
    assert len(track.frames) == 18 and track.track_id == 0


def test_merge_tracks_on_tracks_and_its_errors() -> None:
    video = _empty(30)
    _put(video, range(0, 10), 100)
    _put(video, range(20, 30), 100, "translation", 0.5)
    tracks = [Track(track_id=7, kind="rotation", frames=tuple(range(10)), detection_indices=(0,) * 10),
              Track(track_id=3, kind="translation", frames=tuple(range(20, 30)), detection_indices=(0,) * 10)]
    (merged,) = merge_tracks(tracks, video)
    assert merged.track_id == 0 and merged.kind == "rotation" and len(merged.frames) == 20
    assert len(merge_tracks(tracks, video, TrackerConfig(separate_kinds=True))) == 2
    bad = [Track(track_id=1, kind="rotation", frames=(10, 11), detection_indices=(0, 0))]
    with pytest.raises(InputError, match="track 1: frame 10 has no detections"):
        merge_tracks(bad, video)
    past = [Track(track_id=2, kind="rotation", frames=(0, 1), detection_indices=(0, 1))]
    with pytest.raises(InputError, match="track 2: frame 1 has 1 detections. Got detection index 1"):
        merge_tracks(past, video)


def test_merged_tracks_hold_valid_detection_indices(rng: np.random.Generator) -> None:
    # noisy scenes: every track indexes a real detection, no detection is used twice, frames increase
    for _ in range(20):
        video = _random_video(rng)
        used: set[tuple[int, int]] = set()
        for t in build_tracks(video, TrackerConfig(min_track_frames=1)):
            for f, j in zip(t.frames, t.detection_indices, strict=True):
                assert video[f][j].frame_index == f
                assert (f, j) not in used
                used.add((f, j))


# --- the official preset is the authors' tracker exactly (spec section 5.1) -----------------------------------


def _spec_tracks(video: Video) -> set[tuple[str, tuple[int, ...], tuple[int, ...]]]:
    """Spec 5.1 written as a plain loop: first match in creation order, per category, overwrite quirk."""
    tracks: dict[str, list[dict]] = {"rotation": [], "translation": []}
    for idx, frame in enumerate(video):
        for j, det in enumerate(frame):
            for t in tracks[det.kind]:
                if idx - t["latest_frame"] > 5:
                    continue
                if box_iou(det.box_xyxy_px, t["bbox"])[0, 0] > 0.5:
                    t["ids"][idx] = j
                    t["bbox"] = det.box_xyxy_px
                    t["latest_frame"] = idx
                    break
            else:
                tracks[det.kind].append({"bbox": det.box_xyxy_px, "ids": {idx: j}, "latest_frame": idx})
    return {(kind, tuple(sorted(t["ids"])), tuple(t["ids"][i] for i in sorted(t["ids"])))
            for kind, ts in tracks.items() for t in ts if len(t["ids"]) >= 10}


def _random_video(rng: np.random.Generator, n: int = 60) -> Video:
    """Three parts on random walks (3 px per frame), each missed 20 % of the time with random kinds, + clutter."""
    video = _empty(n)
    paths = rng.uniform(0, 500, size=(1, 3, 2)) + rng.normal(0, 3, size=(n, 3, 2)).cumsum(axis=0)
    for f in range(n):
        for x, y in paths[f]:
            if rng.random() < 0.8:
                video[f].append(_det(f, float(x), "rotation" if rng.random() < 0.6 else "translation",
                                     float(rng.uniform(0.3, 1.0)), float(y)))
        if rng.random() < 0.3:
            video[f].append(_det(f, float(rng.uniform(0, 500)), "rotation", float(rng.uniform(0.3, 1.0)),
                                 float(rng.uniform(0, 500))))
    return video


def test_official_preset_is_spec_5_1(rng: np.random.Generator) -> None:
    assert OFFICIAL is PRESETS["official"] and PRESETS["default"] == TrackerConfig()
    assert (OFFICIAL.iou_min, OFFICIAL.max_frame_step, OFFICIAL.min_track_frames) == (0.5, 5, 10)
    assert OFFICIAL.matching == "official" and OFFICIAL.separate_kinds and not OFFICIAL.merge_fragments
    for _ in range(30):
        video = _random_video(rng)
        ours = {(t.kind, t.frames, t.detection_indices) for t in build_tracks(video, OFFICIAL)}
        assert ours == _spec_tracks(video)
