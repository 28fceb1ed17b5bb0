"""3D metrics against exact synthetic ground truth: zero for the truth itself, hand-computed values for
known perturbations, sign conventions aligned, misses and type errors counted."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from arti3d.eval.metrics3d import metrics_3d
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.plane import Plane
from arti3d.results import Articulation, Track, VideoResult
from tests.eval.factories import articulation, det, video

FRAMES = list(range(10))
ANGLES = [5.0 * k for k in FRAMES]
AXIS = Axis3D.from_point_direction((-0.3, 0.0, 2.0), (0.0, 1.0, 0.0))  # vertical hinge 2 m away
BOX = (200.0, 100.0, 400.0, 400.0)


def clip(art: Articulation | None, box: tuple[float, float, float, float] = BOX, source: str = "c.mp4") -> VideoResult:
    frames = [[det(f, box, normal=(0.0, 0.0, 1.0), offset_m=2.0)] for f in FRAMES]
    if art is None:
        return video(source, frames)
    track = Track(track_id=art.track_id, kind=art.kind, frames=tuple(FRAMES), detection_indices=(0,) * len(FRAMES))
    return video(source, frames, tracks=(track,), articulations=(art,))


def gt_rotation() -> Articulation:
    return articulation("rotation", AXIS, FRAMES, ANGLES, moving=(2, 9), plane=Plane.from_normal_offset((0, 0, 1), 2))


def summary_of(gt: VideoResult, pred: VideoResult) -> dict:
    return metrics_3d([("c", gt, pred)]).summary


def test_truth_against_itself() -> None:
    gt = clip(gt_rotation())
    s = summary_of(gt, gt)
    rot = s["rotation"]
    assert s["type_accuracy"] == 1.0 and s["n_matched"] == 1 and s["false_articulations"] == 0
    for key in ("axis_direction_deg", "axis_position_m", "angle_rmse_deg"):
        assert rot[key]["mean"] == pytest.approx(0.0, abs=1e-6) and rot[key]["n"] == 1
    assert rot["axis_direction_deg"]["within_5deg"] == 1.0 and rot["axis_position_m"]["within_0.05m"] == 1.0
    assert rot["moving_iou"]["mean"] == 1.0


def test_reversed_axis_with_negated_angles_and_another_reference_is_the_same_motion() -> None:
    gt = clip(gt_rotation())
    pred = clip(articulation("rotation", AXIS.reversed(), FRAMES, [10.0 - a for a in ANGLES], moving=(2, 9)))
    rot = summary_of(gt, pred)["rotation"]
    assert rot["axis_direction_deg"]["mean"] == pytest.approx(0.0, abs=1e-6)
    assert rot["angle_rmse_deg"]["mean"] == pytest.approx(0.0, abs=1e-9)


def test_known_errors() -> None:
    gt = clip(gt_rotation())
    tilt = math.radians(7.0)
    shifted = Axis3D.from_point_direction((-0.22, 0.0, 2.0), (0.0, math.cos(tilt), math.sin(tilt)))
    pred = clip(articulation("rotation", shifted, FRAMES, [1.2 * a for a in ANGLES], moving=(4, 9)))
    rot = summary_of(gt, pred)["rotation"]
    assert rot["axis_direction_deg"]["mean"] == pytest.approx(7.0, abs=1e-9)
    assert rot["axis_direction_deg"]["within_5deg"] == 0.0 and rot["axis_direction_deg"]["within_10deg"] == 1.0
    # The predicted line is 0.08 m off in x everywhere; its tilt about x through y = 0 adds a z offset of
    # |y| tan(7 deg) at height y. Near-part points: y from the lifted box rows 100 and 400 at z = 2 m.
    f, cy = 571.623718, 239.5
    ys = np.linspace(2.0 * (100 - cy) / f, 2.0 * (400 - cy) / f, 11)
    # Distance from (-0.3, y, 2) to the line through (-0.22, 0, 2) with direction (0, cos, sin).
    q = np.stack([-0.08 * np.ones_like(ys), ys, np.zeros_like(ys)], axis=1)
    d = np.array([0.0, math.cos(tilt), math.sin(tilt)])
    expected = np.linalg.norm(q - (q @ d)[:, None] * d, axis=1).mean()
    assert rot["axis_position_m"]["mean"] == pytest.approx(expected, abs=1e-9)
    assert rot["axis_position_m"]["within_0.1m"] == 1.0 and rot["axis_position_m"]["within_0.05m"] == 0.0
    # Angles 1.2x: the relative error is 0.2 * 5k deg for k = 0..9, RMS = sqrt(mean(k^2)) = sqrt(28.5).
    assert rot["angle_rmse_deg"]["mean"] == pytest.approx(0.2 * 5.0 * math.sqrt(28.5), abs=1e-9)
    assert rot["moving_iou"]["mean"] == pytest.approx(6 / 8)


def test_translation_displacement_sign_is_aligned() -> None:
    axis = Axis3D.from_point_direction((0.0, 0.0, 2.0), (0.0, 0.0, 1.0))
    disp = [0.02 * k for k in FRAMES]
    gt = clip(articulation("translation", axis, FRAMES, disp, moving=(0, 9)))
    pred = clip(articulation("translation", axis.reversed(), FRAMES, [-x - 0.03 * (k % 2) for k, x in enumerate(disp)],
                             moving=(0, 9)))
    tra = summary_of(gt, pred)["translation"]
    assert tra["axis_direction_deg"]["mean"] == pytest.approx(0.0, abs=1e-6)
    # After the flip the error is 0.03 m on odd frames (relative to frame 0, which is even): RMS 0.03 / sqrt 2.
    assert tra["displacement_rmse_m"]["mean"] == pytest.approx(0.03 / math.sqrt(2), abs=1e-12)
    assert tra["displacement_rmse_m"]["within_0.05m"] == 1.0


def test_misses_wrong_types_and_false_articulations() -> None:
    gt = clip(gt_rotation())
    wrong = clip(articulation("translation", AXIS, FRAMES, [0.0] * 10, moving=None))
    s = summary_of(gt, wrong)
    assert s["type_accuracy"] == 0.0 and s["n_matched"] == 1
    assert s["rotation"]["axis_direction_deg"]["n"] == 0 and s["rotation"]["axis_direction_deg"]["within_10deg"] == 0.0
    assert s["rotation"]["moving_iou"]["mean"] == 0.0
    missed = summary_of(gt, clip(None))
    assert missed["n_matched"] == 0 and missed["rotation"]["angle_rmse_deg"]["mean"] is None
    negative = clip(None)
    s = metrics_3d([("c", gt, gt), ("n", negative, gt)]).summary
    assert s["negative_clips"] == 1 and s["negative_clips_with_articulation"] == 1 and s["false_articulations"] == 1


def test_matching_prefers_the_overlapping_track() -> None:
    gt = clip(gt_rotation())
    good = gt_rotation()
    decoy = dataclasses.replace(good, track_id=1, confidence=1.0, axis=AXIS.reversed(), angle_deg=tuple(ANGLES))
    frames = [[det(f, BOX), det(f, (0, 0, 50, 50))] for f in FRAMES]
    tracks = (Track(track_id=0, kind="rotation", frames=tuple(FRAMES), detection_indices=(1,) * 10),
              Track(track_id=1, kind="rotation", frames=tuple(FRAMES), detection_indices=(0,) * 10))
    pred = video("c.mp4", frames, tracks=tracks, articulations=(dataclasses.replace(good, confidence=0.5), decoy))
    errs = metrics_3d([("c", gt, pred)]).per_articulation
    assert errs[0].pred_track_id == 1  # track 1 holds the boxes that overlap the ground truth
