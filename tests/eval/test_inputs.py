"""Readers of the official cached_set JSON and synthetic gt.json, prediction matching, and the one-line
errors for malformed files and predictions that refer to clips or frames the ground truth lacks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.eval import EvalConfig, EvalInputError, evaluate_paths, load_ground_truth
from arti3d.eval.ground_truth import clip_name_of_result
from arti3d.eval.predictions import rescale_detection
from tests.eval.factories import (
    det,
    official_ann,
    official_record,
    save_predictions,
    save_synthetic,
    video,
    write_cached_set,
)

BOX = (100.0, 50.0, 300.0, 400.0)


def test_cached_set_reader_merges_records_of_one_keyframe(tmp_path: Path) -> None:
    path = write_cached_set(tmp_path / "cached_set_test.json", [
        official_record("abcdefghijk_3_120", 5, [official_ann(normal=[0.1, 0.2, 0.97])], 0),
        official_record("abcdefghijk_3_120", 5, [official_ann((10, 10, 50, 60), category_id=1, rot_axis=None,
                                                              tran_axis=[30, 35, 80, 35])], 1),
        official_record("abcdefghijk_3_120", 15, [], 2),
    ])
    gt = load_ground_truth(path)
    assert gt.format == "cached_set" and not gt.lists_every_frame
    frame = gt.frames[("abcdefghijk_3_120", 5)]
    assert [p.kind for p in frame.parts] == ["rotation", "translation"]
    assert frame.records == ((0,), (1,))
    assert frame.parts[0].normal == (0.1, -0.2, 0.97)  # the authors' conversion (g0, -g1, g2)
    # The translation segment passes through the box centre (30, 35): official encoding (0, 0), ours not.
    assert frame.parts[1].official_translation_axis == (0.0, 0.0)
    np.testing.assert_allclose(np.abs(frame.parts[1].translation_axis), [1.0, 0.0], atol=1e-12)
    assert gt.frames[("abcdefghijk_3_120", 15)].records == ((),)


def test_cached_set_normals_in_camera_frame_when_synthetic(tmp_path: Path) -> None:
    path = write_cached_set(tmp_path / "cached_set_val.json", [
        official_record("clip7", 5, [official_ann(normal=[0.1, 0.2, 0.97], plane_offset_m=2.0)])])
    assert load_ground_truth(path).frames[("clip7", 5)].parts[0].normal == (0.1, 0.2, 0.97)
    assert load_ground_truth(path, "official").frames[("clip7", 5)].parts[0].normal == (0.1, -0.2, 0.97)


def test_cached_set_xywh_boxes(tmp_path: Path) -> None:
    ann = official_ann((100, 50, 200, 350))
    ann["bbox_mode"] = 1
    path = write_cached_set(tmp_path / "c.json", [official_record("clip", 5, [ann])])
    assert load_ground_truth(path).frames[("clip", 5)].parts[0].box_xyxy_px == BOX


@pytest.mark.parametrize(("record", "message"), [
    ({"file_name": "noframe.png", "annotations": []}, "file_name"),
    (official_record("c", 5, [official_ann(category_id=3)]), "category_id"),
    (official_record("c", 5, [official_ann((1, 2, 3))]), "bbox"),  # type: ignore[arg-type]
    (official_record("c", 5, [official_ann((50, 50, 10, 10))]), "x1 <= x2"),
    (official_record("c", 5, [official_ann(rot_axis=[1, 2, "x", 4])]), "rot_axis"),
])
def test_cached_set_malformed(tmp_path: Path, record: dict, message: str) -> None:
    path = write_cached_set(tmp_path / "bad.json", [record])
    with pytest.raises(EvalInputError, match=message) as info:
        load_ground_truth(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_not_json_and_missing(tmp_path: Path) -> None:
    (tmp_path / "x.json").write_text("{nope", encoding="utf-8")
    with pytest.raises(EvalInputError, match="not valid JSON"):
        load_ground_truth(tmp_path / "x.json")
    with pytest.raises(EvalInputError, match="no such file"):
        load_ground_truth(tmp_path / "absent.json")
    with pytest.raises(EvalInputError, match="no clips/"):
        load_ground_truth(tmp_path)
    (tmp_path / "wrong.json").write_text(json.dumps({"data": 3}), encoding="utf-8")
    with pytest.raises(EvalInputError, match="'data' list"):
        load_ground_truth(tmp_path / "wrong.json")


def test_clip_names_follow_contract_4(tmp_path: Path) -> None:
    r = video("/videos/abc_1_2.mp4", [[]])
    assert clip_name_of_result(r, tmp_path / "out" / "result.json") == "abc_1_2"
    r = video("/data/clips/xyz/clip.mp4", [[]])
    assert clip_name_of_result(r, tmp_path / "xyz" / "result.json") == "xyz"
    # Saved in a folder with another name: the source's folder names the clip when the GT knows it.
    assert clip_name_of_result(r, tmp_path / "run1" / "result.json") == "run1"
    assert clip_name_of_result(r, tmp_path / "run1" / "result.json", {"xyz", "abc"}) == "xyz"


def _synthetic(tmp_path: Path) -> Path:
    return save_synthetic(tmp_path / "synth", {"k1": video("clip.mp4", [[det(0, BOX)], [det(1, BOX)]]),
                                               "k2": video("clip.mp4", [[], []])})


def test_prediction_for_unknown_clip(tmp_path: Path) -> None:
    gt = _synthetic(tmp_path)
    pred = save_predictions(tmp_path / "pred", {"zz": video("clip.mp4", [[], []])})
    with pytest.raises(EvalInputError, match="clip 'zz' is not in the ground truth"):
        evaluate_paths(pred, gt)


def test_prediction_for_unknown_frame(tmp_path: Path) -> None:
    gt = _synthetic(tmp_path)
    pred = save_predictions(tmp_path / "pred", {"k1": video("clip.mp4", [[], [], []])})
    with pytest.raises(EvalInputError, match="frame 2 of clip 'k1' is not in the ground truth"):
        evaluate_paths(pred, gt)


@pytest.mark.parametrize("protocol", ["strict", "official"])
def test_prediction_of_another_size_is_mapped_onto_the_ground_truth(tmp_path: Path, protocol: str) -> None:
    parts = [det(0, BOX, rot=(0.6, 0.8, 40.0)), det(0, (350, 100, 500, 300), kind="translation", tra=(0.28, 0.96))]
    gt = save_synthetic(tmp_path / "synth", {"k1": video("clip.mp4", [parts])})
    # The same parts seen in a 1280x720 video (x2 horizontally, x1.5 vertically: aspect changed).
    big = [rescale_detection(d, 2.0, 1.5) for d in parts]
    pred = save_predictions(tmp_path / "pred", {"k1": video("clip.mp4", [big], width=1280, height=720)})
    report = evaluate_paths(pred, gt, EvalConfig(protocol=protocol))
    assert report.coverage.rescaled_clips == 1
    for kind in ("rotation", "translation"):
        for level in ("bbox", "bbox+axis", "bbox+axis+normal"):
            assert report.ap.ap[kind][level] == pytest.approx(1.0), (kind, level)
    if protocol == "strict":
        assert report.ap.box_tp_ea_mean["rotation"] == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.floats(0, 6.283), st.floats(0, 200), st.floats(0.2, 5), st.floats(0.2, 5))
def test_rescaled_axis_is_the_mapped_line(t: float, offset_px: float, sx: float, sy: float) -> None:
    import math

    d = det(0, BOX, rot=(math.sin(t), math.cos(t), offset_px))
    r = rescale_detection(d, sx, sy)
    assert r.rotation_axis is not None and r.rotation_axis[2] >= 0
    # Two points of the original line, mapped, satisfy the new line equation x . (cos, sin) = p.
    c = d.center_px
    foot = c + offset_px * np.array([math.cos(t), math.sin(t)])
    s2, c2, p2 = r.rotation_axis
    for k in (-50.0, 80.0):
        x = (foot + k * np.array([-math.sin(t), math.cos(t)])) * [sx, sy] - r.center_px
        assert abs(x @ [c2, s2] - p2) < 1e-6 * (1 + abs(k) * max(sx, sy) + offset_px * max(sx, sy))
    back = rescale_detection(r, 1 / sx, 1 / sy)
    np.testing.assert_allclose(back.box_xyxy_px, d.box_xyxy_px, atol=1e-9)


def test_prediction_missing_every_keyframe(tmp_path: Path) -> None:
    gt = write_cached_set(tmp_path / "c.json", [official_record("clipA", 5, [official_ann()])])
    pred = save_predictions(tmp_path / "pred", {"clipA": video("clipA.mp4", [[], []], [0, 2])})
    with pytest.raises(EvalInputError, match="none of its ground-truth keyframes"):
        evaluate_paths(pred, gt)


def test_malformed_prediction_file(tmp_path: Path) -> None:
    gt = _synthetic(tmp_path)
    bad = tmp_path / "pred" / "k1" / "result.json"
    bad.parent.mkdir(parents=True)
    bad.write_text(json.dumps({"schema_version": "1.0"}), encoding="utf-8")
    with pytest.raises(EvalInputError, match="result.json"):
        evaluate_paths(bad, gt)
    with pytest.raises(EvalInputError, match="no result.json found"):
        evaluate_paths(tmp_path / "synth", gt)


def test_duplicate_clip_predictions(tmp_path: Path) -> None:
    gt = _synthetic(tmp_path)
    r = video("/x/k1.mp4", [[], []])
    r.save(tmp_path / "pred" / "a" / "result.json")
    r.save(tmp_path / "pred" / "b" / "result.json")
    with pytest.raises(EvalInputError, match="already predicted"):
        evaluate_paths(tmp_path / "pred", gt)


def test_official_protocol_rejects_a_record_with_two_boxes(tmp_path: Path) -> None:
    gt = write_cached_set(tmp_path / "c.json", [official_record("clipA", 5, [official_ann(), official_ann()])])
    pred = save_predictions(tmp_path / "pred", {"clipA": video("clipA.mp4", [[det(5, BOX)]], [5])})
    assert evaluate_paths(pred, gt).ap.ap["rotation"]["bbox"] == 0.5  # strict: 1 TP of 2 parts
    with pytest.raises(EvalInputError, match="one box per record"):
        evaluate_paths(pred, gt, EvalConfig(protocol="official"))


def test_official_json_end_to_end_reproduces_the_ea_vector(tmp_path: Path) -> None:
    # Spec 2.5: the prediction t = 178 deg, q = 0.70 has EA 0.979 > 0.5 with the annotated axis.
    import math

    gt = write_cached_set(tmp_path / "c.json", [official_record("clipA", 5, [official_ann(normal=[0, 0, 1])]),
                                                 official_record("clipA", 15, [])])
    t = math.radians(178.0)
    pred = save_predictions(tmp_path / "pred", {"clipA": video("clipA.mp4", [
        [det(5, BOX, rot=(math.sin(t), math.cos(t), 70.0), normal=(0.0, 0.0, 1.0))], [det(10, BOX, score=0.2)],
        [det(15, BOX, score=0.1)]], [5, 10, 15])})
    report = evaluate_paths(pred, gt, EvalConfig(protocol="official"))
    assert report.recognition.auroc == 1.0
    assert report.official_keys()["bbox+axis - arti_rot"] == 1.0
    assert report.ap.box_tp_ea_mean["rotation"] == pytest.approx(0.979215, abs=5e-7)
    assert report.coverage.frames == 2  # frame 10 is not a keyframe: not evaluated


def test_synthetic_cached_set_uses_keyframes_and_the_3d_ground_truth_beside_it(tmp_path: Path) -> None:
    from tests.eval.test_metrics3d import clip, gt_rotation

    door = clip(gt_rotation(), source="/v/door.mp4")
    root = save_synthetic(tmp_path / "synth", {"door": door})
    records = [{"file_name": f"keyframes/door_{f}.jpg", "image_id": i, "height": 480, "width": 640,
                "annotations": [official_ann((200, 100, 400, 400), rot_axis=None, normal=[0, 0, 1],
                                             plane_offset_m=2.0)]} for i, f in enumerate((5, 15))]
    gt_json = write_cached_set(root / "cached_set_test.json", records)
    pred = save_predictions(tmp_path / "pred", {"door": door})
    report = evaluate_paths(pred, gt_json)
    assert report.gt_format == "cached_set" and report.coverage.frames == 1  # keyframe 15 is past frame 9
    assert report.metrics3d is not None and report.metrics3d.summary["type_accuracy"] == 1.0
