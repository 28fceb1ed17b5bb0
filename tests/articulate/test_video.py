"""Temporal optimisation on tracks built from known 3D motion (accuracy targets in each test's asserts)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from arti3d.articulate import ArticulationConfig, articulate_video, optimize
from arti3d.articulate.observations import observe_track, with_span
from arti3d.errors import InputError
from arti3d.geometry.boxes import box_iou
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle
from arti3d.results import Articulation, FrameDetection, Track, VideoInfo, VideoResult, validate_result_dict

from .scenes import Noise, Scene, angle_between_deg, door_scene, drawer_scene, lid_scene, render, slide_scene

#: The issue's corruption: 10 % mask area noise, 20 % frames missing, normals off by 10 degrees, and a
#: person covering 25 % of the part in half of the frames.
NOISY = Noise(mask_area_frac=0.1, missing_frac=0.2, normal_deg=10.0, occluded_frac=0.5, occluder_cover=0.25)
SCENES = {"door": door_scene, "lid": lid_scene, "drawer": drawer_scene}


def _errors(scene: Scene, art: Articulation) -> tuple[float, float]:
    """(axis direction error in degrees, RMSE of the values in degrees or metres) against the truth."""
    frames = np.asarray(art.frames)
    truth = scene.values[frames] - scene.values[frames[0]]
    values = np.asarray(art.values_deg_or_m)
    if scene.kind == "rotation":
        truth = np.degrees(truth)
    rmse = float(np.sqrt(np.mean((values - truth) ** 2)))
    return angle_between_deg(np.asarray(art.axis.direction), scene.axis_direction), rmse


def _run(name: str, noise: Noise | None, camera: Camera, seed: int = 0) -> tuple[Scene, Articulation]:
    scene = SCENES[name]()
    dets, occluders = render(scene, camera, noise, seed=seed)
    arts = articulate_video(dets, camera, occluders=occluders).articulations
    assert len(arts) == 1, f"{name}: expected one articulation"
    assert arts[0].kind == scene.kind
    return scene, arts[0]


@pytest.mark.parametrize("name", ["door", "lid", "drawer"])
def test_clean_masks_are_explained_to_a_degree_and_a_centimetre(name: str, camera: Camera) -> None:
    scene, art = _run(name, None, camera)
    axis_err, rmse = _errors(scene, art)
    assert axis_err <= 1.0
    if scene.kind == "rotation":
        assert rmse <= 1.0  # degrees
    else:
        assert rmse <= 0.01  # metres
    assert all(art.inliers) and not any(art.interpolated)
    assert art.frames == tuple(range(90)) and art.values_deg_or_m[0] == 0.0


@pytest.mark.parametrize("name", ["door", "lid", "drawer"])
def test_noisy_detections_stay_within_the_issue_bounds(name: str, camera: Camera) -> None:
    scene, art = _run(name, NOISY, camera)
    axis_err, rmse = _errors(scene, art)
    assert axis_err <= 5.0
    if scene.kind == "rotation":
        assert rmse <= 3.0  # degrees
    else:
        assert rmse <= 0.03  # metres


def test_sliding_panel_moves_inside_its_plane(camera: Camera) -> None:
    scene = slide_scene()
    dets, _ = render(scene, camera, Noise(mask_area_frac=0.05, missing_frac=0.1, normal_deg=5.0), seed=1)
    (art,) = articulate_video(dets, camera).articulations
    axis_err, rmse = _errors(scene, art)
    assert axis_err <= 2.0 and rmse <= 0.01
    assert abs(float(np.dot(art.axis.direction, art.plane.n))) < 0.05  # the in-plane hypothesis won


def test_two_parts_with_a_frame_stride_and_timestamps(camera: Camera) -> None:
    door, _ = render(door_scene(frames=60), camera)
    drawer, _ = render(drawer_scene(frames=60), camera)
    video = [[dataclasses.replace(d, frame_index=2 * f) for d in a + b]
             for f, (a, b) in enumerate(zip(door, drawer, strict=True))]
    out = articulate_video(video, camera, timestamps_s=[f / 15.0 for f in range(60)])
    assert sorted(a.kind for a in out.articulations) == ["rotation", "translation"]
    for art in out.articulations:
        assert art.frames == tuple(range(0, 120, 2))
        expected = (70.0, "deg/s") if art.kind == "rotation" else (0.35, "m/s")
        assert art.values_deg_or_m[-1] == pytest.approx(expected[0], rel=0.02)
        assert art.fit.slope_unit == expected[1]
        assert art.fit.slope == pytest.approx(expected[0] / (59 / 15.0), rel=0.03)


def test_static_part_is_rejected_and_down_weighted(camera: Camera) -> None:
    dets, _ = render(door_scene(frames=40, static_deg=30.0), camera, Noise(mask_area_frac=0.05), seed=3)
    out = articulate_video(dets, camera)
    assert len(out.tracks) == 1 and out.articulations == ()
    assert all(d.score == pytest.approx(0.6) for frame in out.detections for d in frame)


def test_track_of_random_boxes_is_rejected(camera: Camera, rng: np.random.Generator) -> None:
    dets = []
    for f in range(40):
        x, y = 250 + rng.uniform(-6, 6), 150 + rng.uniform(-6, 6)
        w, h = rng.uniform(90, 130), rng.uniform(150, 200)
        mask = np.zeros((camera.height, camera.width), dtype=bool)
        mask[int(y):int(y + h), int(x):int(x + w)] = True
        normal = rng.normal(size=3) * [1, 1, 0.3] + [0, 0, 1]
        normal /= np.linalg.norm(normal)
        theta = rng.uniform(0, 2 * math.pi)
        dets.append([FrameDetection(frame_index=f, box_xyxy_px=(int(x), int(y), int(x + w), int(y + h)), score=0.9,
                                    kind="rotation", mask=mask_to_rle(mask), plane_normal=tuple(normal),
                                    plane_offset_m=float(rng.uniform(1.5, 3.0)),
                                    rotation_axis=(math.sin(theta), math.cos(theta), float(rng.uniform(0, 80))))])
    out = articulate_video(dets, camera)
    assert len(out.tracks) >= 1
    assert out.articulations == ()


def test_same_input_and_seed_give_the_same_result(camera: Camera) -> None:
    dets, occluders = render(lid_scene(frames=40), camera, NOISY, seed=5)
    first = [a.to_dict() for a in articulate_video(dets, camera, occluders=occluders).articulations]
    second = [a.to_dict() for a in articulate_video(dets, camera, occluders=occluders).articulations]
    assert first and first == second


def test_output_covers_gaps_and_follows_the_schema(camera: Camera) -> None:
    scene = door_scene(frames=60)
    dets, occluders = render(scene, camera, Noise(missing_frac=0.2), seed=2)
    missing = [f for f, frame in enumerate(dets) if not frame]
    out = articulate_video(dets, camera, timestamps_s=[f / 30.0 for f in range(60)])
    (art,) = out.articulations
    assert art.frames == tuple(range(60)) and missing
    assert all(art.interpolated[f] and art.iou[f] == 0.0 for f in missing)
    assert art.fit.slope_unit == "deg/s"
    assert art.fit.slope == pytest.approx(70.0 / 59 * 30.0, rel=0.05)
    # the first and last 5 % of the 70 degrees (ArticulationConfig.moving_range_fraction) count as rest (measured: 4-56)
    assert art.moving_frames is not None and art.moving_frames[0] <= 5 and art.moving_frames[1] >= 54
    assert all(line is not None for line in art.axis_lines_px)
    # the plane is the part's plane at the first frame (the zero state)
    c = scene.corners_at(float(scene.values[0]))
    normal = np.cross(c[1] - c[0], c[3] - c[0])
    assert min(angle_between_deg(normal, art.plane.n), angle_between_deg(-normal, art.plane.n)) < 1.0
    assert art.plane.signed_distance(c.mean(axis=0)) == pytest.approx(0.0, abs=0.01)
    # explained detections keep their score; their 2D axis is the re-projected 3D hinge
    assert all(d.score == 1.0 for frame in out.detections for d in frame)
    result = VideoResult(video=VideoInfo(source="door.mp4", width=640, height=480, fps=30.0,
                                         frame_indices=tuple(range(60)), timestamps_s=tuple(f / 30 for f in range(60))),
                         camera=camera, detections=out.detections, tracks=out.tracks, articulations=out.articulations)
    validate_result_dict(result.to_dict())
    assert VideoResult.from_dict(result.to_dict()) == result


def test_rewritten_axes_agree_with_the_true_hinge(camera: Camera) -> None:
    scene = door_scene(frames=30)
    dets, _ = render(scene, camera)
    out = articulate_video(dets, camera)
    for before, after in zip(dets, out.detections, strict=True):
        a, b = before[0].rotation_axis, after[0].rotation_axis
        assert a is not None and b is not None
        assert math.degrees(abs(math.atan2(a[0], a[1]) - math.atan2(b[0], b[1]))) < 1.0
        assert abs(a[2] - b[2]) < 2.0  # pixels


def test_bad_inputs_raise_input_errors(camera: Camera) -> None:
    dets, _ = render(door_scene(frames=12), camera)
    with pytest.raises(InputError, match="occluders: expected one entry per analysed frame"):
        articulate_video(dets, camera, occluders=[None])
    with pytest.raises(InputError, match="timestamps_s"):
        articulate_video(dets, camera, timestamps_s=[0.0] * 12)
    with pytest.raises(InputError, match=r"mask: size 480x640 does not match the camera's 240x320"):
        articulate_video(dets, Camera.default(320, 240))


@pytest.mark.parametrize(("field", "value"), [("num_hypotheses", 0), ("inlier_iou", 1.5), ("min_r2", -0.1),
                                              ("rotation_grid_step_deg", 0.0), ("rotation_refine_steps_deg", (0.0,)),
                                              ("smoothing_window", -1), ("translation_grid_stop_m", -2.0)])
def test_config_rejects_bad_values(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"ArticulationConfig.{field}"):
        ArticulationConfig(**{field: value})  # type: ignore[arg-type]


def test_official_grids() -> None:
    cfg = ArticulationConfig()
    assert np.degrees(cfg.rotation_grid_rad)[[0, -1]].tolist() == pytest.approx([-90.0, 174.0])
    assert cfg.rotation_grid_rad.size == 45
    assert cfg.translation_grid_m.size == 20 and cfg.translation_grid_m[[0, -1]].tolist() == pytest.approx([-1.0, 0.9])


def test_detections_without_masks_or_planes_are_not_explained(camera: Camera) -> None:
    dets, _ = render(door_scene(frames=20), camera)
    no_mask = [[dataclasses.replace(d, mask=None) for d in frame] for frame in dets]
    out = articulate_video(no_mask, camera)
    assert len(out.tracks) == 1 and out.articulations == ()
    no_plane = [[dataclasses.replace(d, plane_normal=None) for d in frame] for frame in dets]
    assert articulate_video(no_plane, camera).articulations == ()
    assert articulate_video([[] for _ in range(5)], camera).articulations == ()
    with pytest.warns(DeprecationWarning, match="articulate_video"):
        assert optimize(no_plane, camera) == []  # the deprecated shortcut: a list of the articulations


def test_front_only_search_still_explains_a_door(camera: Camera) -> None:
    scene = door_scene(frames=40)
    dets, _ = render(scene, camera)
    (art,) = articulate_video(dets, camera, ArticulationConfig(front_only=True)).articulations
    axis_err, rmse = _errors(scene, art)
    assert axis_err <= 1.0 and rmse <= 1.0


def test_rest_open_rest_motion_and_its_moving_frames(camera: Camera) -> None:
    base = door_scene()
    profile = np.clip((np.linspace(0.0, 1.0, 90) - 0.2) / 0.5, 0.0, 1.0)  # rest, open at constant speed, rest
    scene = Scene(base.kind, base.corners_m, base.axis_point_m, base.axis_direction, np.radians(70.0 * profile))
    dets, _ = render(scene, camera)
    (art,) = articulate_video(dets, camera).articulations
    axis_err, rmse = _errors(scene, art)
    assert axis_err <= 1.0 and rmse <= 1.0  # the kinks are smoothed over +-8 frames
    moving = np.flatnonzero(np.diff(profile) > 0)
    assert art.moving_frames is not None
    assert abs(art.moving_frames[0] - moving[0]) <= 2 and abs(art.moving_frames[1] - (moving[-1] + 1)) <= 2


def test_open_then_close_needs_the_two_stroke_model(camera: Camera) -> None:
    # The door opens to 60 degrees and closes back to 15 within the clip (as 20% of synthetic clips do):
    # the paper's single line explains it badly; the two-stroke model accepts it with a degree-level fit.
    base = door_scene()
    t = np.linspace(0.0, 1.0, 90)
    profile_deg = np.where(t < 0.5, 120.0 * t, 60.0 - 90.0 * (t - 0.5))
    scene = Scene(base.kind, base.corners_m, base.axis_point_m, base.axis_direction, np.radians(profile_deg))
    dets, _ = render(scene, camera)
    assert articulate_video(dets, camera, ArticulationConfig(motion_model="linear")).articulations == ()
    (art,) = articulate_video(dets, camera, ArticulationConfig(motion_model="two_strokes")).articulations
    axis_err, rmse = _errors(scene, art)
    assert axis_err <= 1.0 and rmse <= 1.5
    assert art.fit.r2 > 0.9


def test_two_stroke_fit_hand_computed() -> None:
    from arti3d.articulate.motion_fit import linear_fit, two_stroke_fit

    times = np.arange(12, dtype=np.float64)
    values = np.where(times <= 6, times, 12.0 - times)  # up 6, down 5: a tent
    slope, change, r2 = two_stroke_fit(times, values)  # type: ignore[misc]
    assert r2 == pytest.approx(1.0)
    assert slope == pytest.approx(1.0) and change == pytest.approx(6.0)
    assert linear_fit(times, values)[2] < 0.1
    assert two_stroke_fit(times[:5], values[:5]) is None
    assert two_stroke_fit(times, np.zeros(12)) is None


@pytest.mark.parametrize("name", ["door", "drawer"])
def test_part_boxes_follow_the_true_part_over_detection_gaps(name: str, camera: Camera) -> None:
    # the model's box of the part is where the true part is, also on frames without a detection
    scene = SCENES[name]()
    dets, _ = render(scene, camera, Noise(missing_frac=0.3), seed=4)
    missing = [f for f, frame in enumerate(dets) if not frame]
    (art,) = articulate_video(dets, camera).articulations
    assert art.part_boxes_px is not None and len(art.part_boxes_px) == len(art.frames) and missing
    worst = 1.0
    for f, box in zip(art.frames, art.part_boxes_px, strict=True):
        assert box is not None
        px = camera.project(scene.corners_at(float(scene.values[f])))
        truth = np.array([px[:, 0].min(), px[:, 1].min(), px[:, 0].max(), px[:, 1].max()])
        worst = min(worst, float(box_iou(np.asarray(box)[None], truth[None])[0, 0]))
    # measured 0.99 (door) and 0.96 (drawer): the reference outline is the rasterised mask's, not the corners
    assert worst >= 0.9


def test_a_span_is_widened_around_the_same_observed_frames(camera: Camera) -> None:
    scene = SCENES["door"](frames=20)
    dets, _ = render(scene, camera)
    track = Track(track_id=0, kind="rotation", frames=tuple(range(5, 15)), detection_indices=(0,) * 10)
    indices = np.arange(20, dtype=np.int64) * 2  # every other frame decoded
    obs = observe_track(track, dets, {int(f): f for f in range(20)}, indices, camera, ArticulationConfig(), None,
                        None)
    assert obs is not None and (int(obs.span_positions[0]), int(obs.span_positions[-1])) == (5, 14)
    wide = with_span(obs, 2, 40, indices, None)  # clipped to the analysed frames
    assert wide.span_positions.tolist() == list(range(2, 20)) and wide.span_frames.tolist() == list(range(4, 40, 2))
    assert wide.positions.tolist() == obs.positions.tolist() and wide.masks is obs.masks
    with pytest.raises(ValueError, match="do not hold the observed"):
        with_span(obs, 7, 14, indices, None)
