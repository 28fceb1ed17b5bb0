"""EA-score, VOC AP and AUROC: the spec's reference vectors (2.5, 6.3, 6.5, 10) and loop references."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.datasets.cached_set import parse_cached_set
from arti3d.eval.ea_score import ea_score, gt_segment, pred_segment, segment_angle_rad
from arti3d.eval.ground_truth import GtPart, gt_part_from_annotation
from arti3d.eval.recognition import auroc, recognition
from arti3d.eval.voc_ap import precision_recall, voc_ap
from tests.eval.factories import det, official_ann
from tests.tolerances import SPEC_PRINTED_ATOL


def _official_part(ann: dict) -> GtPart:
    record = parse_cached_set({"data": [{"file_name": "c_5.png", "annotations": [ann]}]}, "ann").records[0]
    return gt_part_from_annotation(record.annotations[0], camera_normals=False)


def test_ea_reference_vector_spec_2_5() -> None:
    s = ea_score((122, 0, 138, 479), (118, 0, 132, 479))
    np.testing.assert_allclose([s.ea, s.sa, s.se], [0.979215, 0.994696, 0.984436], atol=5e-7)
    assert math.isclose(s.ea, s.sa * s.se, rel_tol=1e-15)


def test_ea_reference_end_to_end_from_annotation_and_prediction() -> None:
    # GT box (100, 50, 300, 400), annotated axis (120, 60)-(130, 390); prediction t = 178 deg, q = 0.70.
    part = _official_part(official_ann())
    np.testing.assert_allclose(part.official_rotation_axis, [0.0302891, -0.9995412, 0.7496559],
                               atol=SPEC_PRINTED_ATOL)
    assert gt_segment(part, "official", 640, 480) == (118, 0, 132, 479)
    t = math.radians(178.0)
    pred = det(rot=(math.sin(t), math.cos(t), 70.0))
    seg = pred_segment(pred, "rotation", "official", 640, 480)
    assert seg == (122, 0, 138, 479)
    assert round(ea_score(seg, gt_segment(part, "official", 640, 480)).ea, 6) == 0.979215


def test_ea_strict_lines_are_exact_and_close_to_official() -> None:
    part = _official_part(official_ann())
    g = gt_segment(part, "strict", 640, 480)
    assert g is not None
    # The exact line through (120, 60) and (130, 390) meets y = 0 at x = 120 - 60 / 33 and y = 479 at
    # x = 120 + 419 / 33 (endpoint order follows the line direction).
    ends = sorted([(g[1], g[0]), (g[3], g[2])])
    np.testing.assert_allclose(ends, [(0, 120 - 60 / 33), (479, 120 + 419 / 33)], atol=1e-9)
    # The official segment differs by integer truncation (< 1 px per end): EA within 0.5 %.
    assert abs(ea_score(g, (118, 0, 132, 479)).ea - 1.0) < 5e-3


def test_ea_degenerate_prediction_and_perpendicular() -> None:
    assert ea_score((5, 5, 5, 5), (0, 0, 10, 10)).ea == 0.0
    # Perpendicular lines through the same midpoint: S_A = 0.
    assert ea_score((0, 240, 639, 240), (319.5, 0, 319.5, 479)).ea == 0.0
    # 60 degrees apart: S_A = (1 - 60 / 90)^2 = 1 / 9 < 0.5.
    a = math.radians(60)
    s = ea_score((0, 0, 100, 0), (0, 0, 100 * math.cos(a), 100 * math.sin(a)))
    np.testing.assert_allclose(s.sa, 1 / 9, atol=1e-12)


def test_segment_angle_range() -> None:
    assert segment_angle_rad((3, 0, 3, 10)) == -math.pi / 2
    for seg in [(0, 0, 1, 1), (0, 0, 1, -1), (5, 5, -5, 6)]:
        assert -math.pi / 2 <= segment_angle_rad(seg) < math.pi / 2


def test_voc_ap_reference_vector_spec_6_5() -> None:
    assert round(voc_ap([0.9, 0.8, 0.7], [1, 0, 1], 4), 6) == 0.416667
    np.testing.assert_allclose(voc_ap([0.9, 0.8, 0.7], [1, 0, 1], 4), 0.25 + 0.25 * 2 / 3, rtol=0, atol=1e-15)


def test_voc_ap_edge_cases() -> None:
    assert voc_ap([], [], 3) == 0.0
    assert voc_ap([0.5, 0.4], [0, 0], 2) == 0.0
    assert voc_ap([0.5, 0.4], [1, 1], 2) == 1.0
    # Ties keep the input order (stable): a TP listed before an FP of the same score gives AP 1, after it 1/2.
    assert voc_ap([0.5, 0.5], [1, 0], 1) == 1.0
    assert voc_ap([0.5, 0.5], [0, 1], 1) == 0.5


def _voc_ap_loop(scores: list[float], tp: list[bool], npos: int) -> float:
    """Slow reference: precision envelope evaluated at each recall step, as in the VOC devkit."""
    order = sorted(range(len(scores)), key=lambda i: -scores[i])  # Python's sort is stable
    ntp = nfp = 0
    points = []
    for i in order:
        ntp += tp[i]
        nfp += not tp[i]
        points.append((ntp / npos, ntp / (ntp + nfp)))
    ap, prev_rec = 0.0, 0.0
    for k, (rec, _) in enumerate(points):
        if rec != prev_rec:
            ap += (rec - prev_rec) * max(p for _, p in points[k:])
            prev_rec = rec
    return ap


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.booleans()), max_size=25), st.integers(1, 30))
def test_voc_ap_matches_loop_reference(items: list[tuple[int, bool]], extra_pos: int) -> None:
    scores = [s / 5 for s, _ in items]
    tp = [t for _, t in items]
    npos = sum(tp) + extra_pos
    np.testing.assert_allclose(voc_ap(scores, tp, npos), _voc_ap_loop(scores, tp, npos), atol=1e-12)
    if items:
        prec, rec = precision_recall(scores, tp, npos)
        assert np.all(np.diff(rec) >= 0) and np.all((prec >= 0) & (prec <= 1))


def _auroc_pairs(labels: list[bool], scores: list[float]) -> float:
    pos = [s for s, y in zip(scores, labels, strict=True) if y]
    neg = [s for s, y in zip(scores, labels, strict=True) if not y]
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.integers(0, 6)), min_size=2, max_size=30))
def test_auroc_matches_pairwise_count(items: list[tuple[bool, int]]) -> None:
    labels = [y for y, _ in items]
    scores = [s / 6 for _, s in items]
    got = auroc(labels, scores)
    if all(labels) or not any(labels):
        assert got is None
    else:
        assert got is not None
        np.testing.assert_allclose(got, _auroc_pairs(labels, scores), atol=1e-12)


def test_recognition_single_class_and_accuracy() -> None:
    r = recognition([True, True], [0.99, 0.2])
    assert r.auroc is None and r.accuracy == 0.5
    official = recognition([True, True], [0.99, 0.2], official=True)
    assert official.auroc == -1.0 and official.accuracy == -1.0
    both = recognition([True, False, False], [0.96, 0.97, 0.1])
    assert both.auroc == 0.5 and math.isclose(both.accuracy, 2 / 3)  # type: ignore[arg-type]
