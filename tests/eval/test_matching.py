"""Articulation AP, hand-computed: several parts per frame, ties, empty predictions / ground truth,
and each documented quirk of the official protocol against the strict one."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.eval import EvalConfig, EvalReport, PredictionSet, evaluate
from arti3d.eval.ground_truth import ground_truth_from_results
from arti3d.results import VideoResult
from tests.eval.factories import det, video

A = (0.0, 0.0, 100.0, 100.0)
B = (200.0, 200.0, 300.0, 300.0)
FAR = (400.0, 400.0, 450.0, 450.0)


def run(gt: dict[str, VideoResult], pred: dict[str, VideoResult], protocol: str = "strict") -> EvalReport:
    preds = PredictionSet(results=pred, paths={c: Path(c) / "result.json" for c in pred})
    return evaluate(preds, ground_truth_from_results(gt), EvalConfig(protocol=protocol))  # type: ignore[arg-type]


def levels(report: EvalReport, kind: str = "rotation") -> list[float | None]:
    return [report.ap.ap[kind][lv] for lv in ("bbox", "bbox+axis", "bbox+normal", "bbox+axis+normal")]


@pytest.mark.parametrize("protocol", ["strict", "official"])
def test_two_parts_in_one_frame_with_a_duplicate(protocol: str) -> None:
    gt = {"c": video("c.mp4", [[det(0, A), det(0, B)]])}
    pred = {"c": video("c.mp4", [[det(0, A, score=0.9), det(0, A, score=0.8), det(0, B, score=0.7)]])}
    # TP, FP (duplicate), TP with npos 2: AP = 0.5 * 1 + 0.5 * 2/3.
    for value in levels(run(gt, pred, protocol)):
        assert value == pytest.approx(0.5 + 0.5 * 2 / 3, abs=1e-12)


def test_wrong_type_is_a_false_positive_of_its_own_type() -> None:
    gt = {"c": video("c.mp4", [[det(0, A), det(0, B, kind="translation")]])}
    pred = {"c": video("c.mp4", [[det(0, A, kind="translation", score=0.9), det(0, B, kind="translation", score=0.6)]])}
    report = run(gt, pred)
    assert report.ap.ap["rotation"]["bbox"] == 0.0  # the rotation part was never detected as rotation
    assert report.ap.ap["translation"]["bbox"] == pytest.approx(0.5)  # FP at 0.9, then TP: P = 1/2 at R = 1
    assert report.ap.detections == {"rotation": 0, "translation": 2}


def test_ties_keep_the_input_order() -> None:
    gt = {"c": video("c.mp4", [[det(0, A)]])}
    fp_first = {"c": video("c.mp4", [[det(0, FAR, score=0.5), det(0, A, score=0.5)]])}
    tp_first = {"c": video("c.mp4", [[det(0, A, score=0.5), det(0, FAR, score=0.5)]])}
    assert run(gt, fp_first).ap.ap["rotation"]["bbox"] == pytest.approx(0.5)
    assert run(gt, tp_first).ap.ap["rotation"]["bbox"] == pytest.approx(1.0)


@pytest.mark.parametrize("protocol", ["strict", "official"])
def test_empty_predictions(protocol: str) -> None:
    gt = {"p": video("p.mp4", [[det(0, A)], [det(1, B, kind="translation")]]), "n": video("n.mp4", [[], []])}
    pred = {"p": video("p.mp4", [[], []]), "n": video("n.mp4", [[], []])}
    report = run(gt, pred, protocol)
    assert levels(report) == [0.0] * 4 and levels(report, "translation") == [0.0] * 4
    assert report.recognition.auroc == 0.5  # every frame scores 0
    assert report.ap.npos == {"rotation": 1, "translation": 1}


def test_empty_ground_truth() -> None:
    gt = {"n": video("n.mp4", [[], []])}
    pred = {"n": video("n.mp4", [[det(0, A, score=0.3)], []])}
    strict = run(gt, pred)
    assert levels(strict) == [None] * 4 and strict.recognition.auroc is None
    assert strict.ap.detections["rotation"] == 1  # counted (as a false positive) even without ground truth
    official = run(gt, pred, "official")
    assert official.recognition.auroc == -1.0 and official.ap.detections["rotation"] == 0
    assert official.official_keys() == {}


def test_official_ignores_detections_with_iou_at_most_0_7() -> None:
    gt = {"c": video("c.mp4", [[det(0, A)]])}
    pred = {"c": video("c.mp4", [[det(0, (0, 0, 100, 60))]])}  # IoU 0.6
    assert run(gt, pred).ap.ap["rotation"]["bbox"] == 1.0
    official = run(gt, pred, "official")
    assert official.ap.ap["rotation"]["bbox"] == 0.0 and official.ap.detections["rotation"] == 0


def test_official_never_counts_detections_on_negative_frames() -> None:
    gt = {"c": video("c.mp4", [[det(0, A)], []])}
    pred = {"c": video("c.mp4", [[det(0, A, score=0.5)], [det(1, A, score=0.9)]])}
    assert run(gt, pred).ap.ap["rotation"]["bbox"] == pytest.approx(0.5)
    assert run(gt, pred, "official").ap.ap["rotation"]["bbox"] == 1.0


def test_official_npos_counts_the_whole_split() -> None:
    gt = {"c1": video("c1.mp4", [[det(0, A)]]), "c2": video("c2.mp4", [[det(0, A)]])}
    pred = {"c1": video("c1.mp4", [[det(0, A)]])}
    strict = run(gt, pred)
    assert strict.ap.ap["rotation"]["bbox"] == 1.0 and strict.ap.npos["rotation"] == 1
    assert strict.coverage.missing_clips == 1
    official = run(gt, pred, "official")
    assert official.ap.ap["rotation"]["bbox"] == 0.5 and official.ap.npos["rotation"] == 2


def test_official_takes_the_normal_from_the_wrong_detection() -> None:
    gt = {"c": video("c.mp4", [[det(0, A, normal=(0.0, 0.0, 1.0))]])}
    # Input order: the good detection first, then a confident one far away with a sideways normal.
    pred = {"c": video("c.mp4", [[det(0, A, score=0.5, normal=(0.0, 0.0, 1.0)),
                                  det(0, FAR, score=0.9, normal=(1.0, 0.0, 0.0))]])}
    assert levels(run(gt, pred, "official")) == [1.0, 1.0, 0.0, 0.0]
    assert levels(run(gt, pred)) == [pytest.approx(0.5)] * 4  # FP at 0.9, then the TP with its own normal


def test_official_degenerate_translation_segment_zeroes_the_rotation_ea() -> None:
    box = (-10.0, -10.0, 10.0, 10.0)  # centre (0, 0): a 45 deg line through it touches the image at (0, 0) only
    r = math.sqrt(0.5)
    gt = {"c": video("c.mp4", [[det(0, box, rot=(0.0, 1.0, 5.0))]])}
    pred = {"c": video("c.mp4", [[det(0, box, rot=(0.0, 1.0, 5.0), tra=(r, r))]])}
    assert levels(run(gt, pred, "official"))[:2] == [1.0, 0.0]
    assert levels(run(gt, pred))[:2] == [1.0, 1.0]


@pytest.mark.parametrize("protocol", ["strict", "official"])
def test_missing_normals_fail_the_normal_levels(protocol: str) -> None:
    gt = {"c": video("c.mp4", [[det(0, A, normal=None)]])}
    pred = {"c": video("c.mp4", [[det(0, A)]])}
    assert levels(run(gt, pred, protocol)) == [1.0, 1.0, 0.0, 0.0]


def test_missing_predicted_axis_fails_the_axis_levels() -> None:
    gt = {"c": video("c.mp4", [[det(0, A, kind="translation")]])}
    no_axis = dataclasses.replace(det(0, A, kind="translation"), translation_axis=None)
    pred = {"c": video("c.mp4", [[no_axis]])}
    report = run(gt, pred)
    assert levels(report, "translation") == [1.0, 0.0, 1.0, 0.0]


def test_identical_boxes_with_different_axes_are_matched_coco_style() -> None:
    vertical, horizontal = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)  # (sin t, cos t, offset_px) through the centre
    gt = {"c": video("c.mp4", [[det(0, A, rot=vertical), det(0, A, rot=horizontal)]])}
    assert levels(run(gt, gt)) == [pytest.approx(1.0)] * 4
    # Both detections hold the box; the first (more confident) holds the *second* part's axis.
    pred = {"c": video("c.mp4", [[det(0, A, rot=horizontal, score=0.9), det(0, A, rot=vertical, score=0.8)]])}
    report = run(gt, pred)
    assert report.ap.ap["rotation"]["bbox"] == pytest.approx(1.0)
    # +axis: 0.9 is judged against part 1 (best free IoU, first on ties) and fails; 0.8 then takes part 1.
    # FP, TP with npos 2: precision 1/2 at recall 1/2 -> AP 0.25.
    assert report.ap.ap["rotation"]["bbox+axis"] == pytest.approx(0.25)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 3), st.sampled_from(["rotation", "translation"]),
                                   st.floats(0, 6.28)), max_size=4), min_size=1, max_size=5))
def test_truth_against_itself_is_perfect_with_any_parts_per_frame(frames: list[list[tuple]]) -> None:
    per_frame = [[det(0, (40.0 * x, 30.0 * y, 40.0 * x + 120, 30.0 * y + 150), kind=kind,
                      rot=(math.sin(t), math.cos(t), 10.0) if kind == "rotation" else None,
                      tra=(math.sin(t), math.cos(t)) if kind == "translation" else None)
                  for x, y, kind, t in parts] for parts in frames]
    gt = {"c": video("c.mp4", per_frame)}
    report = run(gt, gt)
    for kind in ("rotation", "translation"):
        n = sum(p[2] == kind for parts in frames for p in parts)
        assert report.ap.npos[kind] == n
        for value in levels(report, kind):
            assert value is None if n == 0 else value == pytest.approx(1.0, abs=1e-12)
