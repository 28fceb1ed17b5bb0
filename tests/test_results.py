"""Result records: lossless JSON round trips, schema validation, clear errors."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from arti3d.errors import SchemaError
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle
from arti3d.geometry.plane import Plane
from arti3d.results import (
    Articulation,
    FitStats,
    FrameDetection,
    Track,
    VideoInfo,
    VideoResult,
    validate_result_dict,
)


def _detection(frame: int, rng: np.random.Generator) -> FrameDetection:
    m = np.zeros((48, 64), bool)
    m[10:30, 20:40] = True
    return FrameDetection(frame_index=frame, box_xyxy_px=(20.0, 10.0, 40.0, 30.0), score=float(rng.uniform()),
                          kind="rotation", mask=mask_to_rle(m), plane_normal=(0.0, 0.6, 0.8),
                          plane_offset_m=1.0 / 3.0, rotation_axis=(0.1, float(np.sqrt(0.99)), 12.345678901234567),
                          translation_axis=None)


def _result(rng: np.random.Generator) -> VideoResult:
    frames = (0, 1, 2)
    dets = tuple((_detection(f, rng),) for f in frames)
    art = Articulation(
        track_id=0, kind="rotation", axis=Axis3D.from_point_direction([0.1, 0.2, 2.0], [0.0, 1.0, 0.1]),
        plane=Plane.from_normal_offset([0.1, 0.0, 1.0], 2.0), reference_frame=1, frames=frames,
        angle_deg=(0.0, 1.0 / 3.0, 2.5), interpolated=(False, True, False), inliers=(True, False, True),
        iou=(0.9, 0.0, 0.8), axis_lines_px=((1.0, 2.0, 3.0, 4.0), None, (0.5, 0.25, 9.0, 8.0)),
        moving_frames=(1, 2), fit=FitStats(r2=0.9, slope=12.0, slope_unit="deg/s", inlier_fraction=2 / 3,
                                           mean_iou=0.85, score=1.7), confidence=0.75)
    return VideoResult(
        video=VideoInfo(source="clip.mp4", width=64, height=48, fps=29.97, frame_indices=frames,
                        timestamps_s=(0.0, 1 / 29.97, 2 / 29.97)),
        camera=Camera.default(64, 48), detections=dets,
        tracks=(Track(track_id=0, kind="rotation", frames=frames, detection_indices=(0, 0, 0)),),
        articulations=(art,), config={"seed": 1})


def test_round_trip_is_lossless(rng: np.random.Generator, tmp_path: Path) -> None:
    res = _result(rng)
    path = res.save(tmp_path / "result.json")
    back = VideoResult.load(path)
    assert back == res
    # byte-identical when saved again
    assert back.save(tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_saved_json_validates_against_schema(rng: np.random.Generator, tmp_path: Path) -> None:
    data = json.loads(_result(rng).save(tmp_path / "r.json").read_text())
    validate_result_dict(data)
    data["articulations"][0]["iou"][0] = 1.5
    with pytest.raises(SchemaError, match="articulations/0/iou/0"):
        validate_result_dict(data)


def test_load_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SchemaError, match="bad.json: not valid JSON"):
        VideoResult.load(bad)
    with pytest.raises(SchemaError, match="no such file"):
        VideoResult.load(tmp_path / "missing.json")
    bad.write_text(json.dumps({"schema_version": "1.0"}))
    with pytest.raises(SchemaError, match="bad.json: result does not follow schema"):
        VideoResult.load(bad)


def test_record_validation() -> None:
    with pytest.raises(ValueError, match="kind"):
        FrameDetection(frame_index=0, box_xyxy_px=(0, 0, 1, 1), score=0.5, kind="spin")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="score"):
        FrameDetection(frame_index=0, box_xyxy_px=(0, 0, 1, 1), score=1.5, kind="rotation")
    with pytest.raises(ValueError, match="strictly increasing"):
        Track(track_id=0, kind="rotation", frames=(3, 2), detection_indices=(0, 0))


def test_articulation_needs_matching_values(rng: np.random.Generator) -> None:
    art = _result(rng).articulations[0]
    np.testing.assert_allclose(art.angles_rad, np.radians(art.angle_deg))
    with pytest.raises(ValueError, match="needs exactly"):
        Articulation(**{**{f: getattr(art, f) for f in art.__slots__}, "kind": "translation"})  # type: ignore[arg-type]


def test_values_say_their_unit_and_the_old_name_warns(rng: np.random.Generator) -> None:
    art = _result(rng).articulations[0]
    assert art.kind == "rotation" and art.values_deg_or_m == art.angle_deg
    with pytest.warns(DeprecationWarning, match="values_deg_or_m"):
        assert art.values == art.angle_deg


def test_detection_derived_geometry(rng: np.random.Generator) -> None:
    det = _detection(0, rng)
    assert det.plane is not None and det.plane.offset_m == pytest.approx(1 / 3)
    np.testing.assert_allclose(det.center_px, [30.0, 20.0])
    line = det.rotation_axis_line(64, 48)
    assert line is not None and line.shape == (4,)
    assert det.translation_direction() is None


DATA = Path(__file__).parent / "data"


def test_a_schema_1_0_file_still_loads_and_is_upgraded(tmp_path: Path) -> None:
    # tests/data/result_v1_0.json was written by the 1.0 code (no video_score, source or method)
    text = (DATA / "result_v1_0.json").read_text(encoding="utf-8")
    assert '"schema_version": "1.0"' in text and "video_score" not in text and '"method"' not in text
    old = VideoResult.load(DATA / "result_v1_0.json")
    assert old.schema_version == "1.3"
    assert all(d.video_score is None for frame in old.detections for d in frame)
    assert [(a.source, a.method, a.part_boxes_px) for a in old.articulations] == [("detector", None, None)]
    again = json.loads(old.save(tmp_path / "again.json").read_text(encoding="utf-8"))
    assert again["schema_version"] == "1.3" and again["detections"][0][0]["video_score"] is None
    assert again["articulations"][0]["source"] == "detector" and again["articulations"][0]["method"] is None
    validate_result_dict(again)
    assert VideoResult.load(tmp_path / "again.json") == old


def test_schema_1_1_round_trips_the_new_fields(rng: np.random.Generator, tmp_path: Path) -> None:
    res = _result(rng)
    res = dataclasses.replace(
        res, detections=tuple(tuple(dataclasses.replace(d, video_score=0.125 * (i + 1)) for d in frame)
                              for i, frame in enumerate(res.detections)),
        articulations=tuple(dataclasses.replace(a, source="motion", method="flow",
                                                part_outline_px=((10.0, 20.0), (30.5, 20.0), (30.5, 41.0)),
                                                part_boxes_px=tuple(None if k == 0 else (1.0, 2.0, 30.5, 40.25)
                                                                    for k in range(len(a.frames))))
                            for a in res.articulations))
    back = VideoResult.load(res.save(tmp_path / "r.json"))
    assert back == res
    assert back.articulations[0].part_outline_px == ((10.0, 20.0), (30.5, 20.0), (30.5, 41.0))
    boxes = back.articulations[0].part_boxes_px
    assert boxes is not None and boxes[0] is None and boxes[-1] == (1.0, 2.0, 30.5, 40.25)
    assert [d.video_score for frame in back.detections for d in frame] == [0.125, 0.25, 0.375]
    assert (back.articulations[0].source, back.articulations[0].method) == ("motion", "flow")


def test_schema_1_1_requires_the_new_fields_and_checks_them(rng: np.random.Generator) -> None:
    good = _result(rng).to_dict()
    assert good["schema_version"] == "1.3"
    for path, key in ((("detections", 0, 0), "video_score"), (("articulations", 0), "source"),
                      (("articulations", 0), "method")):
        data = json.loads(json.dumps(good))
        node = data
        for p in path:
            node = node[p]
        del node[key]
        with pytest.raises(SchemaError, match=f"'{key}' is a required property"):
            validate_result_dict(data)
    for path, key, value in ((("detections", 0, 0), "video_score", 1.5), (("articulations", 0), "source", "hand"),
                             (("articulations", 0), "method", "guess")):
        data = json.loads(json.dumps(good))
        node = data
        for p in path:
            node = node[p]
        node[key] = value
        with pytest.raises(SchemaError, match=key):
            validate_result_dict(data)


def test_new_fields_are_validated_in_python() -> None:
    with pytest.raises(ValueError, match="video_score"):
        FrameDetection(frame_index=0, box_xyxy_px=(0, 0, 1, 1), score=0.5, kind="rotation", video_score=-0.1)
    art = _result(np.random.default_rng(0)).articulations[0]
    with pytest.raises(ValueError, match="source"):
        dataclasses.replace(art, source="hand")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="method"):
        dataclasses.replace(art, method="guess")  # type: ignore[arg-type]


def test_schema_1_2_requires_part_boxes_and_1_1_files_still_load(rng: np.random.Generator) -> None:
    good = _result(rng).to_dict()
    assert "part_boxes_px" in good["articulations"][0]
    data = json.loads(json.dumps(good))
    del data["articulations"][0]["part_boxes_px"]
    with pytest.raises(SchemaError, match="'part_boxes_px' is a required property"):
        validate_result_dict(data)
    data["schema_version"] = "1.1"  # written before the field existed
    validate_result_dict(data)
    old = VideoResult.from_dict(data)
    assert old.schema_version == "1.3" and old.articulations[0].part_boxes_px is None
    data = json.loads(json.dumps(good))
    data["articulations"][0]["part_boxes_px"] = [[0, 0, 1]] * len(data["articulations"][0]["frames"])
    with pytest.raises(SchemaError, match="part_boxes_px"):
        validate_result_dict(data)


def test_schema_1_3_round_trips_the_up_direction_and_1_2_files_still_load(rng: np.random.Generator,
                                                                          tmp_path: Path) -> None:
    up = (0.0, -math.sqrt(0.5), -math.sqrt(0.5))
    res = _result(rng)
    res = dataclasses.replace(res, articulations=tuple(dataclasses.replace(a, up_direction=up)
                                                       for a in res.articulations))
    back = VideoResult.load(res.save(tmp_path / "r.json"))
    assert back == res and back.articulations[0].up_direction == up
    data = json.loads(json.dumps(res.to_dict()))
    del data["articulations"][0]["up_direction"]
    with pytest.raises(SchemaError, match="'up_direction' is a required property"):
        validate_result_dict(data)
    data["schema_version"] = "1.2"  # written before the field existed
    validate_result_dict(data)
    assert VideoResult.from_dict(data).articulations[0].up_direction is None
    with pytest.raises(ValueError, match="up_direction"):
        dataclasses.replace(res.articulations[0], up_direction=(0.0, 2.0, 0.0))
