"""Charades selection on a small CSV written here: the supplement's worked example, overlaps, mini-clips."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from arti3d.errors import InputError
from arti3d.io import open_video
from arti3d.mine.charades import (
    CHARADES_ARTICULATION_CLASSES,
    mine_charades,
    read_charades_csv,
    select_windows,
    split_windows,
)
from tests.io.media import numbered_frame, write_video

COLUMNS = ["id", "subject", "scene", "quality", "relevance", "verified", "script", "objects", "descriptions",
           "actions", "length"]


def _write_csv(path: Path, rows: list[tuple[str, str, float]]) -> Path:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for video_id, actions, length in rows:
            writer.writerow({"id": video_id, "subject": "S1", "scene": "Kitchen", "quality": 6, "relevance": 7,
                             "verified": "Yes", "script": "A person opens a door.", "objects": "door",
                             "descriptions": "", "actions": actions, "length": length})
    return path


def test_the_eight_classes() -> None:
    assert sorted(CHARADES_ARTICULATION_CLASSES) == ["c006", "c008", "c046", "c048", "c112", "c113", "c142", "c143"]
    assert CHARADES_ARTICULATION_CLASSES["c143"] == "Opening a refrigerator"


def test_supplement_example(tmp_path: Path) -> None:
    # Middles 6.45 and 15.3: windows 0-13.95 and 13.95-22.8 (the second may not overlap the first).
    path = _write_csv(tmp_path / "Charades_v1_test.csv", [
        ("AB12C", "c008 1.20 11.70;c113 12.30 18.30;c000 0.00 5.00", 30.0),
        ("ZZ99Z", "c015 1.0 4.0", 20.0),
        ("EMPTY", "", 12.0)])
    videos = read_charades_csv(path)
    assert [v.video_id for v in videos] == ["AB12C", "ZZ99Z", "EMPTY"]
    windows = select_windows(videos[0])
    assert [w.action.action_class for w in windows] == ["c008", "c113"]
    assert windows[0].start_s == 0.0 and windows[0].end_s == pytest.approx(13.95)
    assert windows[1].start_s == pytest.approx(13.95) and windows[1].end_s == pytest.approx(22.8)
    assert select_windows(videos[1]) == [] and select_windows(videos[2]) == []
    minis = split_windows(windows)
    assert [round(m.start_s, 2) for m in minis] == [0.0, 3.0, 6.0, 9.0, 13.95, 16.95]
    assert all(m.end_s - m.start_s == pytest.approx(3.0) for m in minis)


def test_windows_cut_by_the_video_and_fully_overlapped_ones_dropped(tmp_path: Path) -> None:
    path = _write_csv(tmp_path / "c.csv", [("V1", "c142 15.0 19.0;c143 16.0 18.0;c046 1.0 2.0", 20.0)])
    (video,) = read_charades_csv(path)
    windows = select_windows(video)
    # c046: middle 1.5 -> 0..9; c142 and c143 share the middle 17: 9.5..20, then nothing left for the third.
    assert [v for w in windows for v in (w.start_s, w.end_s)] == pytest.approx([0.0, 9.0, 9.5, 20.0])
    assert [m.start_s for m in split_windows(windows)] == pytest.approx([0.0, 3.0, 6.0, 9.5, 12.5, 15.5])


def test_bad_csv(tmp_path: Path) -> None:
    (tmp_path / "x.csv").write_text("id,actions\nA,c008 1 2\n")
    with pytest.raises(InputError, match=r"x\.csv: missing Charades columns \['length'\]"):
        read_charades_csv(tmp_path / "x.csv")
    _write_csv(tmp_path / "y.csv", [("A", "c008 1.0", 5.0)])
    with pytest.raises(InputError, match=r"y\.csv: line 2: bad action"):
        read_charades_csv(tmp_path / "y.csv")


def test_mine_charades_writes_mini_clips(tmp_path: Path) -> None:
    videos = tmp_path / "videos"
    videos.mkdir()
    write_video(videos / "KIT01.mp4", [numbered_frame(i, 96, 64) for i in range(8 * 24)], fps=24, codec="libx264")
    csv_path = _write_csv(tmp_path / "c.csv", [("KIT01", "c048 2.0 6.0", 8.0), ("GONE1", "c008 1.0 3.0", 10.0)])
    records = mine_charades(csv_path, [videos], tmp_path / "out")
    written = [r for r in records if r["decision"] == "written"]
    assert [r["start_s"] for r in written] == [0.0, 3.0]  # window 0..8 (the video's end): two whole clips
    assert all(r["reason"] == "video file not found" for r in records if r["video_id"] == "GONE1")
    clip = open_video(tmp_path / "out" / "clips" / written[1]["clip_id"] / "clip.mp4")
    assert clip.info.frame_count == 90 and clip.info.fps == pytest.approx(30.0)
    assert written[1]["clip_id"] == "KIT01_0_72"  # the frame at 3.0 s of a 24 fps video
