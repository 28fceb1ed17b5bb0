"""The official protocol against a second, matrix-based implementation written from the spec text
(section 6.4 steps 1-7, the authors' loop structure), on random frames with near-duplicate detections."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.eval import LEVELS, EvalConfig, PredictionSet, evaluate
from arti3d.eval.ea_score import ea_score
from arti3d.eval.ground_truth import ground_truth_from_results
from arti3d.geometry.axis2d import decode_axis_official
from arti3d.geometry.boxes import box_iou
from arti3d.results import FrameDetection
from tests.eval.factories import det, video
from tests.eval.test_scores import _voc_ap_loop

KINDS = ("rotation", "translation")


def _seg(s: float, c: float, q: float, box: tuple[float, ...]) -> tuple[int, int, int, int]:
    return decode_axis_official(s, c, q, ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2))


def _reference_unit(dets: list[FrameDetection], gt: FrameDetection, out: dict) -> None:  # type: ignore[type-arg]
    n = len(dets)
    g_rot = _seg(gt.rotation_axis[0], gt.rotation_axis[1], gt.rotation_axis[2] / 100, gt.box_xyxy_px) \
        if gt.rotation_axis else None
    g_tra = _seg(*gt.translation_axis, 0.0, gt.box_xyxy_px) if gt.translation_axis else None
    rot_ea, tra_ea = np.zeros(n), np.zeros(n)
    for p, d in enumerate(dets):  # rotation loop first, then translation (which may zero rot_ea)
        seg = _seg(d.rotation_axis[0], d.rotation_axis[1], d.rotation_axis[2] / 100, d.box_xyxy_px)
        rot_ea[p] = 0.0 if seg[:2] == seg[2:] or g_rot is None else ea_score(seg, g_rot).ea
    for p, d in enumerate(dets):
        seg = _seg(*d.translation_axis, 0.0, d.box_xyxy_px)
        if seg[:2] == seg[2:]:
            rot_ea[p] = 0.0
        elif g_tra is not None:
            tra_ea[p] = ea_score(seg, g_tra).ea
    iou = box_iou([d.box_xyxy_px for d in dets], [gt.box_xyxy_px])[:, 0]
    normals = np.array([d.plane_normal for d in dets], dtype=np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    g_n = np.array(gt.plane_normal, dtype=np.float32)
    order = np.argsort(-np.array([d.score for d in dets]), kind="stable")
    covered: dict[str, list[int]] = {m: [] for m in LEVELS}
    for pred_id in range(n):
        i = order[pred_id]
        if not iou[i] > 0.7:
            continue
        ea = rot_ea[i] if gt.kind == "rotation" else tra_ea[i]
        with np.errstate(invalid="ignore"):
            nerr = math.degrees(float(np.arccos(np.dot(normals[pred_id], g_n))))
        for m in LEVELS:
            tp = dets[i].kind == gt.kind and iou[i] > 0.5 and 0 not in covered[m]
            if "axis" in m:
                tp = tp and ea > 0.5
            if "normal" in m:
                tp = tp and nerr < 30
            if tp:
                covered[m].append(0)
            out[(dets[i].kind, m)].append((dets[i].score, bool(tp)))


def _random_detection(rng: np.random.Generator, box: np.ndarray, frame: int) -> FrameDetection:
    kind = KINDS[int(rng.integers(2))]
    jitter = rng.normal(scale=rng.choice([2.0, 15.0]), size=4)
    x1, y1, x2, y2 = (box + jitter).tolist()
    t = float(rng.choice([0.0, rng.uniform(0, 2 * math.pi)]))
    n = rng.normal(size=3)
    n[2] = abs(n[2]) + 1.5
    return det(frame, (min(x1, x2), min(y1, y2), max(x1, x2), max(y1, y2)), kind=kind,
               score=float(rng.choice([0.5, 0.7, rng.uniform()])),
               rot=(math.sin(t), math.cos(t), float(rng.uniform(0, 80))), tra=(math.sin(t), math.cos(t)),
               normal=tuple(float(v) for v in n / np.linalg.norm(n)))  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_official_matches_matrix_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    gt_frames, pred_frames = [], []
    for f in range(8):
        if rng.uniform() < 0.25:
            gt_frames.append([])
        else:
            box = np.array([rng.uniform(0, 300), rng.uniform(0, 200), 0, 0])
            box[2:] = box[:2] + rng.uniform(60, 300, size=2)
            g = _random_detection(rng, box, f)
            gt_frames.append([g])
        ref_box = np.array(gt_frames[-1][0].box_xyxy_px) if gt_frames[-1] else np.array([50, 50, 200, 200.0])
        pred_frames.append([_random_detection(rng, ref_box, f) for _ in range(int(rng.integers(0, 5)))])
    gt = {"c": video("c.mp4", gt_frames)}
    pred = {"c": video("c.mp4", pred_frames)}
    report = evaluate(PredictionSet(results=pred, paths={"c": Path("c")}), ground_truth_from_results(gt),
                      EvalConfig(protocol="official"))
    out: dict = {(k, m): [] for k in KINDS for m in LEVELS}  # type: ignore[type-arg]
    for g, ds in zip(gt["c"].detections, pred["c"].detections, strict=True):
        if g and ds:
            _reference_unit(list(ds), g[0], out)
    for kind in KINDS:
        npos = sum(g.kind == kind for frame in gt["c"].detections for g in frame)
        for m in LEVELS:
            got = report.ap.ap[kind][m]
            if npos == 0:
                assert got is None
                continue
            items = out[(kind, m)]
            want = _voc_ap_loop([s for s, _ in items], [t for _, t in items], npos) if items else 0.0
            assert got is not None and abs(got - want) < 1e-12, (kind, m, got, want)
