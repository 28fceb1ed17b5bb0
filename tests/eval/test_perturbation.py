"""Perturbation checks: ground truth against itself is perfect; breaking one quantity breaks exactly the
levels that measure it; shuffled scores make recognition chance-level."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from arti3d.eval import LEVELS, EvalConfig, EvalReport, PredictionSet, evaluate
from arti3d.eval.ground_truth import ground_truth_from_results
from arti3d.results import FrameDetection, VideoResult
from tests.eval.factories import det, random_dataset, video


def run(gt: dict[str, VideoResult], pred: dict[str, VideoResult], protocol: str) -> EvalReport:
    preds = PredictionSet(results=pred, paths={c: Path(c) / "result.json" for c in pred})
    return evaluate(preds, ground_truth_from_results(gt), EvalConfig(protocol=protocol))  # type: ignore[arg-type]


def perturb(data: dict[str, VideoResult], fn) -> dict[str, VideoResult]:  # type: ignore[no-untyped-def]
    return {c: dataclasses.replace(r, detections=tuple(tuple(fn(d) for d in ds) for ds in r.detections))
            for c, r in data.items()}


def rotate_axes(d: FrameDetection, angle_rad: float = math.radians(60)) -> FrameDetection:
    def turn(s: float, c: float) -> tuple[float, float]:
        t = math.atan2(s, c) + angle_rad
        return (math.sin(t), math.cos(t))

    rot = None if d.rotation_axis is None else (*turn(*d.rotation_axis[:2]), d.rotation_axis[2])
    tra = None if d.translation_axis is None else turn(*d.translation_axis)
    return dataclasses.replace(d, rotation_axis=rot, translation_axis=tra)  # type: ignore[arg-type]


def tilt_normal(d: FrameDetection, angle_rad: float = math.radians(45)) -> FrameDetection:
    n = np.asarray(d.plane_normal)
    u = np.cross(n, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    m = math.cos(angle_rad) * n + math.sin(angle_rad) * u
    return dataclasses.replace(d, plane_normal=tuple(float(x) for x in m))  # type: ignore[arg-type]


@pytest.fixture(params=["strict", "official"])
def protocol(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def data(rng: np.random.Generator, protocol: str) -> dict[str, VideoResult]:
    out = random_dataset(rng, n_pos=30, n_neg=20, frames=6)
    if protocol == "official":
        # The authors' unclamped float32 arccos turns about 7 % of *identical* random normals into NaN
        # (tested in test_official_identical_normals_can_fail); fronto-parallel normals are exact.
        out = perturb(out, lambda d: dataclasses.replace(d, plane_normal=(0.0, 0.0, 1.0)))
    return out


def test_ground_truth_against_itself_is_perfect(data: dict[str, VideoResult], protocol: str) -> None:
    report = run(data, data, protocol)
    assert report.recognition.auroc == 1.0
    for kind in ("rotation", "translation"):
        assert report.ap.npos[kind] == 15 * 6
        for level in LEVELS:
            assert report.ap.ap[kind][level] == pytest.approx(1.0, abs=1e-12), (kind, level)


def test_axes_rotated_by_60_deg_fail_the_axis_levels_only(data: dict[str, VideoResult], protocol: str) -> None:
    report = run(data, perturb(data, rotate_axes), protocol)
    for kind in ("rotation", "translation"):
        ap = report.ap.ap[kind]
        assert ap["bbox"] == pytest.approx(1.0) and ap["bbox+normal"] == pytest.approx(1.0)
        assert ap["bbox+axis"] == 0.0 and ap["bbox+axis+normal"] == 0.0
        assert report.ap.box_tp_ea_mean[kind] < 1 / 9 + 1e-9  # S_A = (1 - 60/90)^2 bounds EA


def test_normals_tilted_by_45_deg_fail_the_normal_levels_only(data: dict[str, VideoResult], protocol: str) -> None:
    report = run(data, perturb(data, tilt_normal), protocol)
    for kind in ("rotation", "translation"):
        ap = report.ap.ap[kind]
        assert ap["bbox"] == pytest.approx(1.0) and ap["bbox+axis"] == pytest.approx(1.0)
        assert ap["bbox+normal"] == 0.0 and ap["bbox+axis+normal"] == 0.0
        assert report.ap.box_tp_normal_deg_median[kind] == pytest.approx(45.0, abs=1e-4)  # official: float32


@pytest.mark.parametrize("protocol", ["strict"])
def test_shuffled_scores_make_recognition_chance_level(data: dict[str, VideoResult],
                                                       rng: np.random.Generator) -> None:
    # One detection in every frame: true parts score in [0.5, 1], spurious ones on negatives in [0, 0.5).
    def scored(d: FrameDetection) -> FrameDetection:
        return dataclasses.replace(d, score=float(rng.uniform(0.5, 1.0)))

    pred = perturb(data, scored)
    pred = {c: r if r.detections[0] else dataclasses.replace(
        r, detections=tuple((det(i, (10, 10, 60, 60), score=float(rng.uniform(0.0, 0.5))),) for i in range(6)))
        for c, r in pred.items()}
    assert run(data, pred, "strict").recognition.auroc == 1.0
    scores = rng.permutation([d.score for r in pred.values() for ds in r.detections for d in ds])
    it = iter(scores)
    shuffled = perturb(pred, lambda d: dataclasses.replace(d, score=float(next(it))))
    auc = run(data, shuffled, "strict").recognition.auroc
    # 180 positive and 120 negative frames: the null AUROC has sd sqrt(301 / (12 * 180 * 120)) = 0.034;
    # 0.15 is more than 4 sd, yet far below the perfect 1.0 before shuffling.
    assert auc is not None and abs(auc - 0.5) < 0.15


def test_official_identical_normals_can_fail() -> None:
    n = (-0.2571620882174417, -0.16504228742281454, 0.9521705224096625)  # float32 self-dot rounds above 1
    gt = {"c": video("c.mp4", [[det(0, (0, 0, 100, 100), normal=n)]])}
    strict = run(gt, gt, "strict").ap.ap["rotation"]
    official = run(gt, gt, "official").ap.ap["rotation"]
    assert strict["bbox+normal"] == 1.0
    assert official["bbox"] == 1.0 and official["bbox+normal"] == 0.0
