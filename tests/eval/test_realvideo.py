"""Real-data ground truth: the realvideo dev-annotation reader, the DoorDetect reader, and their scoring."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from arti3d.eval import EvalConfig, EvalInputError, MatchConfig, evaluate_paths, load_ground_truth
from arti3d.eval.doordetect import read_doordetect_images
from arti3d.eval.ground_truth import GtPart
from arti3d.eval.realvideo import read_realvideo_clips
from arti3d.geometry.axis2d import line_params_from_points
from arti3d.results import FrameDetection, VideoResult
from tests.eval.factories import save_predictions, video

DOOR_BOX = [400, 100, 700, 600]
HINGE = [400.0, 150.0, 405.0, 580.0]  # left edge of the door
DRAWER_BOX = [200, 300, 440, 420]
PULL_DEG = 60.0  # image direction of the pull-out, from +u towards +v


def _pull_axis(box: list[int], deg: float, length_px: float = 90.0) -> list[float]:
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    return [cx, cy, cx + length_px * math.cos(math.radians(deg)), cy + length_px * math.sin(math.radians(deg))]


def _pos(index: int, box: list[int], axis: list[float]) -> dict[str, Any]:
    corners = [[box[0], box[1]], [box[2], box[1]], [box[2], box[3]], [box[0], box[3]]]
    return {"index": index, "positive": True, "box": box, "axis": axis, "axis_visible": True, "polygon": corners,
            "note": ""}


def _doc() -> dict[str, Any]:
    door = {"file": "video/door_clip.mp4", "width": 1280, "height": 720, "fps": 10.0, "frame_count": 90,
            "motion_window": [0, 40], "keyframe_window": [0, 40], "type": "rotation", "confidence": "high",
            "unannotated_motion": [],
            "frames": [_pos(0, DOOR_BOX, HINGE), _pos(10, DOOR_BOX, HINGE), {"index": 60, "positive": False}]}
    drawer = {"file": "video/drawer_clip.avi", "width": 640, "height": 480, "fps": 30.0, "frame_count": 300,
              "motion_window": [10, 60], "keyframe_window": [10, 60], "type": "translation", "confidence": "medium",
              "unannotated_motion": [[100, 150]],
              "frames": [_pos(20, DRAWER_BOX, _pull_axis(DRAWER_BOX, PULL_DEG)),
                         _pos(120, DRAWER_BOX, _pull_axis(DRAWER_BOX, PULL_DEG)),  # while the other drawer moves
                         {"index": 5, "positive": False},
                         {"index": 130, "positive": False}]}  # inside unannotated_motion: no negative
    return {"version": 1, "coords": "original pixels", "note": "test", "videos": [door, drawer]}


def _write(tmp_path: Path, doc: dict[str, Any]) -> Path:
    path = tmp_path / "dev_annotations.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _det(frame: int, part: GtPart, *, score: float = 0.9, rot: tuple[float, ...] | None = None,
         tra: tuple[float, ...] | None = None, box: tuple[float, ...] | None = None) -> FrameDetection:
    assert part.kind != "part"
    return FrameDetection(frame_index=frame, box_xyxy_px=box or part.box_xyxy_px, score=score, kind=part.kind,  # type: ignore[arg-type]
                          rotation_axis=rot or part.rotation_axis, translation_axis=tra or part.translation_axis)


def _predict(tmp_path: Path, gt_path: Path, detections: dict[tuple[str, int], list[FrameDetection]]) -> Path:
    """result.json files for every ground-truth frame, with ``detections`` where given (else none)."""
    results: dict[str, VideoResult] = {}
    for clip in read_realvideo_clips(gt_path):
        frames = [detections.get((clip.name, i), []) for i in clip.frame_indices]
        results[clip.name] = video(str(clip.video_path), frames, list(clip.frame_indices), width=clip.width,
                                   height=clip.height)
    return save_predictions(tmp_path / "pred", results)


def _perfect(gt_path: Path, **changes: Any) -> dict[tuple[str, int], list[FrameDetection]]:
    gt = load_ground_truth(gt_path)
    return {key: [_det(key[1], p, **changes) for p in f.parts] for key, f in gt.frames.items() if f.parts}


def _rotated(params: tuple[float, ...], deg: float) -> tuple[float, ...]:
    t = math.atan2(params[0], params[1]) + math.radians(deg)
    return (math.sin(t), math.cos(t), *params[2:])


# ------------------------------------------------------------------------------------------ realvideo reader
def test_reader_reads_boxes_axes_negatives_and_unannotated_motion(tmp_path: Path) -> None:
    gt = load_ground_truth(_write(tmp_path, _doc()))  # recognised by its top-level keys, whatever its name
    assert gt.format == "realvideo"
    assert sorted(gt.frames) == [("door_clip", 0), ("door_clip", 10), ("door_clip", 60), ("drawer_clip", 5),
                                 ("drawer_clip", 20), ("drawer_clip", 120)]  # ("drawer_clip", 130) dropped
    door = gt.frames[("door_clip", 0)]
    assert (door.width, door.height) == (1280, 720) and not door.ignore_unmatched
    (part,) = door.parts
    assert part.kind == "rotation" and part.box_xyxy_px == (400, 100, 700, 600) and not part.direction_only
    # The encoded rotation axis is the hinge line: both annotated points lie on it.
    s, c, p = part.rotation_axis
    for x, y in (HINGE[:2], HINGE[2:]):
        assert (x - 550) * c + (y - 350) * s == pytest.approx(p, abs=1e-9)
    assert part.official_rotation_axis[2] == pytest.approx(p / 100)
    drawer = gt.frames[("drawer_clip", 20)].parts[0]
    assert drawer.kind == "translation" and drawer.direction_only and drawer.rotation_axis is None
    du, dv = -drawer.translation_axis[0], drawer.translation_axis[1]  # direction (-sin t, cos t), up to sign
    assert abs(du * math.sin(math.radians(PULL_DEG)) - dv * math.cos(math.radians(PULL_DEG))) < 1e-9
    assert not gt.frames[("door_clip", 60)].parts and not gt.frames[("drawer_clip", 5)].parts
    assert gt.frames[("drawer_clip", 120)].ignore_unmatched
    clips = read_realvideo_clips(tmp_path / "dev_annotations.json")
    assert clips[1].dropped_frames == (130,) and clips[1].frame_indices == (5, 20, 120)
    assert clips[0].video_path == tmp_path / "video" / "door_clip.mp4"


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.update(version=2), "version: only 1 is supported"),
    (lambda d: d["videos"][0]["frames"][0].pop("box"), r"videos\[0\]\.frames\[0\]\.box: expected a list of 4"),
    (lambda d: d["videos"][0]["frames"][1].update(box=[10, 10, 5, 50]), r"frames\[1\]\.box: expected x1 < x2"),
    (lambda d: d["videos"][0]["frames"][1].update(index=0), "frame 0 is annotated twice"),
    (lambda d: d["videos"][1].update(type="rolling"), r"videos\[1\]\.type: expected one of"),
    (lambda d: d["videos"][0]["frames"][0].update(box=[400, 100, 1300, 600]), "outside the 1280x720 image"),
])
def test_reader_errors_name_the_file_and_field(tmp_path: Path, change: Any, message: str) -> None:
    doc = _doc()
    change(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(EvalInputError, match=message) as info:
        load_ground_truth(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


# ------------------------------------------------------------------------------------------ scoring
def test_perfect_prediction_scores_ap_and_auroc_one(tmp_path: Path) -> None:
    gt = _write(tmp_path, _doc())
    report = evaluate_paths(_predict(tmp_path, gt, _perfect(gt)), gt)
    for kind in ("rotation", "translation"):
        assert report.ap.ap[kind]["bbox"] == pytest.approx(1.0)
        assert report.ap.ap[kind]["bbox+axis"] == pytest.approx(1.0)
    assert report.recognition.auroc == 1.0
    assert (report.recognition.positives, report.recognition.negatives) == (4, 2)
    assert report.ap.part_ap == pytest.approx(1.0)
    assert {c: (m.parts, m.bbox, m.axis, m.any_type) for c, m in report.per_clip.items()} == {
        "door_clip": (2, 2, 2, 2), "drawer_clip": (2, 2, 2, 2)}


def test_rotated_rotation_axis_fails_axis_level(tmp_path: Path) -> None:
    gt = _write(tmp_path, _doc())
    dets = _perfect(gt)
    part = load_ground_truth(gt).frames[("door_clip", 0)].parts[0]
    for f in (0, 10):
        dets[("door_clip", f)] = [_det(f, part, rot=_rotated(part.rotation_axis, 90.0))]  # horizontal line
    report = evaluate_paths(_predict(tmp_path, gt, dets), gt)
    assert report.ap.ap["rotation"]["bbox"] == pytest.approx(1.0)
    assert report.ap.ap["rotation"]["bbox+axis"] == 0.0
    assert report.ap.ap["translation"]["bbox+axis"] == pytest.approx(1.0)
    assert report.per_clip["door_clip"].axis == 0


@pytest.mark.parametrize(("off_deg", "hit"), [(10.0, True), (-10.0, True), (25.0, False), (-25.0, False),
                                              (180.0, True)])  # a line has no sign
def test_translation_direction_within_20_deg(tmp_path: Path, off_deg: float, hit: bool) -> None:
    gt = _write(tmp_path, _doc())
    dets = _perfect(gt)
    for f in (20, 120):
        part = load_ground_truth(gt).frames[("drawer_clip", f)].parts[0]
        dets[("drawer_clip", f)] = [_det(f, part, tra=_rotated(part.translation_axis, off_deg))]
    report = evaluate_paths(_predict(tmp_path, gt, dets), gt)
    assert report.ap.ap["translation"]["bbox"] == pytest.approx(1.0)
    assert report.ap.ap["translation"]["bbox+axis"] == pytest.approx(1.0 if hit else 0.0)
    tight = evaluate_paths(tmp_path / "pred", gt, EvalConfig(match=MatchConfig(direction_max_deg=5.0)))
    assert tight.ap.ap["translation"]["bbox+axis"] == pytest.approx(1.0 if off_deg == 180.0 else 0.0)


def test_rotation_ea_is_scored_at_640x480(tmp_path: Path) -> None:
    doc = _doc()
    for frame in doc["videos"][0]["frames"][:2]:
        frame["axis"] = [400.0, 150.0, 400.0, 580.0]  # a vertical hinge at x = 400 of the 1280x720 frame
    gt = _write(tmp_path, doc)
    dets = _perfect(gt)
    part = load_ground_truth(gt).frames[("door_clip", 0)].parts[0]
    # The same line through its midpoint (400, 359.5), tilted 30 deg: EA 0.44 at 1280x720 (fails) but the
    # 640x480 squash narrows the tilt to 23.4 deg, EA 0.55 (passes), as in the paper's 640x480 frames.
    tilt = math.radians(30.0)
    rot = line_params_from_points((400.0, 359.5), (400.0 + 100 * math.sin(tilt), 359.5 + 100 * math.cos(tilt)),
                                  part.center_px)
    for f in (0, 10):
        dets[("door_clip", f)] = [_det(f, part, rot=rot)]
    pred = _predict(tmp_path, gt, dets)
    assert evaluate_paths(pred, gt).ap.ap["rotation"]["bbox+axis"] == pytest.approx(1.0)
    native = evaluate_paths(pred, gt, EvalConfig(match=MatchConfig(ea_size_px=None)))
    assert native.ap.ap["rotation"]["bbox+axis"] == 0.0


def test_detection_of_the_unannotated_moving_part_is_no_false_positive(tmp_path: Path) -> None:
    gt = _write(tmp_path, _doc())
    truth = load_ground_truth(gt)
    other = (450.0, 20.0, 630.0, 120.0)  # the other drawer: no overlap with the annotated one
    # 120 is inside unannotated_motion: the extra detection is ignored. 20 is not: it is a false positive
    # ranked first (precision 0/1, then 1/2 and 2/3 at recall 1/2 and 1; the envelope gives 2/3 throughout).
    for frame, expected in ((120, 1.0), (20, 2 / 3)):
        dets = _perfect(gt)
        part = truth.frames[("drawer_clip", frame)].parts[0]
        dets[("drawer_clip", frame)] = [_det(frame, part), _det(frame, part, box=other, score=0.95)]
        report = evaluate_paths(_predict(tmp_path / str(frame), gt, dets), gt)
        assert report.ap.ap["translation"]["bbox"] == pytest.approx(expected), frame


def test_match_config_rejects_bad_options() -> None:
    with pytest.raises(ValueError, match="direction_max_deg"):
        MatchConfig(direction_max_deg=120.0)
    with pytest.raises(ValueError, match="ea_size_px"):
        MatchConfig(ea_size_px=(640, 0))


# ------------------------------------------------------------------------------------------ DoorDetect
def _doordetect(tmp_path: Path) -> Path:
    root = tmp_path / "doordetect"
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    labels = {"aaaa": ["0 0.5 0.5 0.5 0.8", "1 0.7 0.5 0.05 0.1", "3 0.1 0.5 0.3 0.9"],  # door, handle, fridge
              "bbbb": ["2 0.25 0.25 0.5 0.5", "2 0.9 0.9 0.4 0.4"],  # the second is cut at the border
              "cccc": ["1 0.5 0.5 0.1 0.1"]}  # a handle only: no part
    for name, lines in labels.items():
        cv2.imwrite(str(root / "images" / f"{name}.jpg"), np.full((60, 80, 3), 128, np.uint8))
        (root / "labels" / f"{name}.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    cv2.imwrite(str(root / "images" / "dddd.jpg"), np.zeros((60, 80, 3), np.uint8))
    (root / "dev.txt").write_text("aaaa\nbbbb\ncccc\n", encoding="utf-8")
    (root / "train.txt").write_text("dddd\n", encoding="utf-8")
    return root


def test_doordetect_reader_keeps_part_classes_in_pixels(tmp_path: Path) -> None:
    root = _doordetect(tmp_path)
    gt = load_ground_truth(root)  # the folder stands for its dev split
    assert gt.format == "doordetect" and sorted(gt.frames) == [("aaaa", 0), ("bbbb", 0), ("cccc", 0)]
    door, fridge = gt.frames[("aaaa", 0)].parts
    assert door.kind == fridge.kind == "part"
    assert door.box_xyxy_px == pytest.approx((20.0, 6.0, 60.0, 54.0))  # 80x60 image
    assert fridge.box_xyxy_px == pytest.approx((0.0, 3.0, 20.0, 57.0))  # x1 = -4 clipped to 0
    assert gt.frames[("bbbb", 0)].parts[1].box_xyxy_px == pytest.approx((56.0, 42.0, 80.0, 60.0))
    assert not gt.frames[("cccc", 0)].parts
    assert sorted(load_ground_truth(root / "train.txt").frames) == [("dddd", 0)]
    counts = {im.name: im.class_counts for im in read_doordetect_images(root / "dev.txt")}
    assert counts["aaaa"] == {0: 1, 1: 1, 3: 1}


def test_doordetect_bad_label_line_is_an_error_naming_the_file(tmp_path: Path) -> None:
    root = _doordetect(tmp_path)
    (root / "labels" / "bbbb.txt").write_text("7 0.5 0.5 0.1 0.1\n", encoding="utf-8")
    with pytest.raises(EvalInputError, match=r"bbbb\.txt: line 1: class 7 is not one of"):
        load_ground_truth(root)


def test_doordetect_part_ap_is_class_agnostic(tmp_path: Path) -> None:
    root = _doordetect(tmp_path)
    gt = load_ground_truth(root)

    def results(extra_score: float) -> dict[str, VideoResult]:
        out = {}
        for (name, _), frame in gt.frames.items():
            dets = [FrameDetection(frame_index=0, box_xyxy_px=p.box_xyxy_px, score=0.9 - 0.1 * i,
                                   kind="rotation" if i % 2 else "translation")  # the label does not matter
                    for i, p in enumerate(frame.parts)]
            dets.append(FrameDetection(frame_index=0, box_xyxy_px=(30.0, 20.0, 34.0, 24.0), score=extra_score,
                                       kind="rotation"))  # matches nothing
            out[name] = video(str(root / "images" / f"{name}.jpg"), [dets], [0], width=80, height=60)
        return out

    low = evaluate_paths(save_predictions(tmp_path / "low", results(0.04)), root)  # below 0.05: not counted
    assert low.ap.part_ap == pytest.approx(1.0) and low.ap.part_npos == 4 and low.ap.part_detections == 4
    assert low.ap.ap["rotation"]["bbox"] is None  # no typed ground truth
    high = evaluate_paths(save_predictions(tmp_path / "high", results(0.95)), root)
    # 3 false positives first, then the 4 parts: precision 4/7 at every recall step after the envelope.
    assert high.ap.part_ap == pytest.approx(4 / 7) and high.ap.part_detections == 7


# ------------------------------------------------------------------------------------------ the shared data
def test_shared_dev_sets_have_the_documented_counts(shared_data: Path) -> None:
    gt = load_ground_truth(shared_data / "realvideo_dev.json")
    frames = list(gt.frames.values())
    assert len(gt.clips()) == 8
    assert (sum(f.positive for f in frames), sum(not f.positive for f in frames)) == (72, 24)
    assert sum(p.kind == "rotation" for f in frames for p in f.parts) == 45
    for clip in read_realvideo_clips(shared_data / "realvideo_dev.json"):
        assert clip.video_path.is_file()
    images = read_doordetect_images(shared_data / "doordetect" / "dev.txt")
    assert len(images) == 209
    totals = {k: sum(im.class_counts.get(k, 0) for im in images) for k in (0, 2, 3)}
    assert totals == {0: 96, 2: 613, 3: 143}
    assert sum(len(im.frame.parts) for im in images) == 96 + 613 + 143
