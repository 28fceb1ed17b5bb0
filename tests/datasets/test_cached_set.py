"""The cached_set format: write -> read round trip, the packaged schema, and one file read alike by eval and train."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from arti3d.datasets.cached_set import (
    CATEGORIES,
    CATEGORY_IDS,
    CachedSetAnnotation,
    CachedSetRecord,
    DatasetFormatError,
    cached_set_schema,
    date_created,
    keyframe_offsets,
    parse_keyframe_name,
    read_cached_set,
    write_cached_set,
)
from arti3d.errors import InputError, SchemaError
from arti3d.eval import load_ground_truth
from arti3d.geometry.masks import mask_to_rle
from arti3d.mine.clips import ClipConfig
from arti3d.synth import SynthConfig
from arti3d.train.data import read_cached_set as read_training_samples

W, H = 64, 48


def _records() -> list[CachedSetRecord]:
    mask = np.zeros((H, W), bool)
    mask[10:30, 5:25] = True
    door = CachedSetAnnotation(kind="rotation", box_xyxy_px=(5.0, 10.0, 25.0, 30.0), rot_axis_px=(5, 10, 6, 30),
                               normal=(0.0, 0.6, 0.8), plane_offset_m=2.5, segmentation=mask_to_rle(mask))
    drawer = CachedSetAnnotation(kind="translation", box_xyxy_px=(30.5, 20.0, 60.0, 40.25),
                                 tran_axis_px=(45, 30, 60, 30), normal=(0.0, 0.0, 1.0), plane_offset_m=1.5)
    return [CachedSetRecord(file_name="keyframes/negclip_0_0_5.jpg", width=W, height=H),  # written after positives
            CachedSetRecord(file_name="keyframes/clip_0_0_5.jpg", width=W, height=H, annotations=(door,)),
            CachedSetRecord(file_name="keyframes/clip_0_0_15.jpg", width=W, height=H, annotations=(door, drawer))]


def _write(tmp_path: Path) -> Path:
    path = write_cached_set(tmp_path / "cached_set_test.json", _records(), description="test", date="02/01/2026 "
                            "00:00:00")
    for rec in _records():  # the key frames themselves, for the training reader
        (tmp_path / rec.file_name).parent.mkdir(exist_ok=True)
        (tmp_path / rec.file_name).write_bytes(b"")
    return path


def test_write_then_read_gives_the_records_back(tmp_path: Path) -> None:
    path = _write(tmp_path)
    doc = json.loads(path.read_text())
    jsonschema.validate(doc, cached_set_schema())
    assert doc["categories"] == list(CATEGORIES) and doc["info"]["date_created"] == "02/01/2026 00:00:00"
    back = read_cached_set(path)
    written = _records()
    assert [r.file_name for r in back.records] == [r.file_name for r in written[1:] + written[:1]]  # positives first
    assert [r.image_id for r in back.records] == [0, 1, 2]
    for got, want in zip(back.records, written[1:] + written[:1], strict=True):
        assert got.annotations == want.annotations and (got.width, got.height) == (W, H)
    assert back.records[0].annotations[0].rot_axis_px == (5, 10, 6, 30)  # integers stay integers
    assert back.camera_normals
    again = write_cached_set(tmp_path / "again.json", back.records, description="test", date="02/01/2026 00:00:00")
    assert again.read_bytes() == path.read_bytes()


def test_eval_and_train_read_one_file_alike(tmp_path: Path) -> None:
    path = _write(tmp_path)
    truth = load_ground_truth(path)
    samples = read_training_samples(path)
    assert len(truth.frames) == len(samples) == 3
    for sample in samples:
        frame = truth.frames[parse_keyframe_name(sample.image_path.name)]  # type: ignore[index]
        assert len(frame.parts) == len(sample.annotations)
        for part, ann in zip(frame.parts, sample.annotations, strict=True):
            assert part.box_xyxy_px == ann.box_xyxy_px
            assert ann.label == CATEGORY_IDS[part.kind] + 1  # type: ignore[index]
            assert (part.rotation_axis is None) == (ann.rot_axis is None)
            assert (part.translation_axis is None) == (ann.tran_axis is None)
            if ann.rot_axis is not None:
                np.testing.assert_allclose(part.rotation_axis, ann.rot_axis, atol=1e-9)
            if ann.tran_axis is not None:
                np.testing.assert_allclose(part.translation_axis, ann.tran_axis, atol=1e-9)
            np.testing.assert_allclose(part.normal, ann.normal, atol=1e-12)  # camera frame, already unit
    (drawer,) = [a for s in samples for a in s.annotations if a.label == 2]
    assert drawer.mask is None
    assert all(a.mask is not None for s in samples for a in s.annotations if a.label == 1)


def test_xywh_boxes_are_read_by_both_consumers(tmp_path: Path) -> None:
    doc = {"data": [{"file_name": "clip_0_0_5.jpg", "image_id": 0, "height": 480, "width": 640,
                     "annotations": [{"bbox": [10, 20, 30, 40], "bbox_mode": 1, "category_id": 0,
                                      "rot_axis": [10, 20, 12, 60], "tran_axis": None}]}]}
    path = tmp_path / "cached_set_x.json"
    path.write_text(json.dumps(doc))
    jsonschema.validate(doc | {"info": {"description": "", "git_hexsha": "", "date_created": "01/01/2020 00:00:00"},
                               "categories": list(CATEGORIES)}, cached_set_schema())
    (frame,) = load_ground_truth(path).frames.values()
    (sample,) = read_training_samples(path)
    assert frame.parts[0].box_xyxy_px == sample.annotations[0].box_xyxy_px == (10, 20, 40, 60)


@pytest.mark.parametrize(("change", "message"), [
    (lambda a: a.update(category_id=2), r"data\[0\]\.annotations\[0\]\.category_id: expected 0 \(rotation\)"),
    (lambda a: a.update(bbox=[1, 2]), r"annotations\[0\]\.bbox: expected a list of 4 finite numbers"),
    (lambda a: a.update(bbox_mode=3), r"bbox_mode: only 0 \(XYXY_ABS\) and 1"),
    (lambda a: a.update(bbox=[30, 20, 10, 40]), r"bbox: expected x1 <= x2"),
    (lambda a: a.update(rot_axis=[1, 2, 3, "x"]), r"rot_axis: expected a list of 4"),
    (lambda a: a.update(normal=[0, 1]), r"normal: expected a list of 3"),
])
def test_reader_errors_name_file_record_and_field(tmp_path: Path, change, message: str) -> None:
    ann = {"bbox": [10, 20, 30, 40], "bbox_mode": 0, "category_id": 0, "rot_axis": None, "tran_axis": None}
    change(ann)
    path = tmp_path / "cached_set_bad.json"
    path.write_text(json.dumps({"data": [{"file_name": "c_0_0_5.jpg", "annotations": [ann]}]}))
    with pytest.raises(DatasetFormatError, match=message) as info:
        read_cached_set(path)
    assert str(info.value).startswith(str(path)) and isinstance(info.value, SchemaError | InputError)
    with pytest.raises(SchemaError, match=message):  # the training reader raises the same error
        read_training_samples(path)


def test_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_cached_set(tmp_path / "missing.json")


def test_key_frames_are_one_rule_for_synth_and_mine() -> None:
    assert keyframe_offsets() == (5, 15, 25, 35, 45, 55, 65, 75, 85)
    assert SynthConfig().keyframes == ClipConfig().keyframe_offsets == keyframe_offsets()
    assert SynthConfig(num_frames=12, keyframe_step=6).keyframes == keyframe_offsets(12, 6) == (3, 9)
    assert parse_keyframe_name("/x/frames_hq/abc_def-ghi_3_120_85.png") == ("abc_def-ghi_3_120", 85)
    assert parse_keyframe_name("neg.jpg") is None


def test_date_created_follows_source_date_epoch(monkeypatch: pytest.MonkeyPatch) -> None:
    from datetime import UTC, datetime

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    assert date_created(datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)) == "02/01/2026 03:04:05"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "86400")
    assert date_created(datetime(2026, 1, 2, tzinfo=UTC)) == "02/01/1970 00:00:00"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "soon")
    with pytest.raises(InputError, match="SOURCE_DATE_EPOCH must be an integer"):
        date_created()


def test_official_normals_are_converted_by_eval_only_in_their_frame(tmp_path: Path) -> None:
    ann = {"bbox": [10, 20, 30, 40], "bbox_mode": 0, "category_id": 0, "rot_axis": None, "tran_axis": None,
           "normal": [0.0, 0.5, 1.0]}
    path = tmp_path / "cached_set_official.json"
    path.write_text(json.dumps({"data": [{"file_name": "c_0_0_5.png", "annotations": [ann]}]}))
    (frame,) = load_ground_truth(path).frames.values()
    assert frame.parts[0].normal == (0.0, -0.5, 1.0)  # (g0, -g1, g2), length kept
    assert not math.isclose(sum(v * v for v in frame.parts[0].normal), 1.0)
    (sample,) = read_training_samples(path)
    assert sample.annotations[0].normal is None  # the training reader ignores the authors' normals
