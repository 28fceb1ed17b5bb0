"""Mosaic annotations -> official cached_set JSON: exact coordinate round trips, tiles, splits, negatives."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.datasets.cached_set import cached_set_schema
from arti3d.errors import InputError
from arti3d.mine.annotations import (
    ImportConfig,
    assign_split,
    assign_tile,
    frame_axis_to_mosaic,
    frame_box_to_mosaic,
    import_annotations,
    mosaic_axis_to_frame,
    mosaic_box_to_frame,
    read_mosaic_annotations,
)
from arti3d.mine.manifest import Manifest
from tests.tolerances import GEOM_ATOL_PX

sizes = st.tuples(st.integers(16, 1920), st.integers(16, 1920))


@settings(max_examples=300, deadline=None)
@given(size=sizes, tile=st.integers(0, 8), a=st.floats(0, 1), b=st.floats(0, 1), c=st.floats(0, 1),
       d=st.floats(0, 1))
def test_box_round_trip(size: tuple[int, int], tile: int, a: float, b: float, c: float, d: float) -> None:
    width, height = size
    x1, x2 = sorted((a * width, c * width))
    y1, y2 = sorted((b * height, d * height))
    if x2 - x1 < 1 or y2 - y1 < 1:
        return
    mosaic = frame_box_to_mosaic([x1, y1, x2, y2], tile, width, height)
    assert all(0.0 <= v <= 1.0 for v in mosaic)
    assert assign_tile(mosaic) == tile
    back = mosaic_box_to_frame(mosaic, tile, width, height)
    assert back == pytest.approx([x1, y1, x2, y2], abs=GEOM_ATOL_PX)


@settings(max_examples=300, deadline=None)
@given(size=sizes, tile=st.integers(0, 8), pts=st.lists(st.integers(-2000, 4000), min_size=4, max_size=4))
def test_axis_round_trip_is_exact(size: tuple[int, int], tile: int, pts: list[int]) -> None:
    width, height = size
    if pts[:2] == pts[2:]:
        return
    mosaic = frame_axis_to_mosaic(pts, tile, width, height)
    assert mosaic_axis_to_frame(mosaic, tile, width, height) == pts


def test_hand_computed_mapping() -> None:
    # Tile 5 = row 1, column 2 of a mosaic of 640 x 480 keyframes.
    box = [2 / 3 + 0.1 / 3, 1 / 3 + 0.25 / 3, 2 / 3 + 0.5 / 3, 1 / 3 + 0.75 / 3]
    assert assign_tile(box) == 5
    assert mosaic_box_to_frame(box, 5, 640, 480) == pytest.approx([64.0, 120.0, 320.0, 360.0])
    # Axis point at normalised tile coordinates (0.2, 0.5) -> pixel holding (128, 240) -> (128, 240).
    axis = [2 / 3 + 0.2 / 3, 1 / 3 + 0.5 / 3, 2 / 3 + 0.2 / 3, 1 / 3 + 0.9 / 3]
    assert mosaic_axis_to_frame(axis, 5, 640, 480) == [128, 240, 128, 432]
    assert mosaic_axis_to_frame([0.1, 0.1, 0.1, 0.1], 0, 640, 480) is None  # a point, not a segment


def test_tiles_with_slack_and_straddling() -> None:
    assert assign_tile([0.30, 0.1, 0.345, 0.2]) == 0   # overhangs tile 0 by less than the slack
    assert assign_tile([0.30, 0.1, 0.40, 0.2]) is None  # straddles tiles 0 and 1
    assert assign_tile([0.70, 0.70, 1.0, 1.0]) == 8    # touches the mosaic's corner
    box = mosaic_box_to_frame([0.30, 0.1, 0.345, 0.2], 0, 300, 300)
    assert box[2] == pytest.approx(300.0)  # clipped to the tile


def _clip(video_id: str, shot_id: int, start: int, width: int = 640, height: int = 360) -> dict:
    clip_id = f"{video_id}_{shot_id}_{start}"
    return {"type": "clip", "video_id": video_id, "shot_id": shot_id, "clip_id": clip_id, "decision": "written",
            "width": width, "height": height,
            "keyframes": [f"keyframes/{clip_id}_{o}.jpg" for o in range(5, 90, 10)]}


def _mined_folder(tmp_path: Path) -> Path:
    out = tmp_path / "mined"
    manifest = Manifest.in_folder(out)
    clips = {"a": [_clip("a", 0, 0), _clip("a", 0, 90), _clip("a", 0, 180), _clip("a", 1, 400)],
             "b": [_clip("b", 0, 0), _clip("b", 0, 90)],
             "c": [_clip("c", 2, 30), _clip("c", 2, 120)]}
    sources = {"a": "uploader1", "b": "uploader1", "c": "uploader2"}
    for vid, records in clips.items():
        manifest.append([{**r, "attempt": vid} for r in records]
                        + [{"type": "video", "video_id": vid, "status": "done", "source": sources[vid],
                            "attempt": vid}])
    return out


def _annotations(tmp_path: Path) -> Path:
    tile4 = frame_box_to_mosaic([64.0, 36.0, 320.0, 324.0], 4, 640, 360)
    axis4 = frame_axis_to_mosaic([100, 30, 110, 330], 4, 640, 360)
    tile0 = frame_box_to_mosaic([10.0, 20.0, 200.5, 300.25], 0, 640, 360)
    tran0 = frame_axis_to_mosaic([105, 160, 180, 160], 0, 640, 360)
    items = [
        {"clip_id": "a_0_0", "articulated": True, "boxes": [
            {"box": tile4, "type": "rotation", "axis": axis4},
            {"box": tile0, "type": "translation", "axis": tran0},
            {"box": [0.30, 0.1, 0.40, 0.2], "type": "rotation", "axis": None}]},  # straddles: skipped
        {"clip_id": "a_0_90", "articulated": False},
        {"clip_id": "a_0_180", "articulated": False},
        {"clip_id": "a_1_400", "articulated": False},  # its shot has no positive: never a negative
        {"clip_id": "b_0_0", "articulated": True, "boxes": [{"box": tile4, "type": "rot", "axis": axis4}]},
        {"clip_id": "b_0_90", "articulated": False},
        {"clip_id": "c_2_30", "articulated": True, "boxes": [{"box": tile0, "type": "translation", "axis": None}]},
        {"clip_id": "c_2_120", "articulated": False},
        {"clip_id": "zzz_9_9", "articulated": False},
    ]
    path = tmp_path / "annotations.jsonl"
    path.write_text("\n".join(json.dumps(i) for i in items) + "\n")
    return path


def test_import_writes_official_sets(tmp_path: Path) -> None:
    out = _mined_folder(tmp_path)
    config = ImportConfig(split_sources={"test": ["uploader2"]}, date_created="01/02/2026 10:00:00")
    report = import_annotations(out, _annotations(tmp_path), config)
    docs = {s: json.loads(Path(p).read_text()) for s, p in report.files.items()}
    for doc in docs.values():
        jsonschema.validate(doc, cached_set_schema())  # the packaged schema of the format
    split_of_1 = assign_split("uploader1", config)
    assert split_of_1 != "test"
    records = {s: d["data"] for s, d in docs.items()}
    assert docs["test"]["categories"] == [{"id": 0, "name": "arti_rot"}, {"id": 1, "name": "arti_tran"}]
    assert docs["test"]["info"]["date_created"] == "01/02/2026 10:00:00"
    # uploader1 (videos a and b) entirely in one split, uploader2 (video c) in test.
    mine = records[split_of_1]
    names = [r["file_name"] for r in mine]
    assert all(n.startswith(("keyframes/a_", "keyframes/b_")) for n in names)
    assert all(r["file_name"].startswith("keyframes/c_") for r in records["test"])
    # a_0_0: tile 0 (translation) and tile 4 (rotation), in tile order, the straddling box skipped.
    a0 = [r for r in mine if r["file_name"].startswith("keyframes/a_0_0_")]
    assert [r["file_name"] for r in a0] == ["keyframes/a_0_0_5.jpg", "keyframes/a_0_0_45.jpg"]
    (tran,) = a0[0]["annotations"]
    assert tran["category_id"] == 1 and tran["rot_axis"] is None and tran["tran_axis"] == [105, 160, 180, 160]
    assert tran["bbox"] == pytest.approx([10.0, 20.0, 200.5, 300.25], abs=GEOM_ATOL_PX) and tran["bbox_mode"] == 0
    (rot,) = a0[1]["annotations"]
    assert rot["category_id"] == 0 and rot["rot_axis"] == [100, 30, 110, 330] and rot["tran_axis"] is None
    assert (a0[1]["width"], a0[1]["height"]) == (640, 360)
    assert any("straddles" in s for s in report.skipped) and any("zzz_9_9" in s for s in report.skipped)
    # Negatives: one clip from each positive shot (a/0, b/0, c/2), all 9 keyframes, empty annotations, after
    # the positives; a_1_400's shot has no positive.
    negatives = [r for r in mine if not r["annotations"]]
    assert len(negatives) == 18 and not any("a_1_400" in r["file_name"] for r in negatives)
    assert [r["image_id"] for r in mine] == list(range(len(mine)))
    assert mine.index(negatives[0]) == len(mine) - 18
    assert report.counts["test"] == {"positive_frames": 1, "negative_frames": 9, "boxes": 1}


def test_import_is_deterministic(tmp_path: Path) -> None:
    out = _mined_folder(tmp_path)
    config = ImportConfig(date_created="01/02/2026 10:00:00", seed=7)
    first = {s: Path(p).read_bytes() for s, p in import_annotations(out, _annotations(tmp_path), config).files.items()}
    again = {s: Path(p).read_bytes() for s, p in import_annotations(out, _annotations(tmp_path), config).files.items()}
    assert first == again


def test_bad_annotation_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('[{"clip_id": "x", "articulated": true, "boxes": [{"box": [0.5, 0.1, 0.2, 0.3], '
                   '"type": "rotation"}]}]')
    with pytest.raises(InputError, match=r"bad\.json: record 0 box 0: box must satisfy"):
        read_mosaic_annotations(bad)
    bad.write_text("{not json")
    with pytest.raises(InputError, match=r"bad\.json: line 1: not valid JSON"):
        read_mosaic_annotations(bad)
    with pytest.raises(InputError, match="no mining manifest"):
        import_annotations(tmp_path / "empty", bad)


def test_split_fractions_are_respected() -> None:
    config = ImportConfig(fractions=(0.8, 0.1, 0.1))
    splits = [assign_split(f"uploader{i}", config) for i in range(2000)]
    assert splits.count("train") / 2000 == pytest.approx(0.8, abs=0.04)
    assert splits.count("test") / 2000 == pytest.approx(0.1, abs=0.03)
    assert assign_split("uploader5", config) == splits[5]


def test_evaluation_reads_the_imported_sets(tmp_path: Path) -> None:
    # `arti3d eval --gt cached_set_<split>.json` must understand what the import writes.
    load_ground_truth = pytest.importorskip("arti3d.eval").load_ground_truth
    out = _mined_folder(tmp_path)
    report = import_annotations(out, _annotations(tmp_path), ImportConfig(split_sources={"test": ["uploader2"]}))
    truth = load_ground_truth(report.files["test"])
    assert sorted(truth.frames)[:2] == [("c_2_120", 5), ("c_2_120", 15)]
    assert ("c_2_30", 5) in truth.frames and len(truth.frames) == 10
