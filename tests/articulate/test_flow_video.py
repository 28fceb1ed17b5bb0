"""``articulate_video`` with the flow method on rendered frames (a textured door turning over a textured room, its
real DIS flow), and ``one_per_part``, which keeps one articulation per moving part."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.articulate import ArticulationConfig, articulate_video
from arti3d.articulate import video as video_module
from arti3d.articulate.flow_track import HandsAt
from arti3d.articulate.motion_tracks import motion_detections
from arti3d.articulate.stroke_check import StrokeCheck
from arti3d.articulate.video import (
    FragmentRule,
    _judged,
    _motion_articulations,
    _seen_strokes,
    held_strokes,
    moving_window,
    one_per_part,
    stitched,
    window_iou,
)
from arti3d.flow import VideoFlow
from arti3d.geometry.axis2d import line_params_from_points
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle, polygon_to_mask
from arti3d.geometry.motion import rotate_points, rotation_matrices
from arti3d.geometry.plane import Plane
from arti3d.occluders import HandsOnFrames
from arti3d.results import Articulation, FitStats, FrameDetection
from arti3d.upright import RoomAxes

W, H, N = 320, 240, 30
TIMES = [k / 30 for k in range(N)]
#: The door: 0.5 x 0.8 m, its vertical hinge on its left edge 2.2 m ahead, turned 25 degrees towards the camera;
#: positive angles (right-hand rule about the camera's y axis, which points down) open it further towards it.
HINGE_POINT = np.array([-0.25, 0.0, 2.2])
HINGE_DIRECTION = np.array([0.0, 1.0, 0.0])
YAW_DEG = 25.0
OPENING_DEG = 40.0


def _texture(rng: np.random.Generator, h: int, w: int) -> NDArray[np.uint8]:
    """Blurred uniform noise stretched to a standard deviation of 45 grey levels."""
    noise = cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 1.5)
    return np.clip((noise - noise.mean()) / noise.std() * 45 + 128, 0, 255).astype(np.uint8)


def _door_corners() -> NDArray[np.float64]:
    right = rotation_matrices(HINGE_DIRECTION, [math.radians(YAW_DEG)])[0] @ np.array([1.0, 0.0, 0.0])
    top, bottom = HINGE_POINT - 0.4 * HINGE_DIRECTION, HINGE_POINT + 0.4 * HINGE_DIRECTION
    return np.array([top, top + 0.5 * right, bottom + 0.5 * right, bottom])


def _clip(camera: Camera, opening_deg: float, seed: int = 0, angles_deg: NDArray[np.float64] | None = None,
          slide_m: NDArray[np.float64] | None = None, offsets_m: NDArray[np.float64] | None = None
          ) -> tuple[list[NDArray[np.uint8]], list[list[FrameDetection]]]:
    """RGB frames of the door turning by ``opening_deg`` over the clip (or through ``angles_deg``, one per frame;
    or, with ``slide_m``, sliding by that 3D vector over the clip instead), and one exact detection per frame
    (mask, box, plane) with a deliberately wrong 2D rotation axis: horizontal through the box centre.
    ``offsets_m``: (frames, 3) the whole door moved by these besides (a part shaken against its room)."""
    rng = np.random.default_rng(seed)
    room, panel = _texture(rng, H, W), _texture(rng, 160, 100)
    panel_corners = np.array([[0, 0], [99, 0], [99, 159], [0, 159]], dtype=np.float32)
    angles = np.radians(np.linspace(0.0, opening_deg, N) if angles_deg is None else angles_deg)
    frames, detections = [], []
    for k, angle in enumerate(angles):
        if slide_m is None:
            corners = rotate_points(_door_corners(), HINGE_POINT, HINGE_DIRECTION, [angle])[0]
        else:
            corners = _door_corners() + (k / (N - 1)) * np.asarray(slide_m)
        if offsets_m is not None:
            corners = corners + np.asarray(offsets_m[k], dtype=np.float64)
        quad = camera.project(corners)
        to_image = cv2.getPerspectiveTransform(panel_corners, quad.astype(np.float32))
        warped = cv2.warpPerspective(panel, to_image, (W, H), flags=cv2.INTER_LINEAR)
        cover = cv2.warpPerspective(np.full_like(panel, 255), to_image, (W, H), flags=cv2.INTER_LINEAR) / 255.0
        frames.append(np.repeat((cover * warped + (1 - cover) * room).astype(np.uint8)[:, :, None], 3, axis=2))
        mask = polygon_to_mask(quad, H, W)
        box = mask_to_box(mask)
        assert box is not None
        centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
        plane = Plane.from_point_normal(corners.mean(axis=0), np.cross(corners[1] - corners[0],
                                                                       corners[3] - corners[0]))
        wrong_axis = line_params_from_points(centre - [30.0, 0.0], centre + [30.0, 0.0], centre)
        detections.append([FrameDetection(frame_index=k, box_xyxy_px=box, score=0.9, kind="rotation",
                                          mask=mask_to_rle(mask), plane_normal=plane.normal,
                                          plane_offset_m=plane.offset_m, rotation_axis=wrong_axis)])
    return frames, detections


def _video_flow(frames: list[NDArray[np.uint8]], detections: list[list[FrameDetection]],
                times: Sequence[float] = TIMES) -> VideoFlow:
    """The pipeline's flow: detected boxes (grown by 10 %) kept out of the camera homography."""

    def exclude(i: int) -> NDArray[np.bool_]:
        mask = np.zeros((H, W), dtype=bool)
        for det in detections[i]:
            x1, y1, x2, y2 = det.box_xyxy_px
            px, py = 0.1 * (x2 - x1), 0.1 * (y2 - y1)
            mask[max(0, int(y1 - py)):math.ceil(y2 + py), max(0, int(x1 - px)):math.ceil(x2 + px)] = True
        return mask

    return VideoFlow(lambda i: frames[i], times, exclude=exclude)


@pytest.fixture
def small_camera() -> Camera:
    return Camera.default(W, H)


def test_turning_door_is_one_rotation_about_its_hinge(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, OPENING_DEG)
    flow = _video_flow(frames, detections)
    out = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow)
    assert len(out.tracks) == 1
    (art,) = out.articulations  # a motion candidate of the same moving region is dropped by one_per_part
    assert art.kind == "rotation" and art.source == "detector" and art.method == "flow"
    direction = np.asarray(art.axis.direction)
    # the detector's axis is horizontal: the flow puts it back on the hinge (measured: 0.0 degrees, 0 cm)
    assert math.degrees(math.acos(min(1.0, abs(float(direction @ HINGE_DIRECTION))))) < 5.0
    hinge_offset = np.asarray(art.axis.point_m) - HINGE_POINT
    assert float(np.linalg.norm(hinge_offset - (hinge_offset @ direction) * direction)) < 0.05
    assert art.angle_deg is not None and art.frames == tuple(range(N))
    assert float(np.ptp(art.angle_deg)) == pytest.approx(OPENING_DEG, rel=0.15)  # measured: 38.9 degrees
    # the window is where the flow moves and the fitted angle changes: the angle's window ends at the first frame
    # at the end value (the median of the last three values), two frames before the clip's end on this ramp
    assert art.moving_frames is not None and art.moving_frames[0] <= 3 and art.moving_frames[1] >= N - 3
    # one flow per frame, shared by the fit and the motion candidates, and two more for each explained track (the
    # detector's and a motion region's) by the stroke check: its direct pair and the last, shorter hop of its chain;
    # and the direct looks at its window's ends (still_ends) that are not the flow's own pairs: from the last frame
    # back one step (both tracks) and from the first frame two steps on (the detector's, whose first step is slow)
    assert flow.stats.pairs == N - 1 + 2 * 2 + 3
    # the explained detections get the 2D axis re-projected from the 3D one: now near vertical, (sin t, cos t) ~ (0, 1)
    for frame in out.detections:
        assert frame[0].score == 0.9
        assert frame[0].rotation_axis is not None and abs(frame[0].rotation_axis[0]) < math.sin(math.radians(10.0))


def test_a_door_the_detector_loses_while_it_turns_is_followed_by_its_flow(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, OPENING_DEG)
    lost = [frame if k < N - 8 else [] for k, frame in enumerate(detections)]  # no detection in frames 22-29
    flow = _video_flow(frames, detections)
    out = articulate_video(lost, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow)
    art = max(out.articulations, key=lambda a: a.confidence)
    assert art.kind == "rotation" and art.source == "detector" and art.angle_deg is not None
    # continued over the 8 frames without detections, to the clip's end (the last pair's target)
    assert art.frames == tuple(range(N)) and all(art.interpolated[N - 8:])
    assert art.moving_frames is not None and art.moving_frames[1] >= N - 3
    truth = np.linspace(0.0, OPENING_DEG, N)
    # the continued angles follow the door (measured: 1.5 deg off at most over frames 22-29), not the last
    # detection's 29.0 deg held; the part boxes there follow it too
    assert np.max(np.abs(np.asarray(art.angle_deg[N - 8:]) - truth[N - 8:])) < 4.0
    assert art.part_boxes_px is not None and all(b is not None for b in art.part_boxes_px)
    # without the continuation the door's moving region still carries it on: its slide across the view is a turn
    # about a hinge beyond it (FlowTrackConfig.across_slide_deg), the same part's successive fragment, and the
    # detector's articulation is reported over its frames too (to frame 27; one_per_part)
    off = dataclasses.replace(ArticulationConfig(), flow=dataclasses.replace(ArticulationConfig().flow,
                                                                           continue_frames=0))
    (carried,) = articulate_video(lost, small_camera, off, timestamps_s=TIMES, flow=flow).articulations
    assert carried.source == "detector" and carried.frames[-1] >= N - 4
    # with neither, the articulation ends with the detections
    alone = dataclasses.replace(off, flow=dataclasses.replace(off.flow, across_slide_deg=0.0))
    held = max(articulate_video(lost, small_camera, alone, timestamps_s=TIMES, flow=flow).articulations,
               key=lambda a: a.confidence)
    assert held.frames == tuple(range(N - 8))


def test_candidates_for_the_moving_regions_make_a_detector_track_of_a_door(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, OPENING_DEG)
    flow = _video_flow(frames, detections)
    none: list[list[FrameDetection]] = [[] for _ in range(N)]
    asked: list[int] = []

    def second_look(records: object) -> list[list[FrameDetection]]:  # e.g. the detector on the mirrored frames
        regions = list(records)  # type: ignore[call-overload]
        asked.extend(p for p, frame in enumerate(regions) if frame)
        return [list(detections[p]) if frame else [] for p, frame in enumerate(regions)]

    out = articulate_video(none, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow,
                           candidates_for=second_look)
    assert len(asked) >= N - 4  # called once, with a region on every frame whose pair moves
    art = max(out.articulations, key=lambda a: a.confidence)
    # the confirmed detections make a detector track: its hinge and plane, not a moving region's
    assert art.kind == "rotation" and art.source == "detector" and len(out.tracks) == 1
    direction = np.asarray(art.axis.direction)
    assert math.degrees(math.acos(min(1.0, abs(float(direction @ HINGE_DIRECTION))))) < 5.0
    assert [len(frame) for frame in out.tracked] == [int(p in asked) for p in range(N)]
    assert [len(f) for f in out.detections] == [len(f) for f in out.tracked]
    # without them only the moving region: a motion articulation at most
    alone = articulate_video(none, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow)
    assert not alone.tracks and all(a.source == "motion" for a in alone.articulations)
    with pytest.raises(Exception, match="candidates_for gave 3 frames"):
        articulate_video(none, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow,
                         candidates_for=lambda records: none[:3])


def test_a_door_lost_after_it_stopped_is_not_continued(small_camera: Camera) -> None:
    angles = np.concatenate([np.linspace(0.0, OPENING_DEG, 16), np.full(N - 16, OPENING_DEG)])  # still from 15
    frames, detections = _clip(small_camera, OPENING_DEG, angles_deg=angles)
    lost = [frame if k < N - 8 else [] for k, frame in enumerate(detections)]
    out = articulate_video(lost, small_camera, ArticulationConfig(), timestamps_s=TIMES,
                           flow=_video_flow(frames, detections))
    art = max(out.articulations, key=lambda a: a.confidence)
    assert art.kind == "rotation" and art.frames == tuple(range(N - 8))


def _turned_planes(detections: list[list[FrameDetection]], angle_deg: float) -> list[list[FrameDetection]]:
    """The detections with their planes turned by ``angle_deg`` about the door's true hinge (a detector whose
    normal is that far off, the hinge still on the plane)."""
    turn = rotation_matrices(HINGE_DIRECTION, [math.radians(angle_deg)])[0]
    out = []
    for frame in detections:
        assert frame[0].plane_normal is not None
        plane = Plane.from_normal_offset(turn @ np.asarray(frame[0].plane_normal),
                                         float((turn @ np.asarray(frame[0].plane_normal)) @ HINGE_POINT))
        out.append([dataclasses.replace(frame[0], plane_normal=plane.normal, plane_offset_m=plane.offset_m)])
    return out


def test_a_hinge_on_a_wrong_plane_is_also_tried_on_planes_turned_about_it(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, OPENING_DEG)
    wrong = _turned_planes(detections, -35.0)
    flow = _video_flow(frames, detections)
    cfg = ArticulationConfig()
    (art,) = articulate_video(wrong, small_camera, cfg, timestamps_s=TIMES, flow=flow).articulations
    assert art.kind == "rotation" and art.angle_deg is not None and art.plane is not None
    truth = np.asarray(detections[art.reference_frame][0].plane_normal)
    normal_error_deg = math.degrees(math.acos(min(1.0, abs(float(np.asarray(art.plane.normal) @ truth)))))
    # the turned plane the flow fits best (the grid's -40 deg, 5 deg from the true -35: measured 3.8 deg) and the
    # opening it gives (measured 36.2 of 40 deg)
    assert normal_error_deg < 8.0
    assert float(np.ptp(art.angle_deg)) == pytest.approx(OPENING_DEG, rel=0.15)
    off = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, plane_tilts_deg=()))
    (kept,) = articulate_video(wrong, small_camera, off, timestamps_s=TIMES, flow=flow).articulations
    assert kept.plane is not None and kept.angle_deg is not None
    assert float(np.asarray(kept.plane.normal) @ np.asarray(wrong[kept.reference_frame][0].plane_normal)) > 0.999
    assert float(np.ptp(kept.angle_deg)) > 1.25 * OPENING_DEG  # on the detector's plane: measured 56 deg


def _planes_turned_in_view(detections: list[list[FrameDetection]], turn_deg: float) -> list[list[FrameDetection]]:
    """The detections with their planes turned by ``turn_deg`` about the normal of the hinge's view plane (the plane
    through the camera centre and the hinge): a 2D hinge line lifted onto them runs that far off in depth."""
    view = np.cross(HINGE_POINT, HINGE_DIRECTION)
    turn = rotation_matrices(view / np.linalg.norm(view), [math.radians(turn_deg)])[0]
    return [[dataclasses.replace(f[0], plane_normal=tuple(float(x) for x in turn @ np.asarray(f[0].plane_normal)))]
            for f in detections]


def test_a_hinge_lifted_off_in_depth_is_turned_back_within_its_view_plane(small_camera: Camera) -> None:
    # the detector's planes turned 10 deg about the normal of the hinge's view plane (the plane through the camera
    # centre and the hinge): the 2D hinge line lifted onto them runs 10 deg off in depth; the flow picks the turn
    # within the view plane that puts it back (measured: 2.0 deg off with the turns, 10.0 without)
    frames, detections = _clip(small_camera, OPENING_DEG)
    wrong = _planes_turned_in_view(detections, 10.0)
    flow = _video_flow(frames, detections)
    cfg = ArticulationConfig()

    def direction_error_deg(config: ArticulationConfig) -> float:
        (art,) = articulate_video(wrong, small_camera, config, timestamps_s=TIMES, flow=flow).articulations
        assert art.kind == "rotation"
        return math.degrees(math.acos(min(1.0, abs(float(np.asarray(art.axis.direction) @ HINGE_DIRECTION)))))

    assert direction_error_deg(cfg) < 5.0
    assert direction_error_deg(dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, view_turns_deg=()))) > 8.0


def test_a_hinge_off_the_vertical_snaps_to_the_rooms_up(small_camera: Camera,
                                                        caplog: pytest.LogCaptureFixture) -> None:
    # the same planes turned 10 deg within the hinge's view plane, the view-plane turns off: the hinge is 10 deg off
    # the vertical and a plane turned about it wins with a third of the opening (measured: 10.0 deg, range 10.5 deg).
    # Given the room's up direction, the hinge snapped to it on the detected plane turned upright explains more
    # (measured: 0.0 deg, range 39.8 deg)
    frames, detections = _clip(small_camera, OPENING_DEG)
    wrong = _planes_turned_in_view(detections, 10.0)
    flow = _video_flow(frames, detections)
    cfg = ArticulationConfig()
    cfg = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, view_turns_deg=()))
    room = RoomAxes(up=np.array([0.0, -1.0, 0.0]), horizontal=None)  # the door's hinge is the camera's vertical

    def fitted(config: ArticulationConfig, up_known: bool) -> tuple[float, float]:
        (art,) = articulate_video(wrong, small_camera, config, timestamps_s=TIMES, flow=flow,
                                  axes_at=(lambda i: room) if up_known else None).articulations
        assert art.kind == "rotation" and art.angle_deg is not None
        error = math.degrees(math.acos(min(1.0, abs(float(np.asarray(art.axis.direction) @ HINGE_DIRECTION)))))
        return error, float(np.ptp(art.angle_deg))

    with caplog.at_level(logging.DEBUG, logger="arti3d.articulate.flow_track"):
        error, opening = fitted(cfg, True)
    assert "snapped 10.0 deg to the vertical from the detected plane" in caplog.text
    assert error < 0.5 and opening == pytest.approx(OPENING_DEG, rel=0.1)
    error, opening = fitted(cfg, False)
    assert error > 8.0 and opening < 0.5 * OPENING_DEG
    off = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, upright_snap_deg=0.0))
    assert fitted(off, True)[0] > 8.0


def test_flow_track_config_refuses_a_plane_turned_edge_on() -> None:
    with pytest.raises(ValueError, match="plane_tilts_deg"):
        dataclasses.replace(ArticulationConfig().flow, plane_tilts_deg=(20.0, 90.0))


def test_a_panel_sliding_in_its_plane_is_reported_sliding_in_it(small_camera: Camera) -> None:
    corners = _door_corners()
    along = (corners[1] - corners[0]) / np.linalg.norm(corners[1] - corners[0])  # the panel's width, in its plane
    frames, detections = _clip(small_camera, 0.0, slide_m=0.25 * along)
    flow = _video_flow(frames, detections)
    (art,) = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES,
                              flow=flow).articulations
    assert art.kind == "translation" and art.plane is not None and art.displacement_m is not None
    direction = np.asarray(art.axis.direction)
    assert abs(float(direction @ np.asarray(art.plane.normal))) < 1e-6  # within the plane it reports
    assert math.degrees(math.acos(min(1.0, abs(float(direction @ along))))) < 8.0
    assert float(np.ptp(art.displacement_m)) == pytest.approx(0.25, rel=0.2)


def test_a_slide_snaps_to_the_rooms_horizontal_axis(small_camera: Camera) -> None:
    # the panel slides 0.25 m along its width; the room's horizontal axes given 5 deg off that direction (about the
    # vertical): the slide is reported along the room's axis, which explains its flow within upright_tolerance
    corners = _door_corners()
    along = (corners[1] - corners[0]) / np.linalg.norm(corners[1] - corners[0])
    frames, detections = _clip(small_camera, 0.0, slide_m=0.25 * along)
    flow = _video_flow(frames, detections)
    up = np.array([0.0, -1.0, 0.0])
    axis = rotation_matrices(up, [math.radians(5.0)])[0] @ along
    room = RoomAxes(up=up, horizontal=(axis, np.cross(up, axis)))
    (art,) = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow,
                              axes_at=lambda i: room).articulations
    assert art.kind == "translation" and art.up_direction == (0.0, -1.0, 0.0)
    assert abs(float(np.asarray(art.axis.direction) @ axis)) > math.cos(math.radians(0.1))


def test_a_vertical_slide_must_explain_clearly_more_than_every_rotation(small_camera: Camera,
                                                                        caplog: pytest.LogCaptureFixture) -> None:
    # a panel sliding 0.2 m down in its plane (a sash window): the translation along the camera's y axis is
    # ranked with its score lowered by vertical_slide_penalty, rotations are tried beside it, and it still wins
    # (measured: the best rotation scores 32 % less)
    frames, detections = _clip(small_camera, 0.0, slide_m=np.array([0.0, 0.2, 0.0]))
    flow = _video_flow(frames, detections)
    with caplog.at_level(logging.DEBUG, logger="arti3d.articulate.flow_track"):
        (art,) = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES,
                                  flow=flow).articulations
    assert "the best translation is vertical; rotations are tried too" in caplog.text
    assert art.kind == "translation" and art.displacement_m is not None
    assert abs(float(np.asarray(art.axis.direction)[1])) > math.cos(math.radians(5.0))
    assert float(np.ptp(art.displacement_m)) == pytest.approx(0.2, rel=0.2)
    # "vertical" is the room's where its up direction is known: in a room seen by a camera pitched 45 deg the same
    # slide along the camera's y axis is not vertical, and no rotation is tried
    caplog.clear()
    pitched = RoomAxes(up=np.array([0.0, -math.sqrt(0.5), -math.sqrt(0.5)]), horizontal=None)
    with caplog.at_level(logging.DEBUG, logger="arti3d.articulate.flow_track"):
        (art,) = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow,
                                  axes_at=lambda i: pitched).articulations
    assert "the best translation is vertical" not in caplog.text and art.kind == "translation"


def _lid_share_clip(camera: Camera, share: float) -> tuple[list[NDArray[np.uint8]], list[list[FrameDetection]]]:
    """A 0.6 m square panel facing the camera 2.2 m ahead turning 45 deg towards it about its bottom edge (an
    oven door), detected as its top ``share`` only: the fast-moving share a motion region holds."""
    rng = np.random.default_rng(0)
    room, panel = _texture(rng, H, W), _texture(rng, 160, 160)
    source = np.array([[0, 0], [159, 0], [159, 159], [0, 159]], dtype=np.float32)
    door = np.array([[-0.3, -0.3, 2.2], [0.3, -0.3, 2.2], [0.3, 0.3, 2.2], [-0.3, 0.3, 2.2]])
    top = door.copy()
    top[2:, 1] = -0.3 + 0.6 * share
    frames, detections = [], []
    for k, angle in enumerate(np.radians(np.linspace(0.0, 45.0, N))):
        corners, seen = rotate_points(np.concatenate([door, top]), LID_HINGE_POINT, LID_HINGE_DIRECTION, [angle])[0
                                      ].reshape(2, 4, 3)
        to_image = cv2.getPerspectiveTransform(source, camera.project(corners).astype(np.float32))
        warped = cv2.warpPerspective(panel, to_image, (W, H))
        cover = cv2.warpPerspective(np.full_like(panel, 255), to_image, (W, H)) / 255.0
        frames.append(np.repeat((cover * warped + (1 - cover) * room).astype(np.uint8)[:, :, None], 3, axis=2))
        mask = polygon_to_mask(camera.project(seen), H, W)
        box = mask_to_box(mask)
        assert box is not None
        plane = Plane.from_point_normal(corners.mean(axis=0), np.cross(corners[1] - corners[0],
                                                                       corners[3] - corners[0]))
        detections.append([FrameDetection(frame_index=k, box_xyxy_px=box, score=0.9, kind="rotation",
                                          mask=mask_to_rle(mask), plane_normal=plane.normal,
                                          plane_offset_m=plane.offset_m)])
    return frames, detections


LID_HINGE_POINT = np.array([0.0, 0.3, 2.2])
LID_HINGE_DIRECTION = np.array([1.0, 0.0, 0.0])


def test_a_lids_fast_share_is_a_rotation_once_its_best_translation_counts_as_vertical(small_camera: Camera) -> None:
    # the top 40 % of a turning door moves nearly alike (its flow's uniformity leaves translations only): a
    # translation 53 deg off the camera's y axis explains it (flow 0.99); counted as vertical (vertical_slide_deg
    # 60 here; 40 by default), rotations are tried, and one about the bottom hinge explains it better still
    # (measured: flow 0.98 + IoU 0.96 against 0.99 + 0.91; hinge 8 cm off, 46.9 deg)
    frames, detections = _lid_share_clip(small_camera, 0.4)
    flow = _video_flow(frames, detections)
    cfg = ArticulationConfig()
    (plain,) = articulate_video(detections, small_camera, cfg, timestamps_s=TIMES, flow=flow).articulations
    assert plain.kind == "translation"
    wide = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, vertical_slide_deg=60.0))
    (art,) = articulate_video(detections, small_camera, wide, timestamps_s=TIMES, flow=flow).articulations
    assert art.kind == "rotation" and art.angle_deg is not None
    direction = np.asarray(art.axis.direction)
    assert math.degrees(math.acos(min(1.0, abs(float(direction @ LID_HINGE_DIRECTION))))) < 5.0
    offset = np.asarray(art.axis.point_m) - LID_HINGE_POINT
    assert float(np.linalg.norm(offset - (offset @ direction) * direction)) < 0.15
    assert float(np.ptp(art.angle_deg)) == pytest.approx(45.0, rel=0.15)


def test_a_door_only_a_moving_region_holds_turns_about_a_hinge_beyond_it(small_camera: Camera,
                                                                         caplog: pytest.LogCaptureFixture) -> None:
    # no detections: the door's moving region borrows a plane facing the camera, on which its flow runs alike
    # across the view. A slide there explains it (flow 0.956 + IoU 0.758); a turn about an upright hinge beyond the
    # region's centroid, on the plane turned 30 deg about it, explains it better (measured: 0.991 + 0.897): the
    # door's hinge, 2.3 px from its true column, and 35.7 of its 40 deg (the borrowed plane's depth is 2 m, not 2.2)
    frames, detections = _clip(small_camera, OPENING_DEG)
    flow = _video_flow(frames, detections)
    none: list[list[FrameDetection]] = [[] for _ in range(N)]
    with caplog.at_level(logging.DEBUG, logger="arti3d.articulate.flow_track"):
        (art,) = articulate_video(none, small_camera, ArticulationConfig(), timestamps_s=TIMES,
                                  flow=flow).articulations
    assert "its slide runs across the view on a borrowed plane" in caplog.text
    assert art.kind == "rotation" and art.source == "motion" and art.angle_deg is not None
    direction = np.asarray(art.axis.direction)
    assert math.degrees(math.acos(min(1.0, abs(float(direction @ HINGE_DIRECTION))))) < 5.0
    column = small_camera.project(np.asarray(art.axis.point_m)[None])[0, 0]
    assert abs(column - small_camera.project(HINGE_POINT[None])[0, 0]) < 8.0  # 10 % of the door's width
    assert float(np.ptp(art.angle_deg)) == pytest.approx(OPENING_DEG, rel=0.2)
    # with the rule off the region is a slide, as before
    off = dataclasses.replace(ArticulationConfig(), flow=dataclasses.replace(ArticulationConfig().flow,
                                                                           across_slide_deg=0.0))
    (slide,) = articulate_video(none, small_camera, off, timestamps_s=TIMES, flow=flow).articulations
    assert slide.kind == "translation"


def test_a_panel_sliding_across_the_view_stays_a_slide_on_a_borrowed_plane(small_camera: Camera) -> None:
    # a panel sliding 0.2 m sideways in its plane, undetected: its slide explains its flow (0.999 + IoU 0.952) well
    # above every rotation (at best 0.954 + 0.910), so the small penalty of a slide across the view does not flip
    # it
    frames, detections = _clip(small_camera, 0.0, slide_m=np.array([0.2, 0.0, 0.0]))
    flow = _video_flow(frames, detections)
    none: list[list[FrameDetection]] = [[] for _ in range(N)]
    (art,) = articulate_video(none, small_camera, ArticulationConfig(), timestamps_s=TIMES, flow=flow).articulations
    assert art.kind == "translation" and art.source == "motion"
    assert abs(float(np.asarray(art.axis.direction)[0])) > math.cos(math.radians(5.0))


def _slow_fast_slow_slide(camera: Camera, slow_px: float, fast_px: float, fast: range) -> NDArray[np.float64]:
    """(N, 3) offsets of the door sliding sideways in depth 2.2 m: ``fast_px`` image pixels a frame over the
    frames in ``fast``, ``slow_px`` over the others."""
    metres_per_px = HINGE_POINT[2] / camera.fx
    steps = np.array([fast_px if k in fast else slow_px for k in range(1, N)]) * metres_per_px
    offsets = np.zeros((N, 3))
    offsets[1:, 0] = np.cumsum(steps)
    return offsets


def test_a_moving_region_is_followed_by_its_flow_beyond_its_own_frames_once_accepted(small_camera: Camera) -> None:
    # undetected, the door slides 1.1 px a frame, 4 px over frames 10-20, then 1.1 px again. Its moving region is
    # kept over frames 9-21 only (as where a region's test, 1.5 px, misses the slow start and end), but the flow fit
    # counts 1 px as motion: once the region's articulation is accepted there, its motion is followed beyond them
    offsets = _slow_fast_slow_slide(small_camera, 1.1, 4.0, range(10, 21))
    frames, detections = _clip(small_camera, 0.0, offsets_m=offsets)
    flow = _video_flow(frames, detections)
    none: list[list[FrameDetection]] = [[] for _ in range(N)]
    cfg = dataclasses.replace(ArticulationConfig(), flow=dataclasses.replace(ArticulationConfig().flow,
                                                                           min_stroke_frac=0.0))
    span = np.arange(N, dtype=np.int64)
    regions = motion_detections(flow, N, W, H, none, None, list(range(N)), cfg.motion_tracks)
    held = [frame if 9 <= k <= 21 else [] for k, frame in enumerate(regions)]
    assert all(held[k] for k in range(9, 22))
    ((art, _),) = _motion_articulations(held, span, small_camera, cfg, None, TIMES, flow, 0)
    assert art.kind == "translation" and art.moving_frames is not None
    assert art.moving_frames[0] <= 6 and art.moving_frames[1] >= 24
    # without the continuation its window is the region's
    off = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, continue_frames=0))
    ((alone, _),) = _motion_articulations(held, span, small_camera, off, None, TIMES, flow, 0)
    assert alone.moving_frames is not None and 9 <= alone.moving_frames[0] and alone.moving_frames[1] <= 21
    # a region too short to be accepted (it needs MotionTrackConfig.min_moving_pairs, 10) is not made one by it
    short = [frame if 12 <= k <= 18 else [] for k, frame in enumerate(regions)]
    assert _motion_articulations(short, span, small_camera, cfg, None, TIMES, flow, 0) == []


@pytest.mark.parametrize(("field", "value"), [("across_slide_deg", 90.0), ("across_slide_penalty", 1.0),
                                              ("beyond_tilts_deg", (90.0,)), ("beyond_reach", 0.0),
                                              ("beyond_steps", 0)])
def test_flow_track_config_refuses_bad_settings_of_the_hinges_beyond(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(ArticulationConfig().flow, **{field: value})


def test_flow_track_config_refuses_bad_vertical_slide_settings() -> None:
    flow = ArticulationConfig().flow
    with pytest.raises(ValueError, match="vertical_slide_deg"):
        dataclasses.replace(flow, vertical_slide_deg=90.0)
    with pytest.raises(ValueError, match="vertical_slide_penalty"):
        dataclasses.replace(flow, vertical_slide_penalty=1.0)
    with pytest.raises(ValueError, match="view_turns_deg"):
        dataclasses.replace(flow, view_turns_deg=(0.0,))
    with pytest.raises(ValueError, match="upright_snap_deg"):
        dataclasses.replace(flow, upright_snap_deg=-1.0)
    with pytest.raises(ValueError, match="upright_tolerance"):
        dataclasses.replace(flow, upright_tolerance=1.0)
    with pytest.raises(ValueError, match="hand_follow_weight"):
        dataclasses.replace(flow, hand_follow_weight=-0.5)
    with pytest.raises(ValueError, match="hand_follow_min_frac"):
        dataclasses.replace(flow, hand_follow_min_frac=1.5)


def test_a_jolt_shorter_than_a_hands_stroke_is_no_articulation(small_camera: Camera) -> None:
    # the door jumps by 30 deg over 3 frames (0.1 s at 30 fps) and rests before and after; its moving window is
    # widened by the flow pairs (0.1 s apart) that straddle the jump: measured 0.2 s (frames 11-17)
    angles = np.concatenate([np.zeros(13), np.linspace(0.0, 30.0, 4), np.full(N - 17, 30.0)])
    frames, detections = _clip(small_camera, 30.0, angles_deg=angles)
    flow = _video_flow(frames, detections)
    cfg = ArticulationConfig()
    assert articulate_video(detections, small_camera, cfg, timestamps_s=TIMES, flow=flow).articulations == ()
    # the fit follows 7.6 of the jump's 30 deg (its pairs straddle it), so the stroke check, which sees the door's
    # pixels move 3.1 px of the image's 320, would drop it as well: it is off here, so that the duration rule is tested
    quick = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, min_moving_s=0.0, min_stroke_frac=0.0))
    (art,) = articulate_video(detections, small_camera, quick, timestamps_s=TIMES, flow=flow).articulations
    assert art.kind == "rotation" and art.moving_frames is not None
    assert TIMES[art.moving_frames[1]] - TIMES[art.moving_frames[0]] < cfg.flow.min_moving_s


def test_static_door_gets_no_articulation(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, 0.0)
    out = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES,
                           flow=_video_flow(frames, detections))
    assert len(out.tracks) == 1 and out.articulations == ()  # report nothing where nothing moves
    assert all(frame[0].score == pytest.approx(0.9 * ArticulationConfig().unexplained_score_factor)
               for frame in out.detections)


# --------------------------------------------------------------------------------------------- one_per_part
def _articulation(track_id: int, confidence: float, moving: tuple[int, int] | None) -> Articulation:
    frames = tuple(range(20))
    n = len(frames)
    return Articulation(
        track_id=track_id, kind="rotation", axis=Axis3D.from_point_direction([0.0, 0.0, 2.0], [0.0, 1.0, 0.0]),
        plane=Plane.from_normal_offset([0.0, 0.0, 1.0], 2.0), reference_frame=0, frames=frames,
        angle_deg=tuple(float(i) for i in range(n)), interpolated=(False,) * n, inliers=(True,) * n,
        iou=(0.9,) * n, axis_lines_px=(None,) * n, moving_frames=moving,
        fit=FitStats(r2=0.9, slope=1.0, slope_unit="deg/s", inlier_fraction=1.0, mean_iou=0.9, score=0.8),
        confidence=confidence, method="flow")


PART = (100.0, 50.0, 200.0, 200.0)
#: The moving share of the same part (IoU 0.6 with it) and a part elsewhere.
SAME_PART = (100.0, 50.0, 160.0, 200.0)
ELSEWHERE = (220.0, 50.0, 300.0, 200.0)


def test_of_two_articulations_of_one_part_the_more_confident_is_kept() -> None:
    detector, motion = _articulation(0, 0.4, (0, 12)), _articulation(1, 0.7, (5, 19))
    kept = one_per_part([detector, motion], {0: PART, 1: SAME_PART}, iou_min=0.3)
    assert kept == [motion]
    kept = one_per_part([motion, detector], {0: PART, 1: SAME_PART}, iou_min=0.3)
    assert kept == [motion]
    # IoU 0.6 is not above 0.6: not a duplicate
    assert one_per_part([detector, motion], {0: PART, 1: SAME_PART}, iou_min=0.6) == [detector, motion]


def test_a_detector_articulation_is_continued_over_its_moving_region_of_the_same_type() -> None:
    detector = _articulation(0, 0.7, (0, 12))
    region = dataclasses.replace(_articulation(1, 0.4, (5, 19)), source="motion")
    (kept,) = one_per_part([detector, region], {0: PART, 1: SAME_PART}, iou_min=0.3)
    # the region saw the part move on where the track did not: one articulation over both windows
    assert kept.track_id == 0 and kept.source == "detector" and kept.confidence == 0.7
    assert kept.moving_frames == (0, 19) and kept.axis == detector.axis
    # not a region of the other type, nor one inside the track's own window
    slide = dataclasses.replace(region, kind="translation", angle_deg=None,
                                displacement_m=tuple(0.01 * i for i in range(20)))
    assert one_per_part([detector, slide], {0: PART, 1: SAME_PART}, iou_min=0.3) == [detector]
    inside = dataclasses.replace(region, moving_frames=(3, 10))
    assert one_per_part([detector, inside], {0: PART, 1: SAME_PART}, iou_min=0.3) == [detector]


#: A lower share of PART boxed on its own, reaching below it (IoU 0.23 with PART, 0.8 of it inside PART).
LOWER_HALF = (110.0, 140.0, 170.0, 215.0)


def test_a_part_boxed_twice_by_the_detector_is_one_articulation() -> None:
    whole, half = _articulation(0, 0.9, (0, 12)), _articulation(1, 0.4, (5, 19))
    boxes = {0: PART, 1: LOWER_HALF}
    assert one_per_part([whole, half], boxes, iou_min=0.3) == [whole, half]  # the IoU alone keeps both
    assert one_per_part([whole, half], boxes, iou_min=0.3, inside_min=0.7) == [whole]
    assert one_per_part([whole, half], boxes, iou_min=0.3, inside_min=0.85) == [whole, half]
    # a moving region inside a detected part is the IoU's to decide: its box is only the part's moving share
    region = dataclasses.replace(half, source="motion")
    assert one_per_part([whole, region], boxes, iou_min=0.3, inside_min=0.7) == [whole, region]


@pytest.mark.parametrize(("moving", "boxes"), [
    (((0, 8), (10, 19)), (PART, SAME_PART)),  # one part moving twice: open, then close again later
    (((0, 12), (5, 19)), (PART, ELSEWHERE)),  # two parts moving at once
    (((0, 12), (5, 19)), (PART, None)),  # no box: nothing to compare
], ids=["disjoint-in-time", "disjoint-in-space", "no-box"])
def test_articulations_apart_in_time_or_space_are_both_kept(moving: tuple[tuple[int, int], ...],
                                                            boxes: tuple[tuple[float, ...] | None, ...]) -> None:
    first, second = _articulation(3, 0.4, moving[0]), _articulation(7, 0.7, moving[1])
    # the order of the input is kept
    assert one_per_part([first, second], {3: boxes[0], 7: boxes[1]}, iou_min=0.3) == [first, second]  # type: ignore[dict-item]


def _with_stillness(art: Articulation, stillness: float | None, kind: str = "rotation") -> Articulation:
    fit = dataclasses.replace(art.fit, hinge_stillness=stillness)
    if kind == "translation":
        values = tuple(0.01 * v for v in art.angle_deg or ())
        return dataclasses.replace(art, kind="translation", angle_deg=None, displacement_m=values, fit=fit)
    return dataclasses.replace(art, fit=fit)


def test_fragments_of_one_door_report_the_stillest_hinge_with_the_best_confidence() -> None:
    confident = _with_stillness(_articulation(0, 0.7, (0, 12)), 0.3)
    still_hinge = _with_stillness(_articulation(1, 0.4, (5, 19)), 0.8)
    unknown = _with_stillness(_articulation(2, 0.5, (3, 15)), None)
    boxes = {0: PART, 1: SAME_PART, 2: PART}
    (kept,) = one_per_part([confident, still_hinge, unknown], boxes, iou_min=0.3)
    assert kept.track_id == 1 and kept.confidence == 0.7 and kept.fit.hinge_stillness == 0.8
    # a fragment whose own flow barely explains it does not take over for a hinge a little stiller (confidence plus
    # stillness: 0.23 + 0.888 against 0.102 + 0.924, rbo_microwave01 mirrored)
    door = _with_stillness(_articulation(0, 0.23, (0, 12)), 0.888)
    weak = _with_stillness(_articulation(1, 0.102, (5, 19)), 0.924)
    assert one_per_part([door, weak], boxes, iou_min=0.3) == [door]
    # without any stillness the most confident stays, as for every other group
    plain = [_with_stillness(a, None) for a in (confident, still_hinge)]
    assert one_per_part(plain, boxes, iou_min=0.3) == [plain[0]]
    # the group's type is its most confident member's: a stiller rotation does not replace a translation
    slide = _with_stillness(_articulation(0, 0.7, (0, 12)), None, kind="translation")
    assert one_per_part([slide, still_hinge], boxes, iou_min=0.3) == [slide]


def test_hinge_stillness_round_trips_and_stays_optional_in_json() -> None:
    art = _with_stillness(_articulation(0, 0.7, (0, 12)), 0.625)
    assert FitStats.from_dict(art.fit.to_dict()) == art.fit
    assert "hinge_stillness" not in _articulation(0, 0.7, (0, 12)).fit.to_dict()
    assert FitStats.from_dict(_articulation(0, 0.7, (0, 12)).fit.to_dict()).hinge_stillness is None


def test_an_articulation_without_a_moving_window_overlaps_every_other() -> None:
    still, moving = _articulation(0, 0.4, None), _articulation(1, 0.7, (5, 19))
    assert one_per_part([still, moving], {0: PART, 1: SAME_PART}, iou_min=0.3) == [moving]
    assert one_per_part([], {}, iou_min=0.3) == []


# --------------------------------------------------------------------------------------------- motion vs detector
def _translation(track_id: int, moving: tuple[int, int] | None) -> Articulation:
    art = _articulation(track_id, 0.5, moving)
    n = len(art.frames)
    return dataclasses.replace(art, kind="translation", angle_deg=None,
                               displacement_m=tuple(0.01 * i for i in range(n)))


@pytest.mark.parametrize(("motion_kind", "moving", "box", "dropped"), [
    ("translation", (5, 19), SAME_PART, True),  # the moving share of the door, called a translation: dropped
    ("rotation", (5, 19), SAME_PART, False),  # agrees with the detector's track: one_per_part decides
    ("translation", (13, 19), SAME_PART, False),  # after the detector's part stopped moving
    ("translation", (5, 19), ELSEWHERE, False),  # another part
    ("translation", (5, 19), None, True),  # no box: time alone decides
], ids=["contradicts", "same-type", "later", "elsewhere", "no-box"])
def test_a_motion_region_inside_a_part_explained_otherwise_is_dropped(
        motion_kind: str, moving: tuple[int, int], box: tuple[float, float, float, float] | None,
        dropped: bool) -> None:
    detector = _articulation(0, 0.4, (0, 12))
    motion = _translation(5, moving) if motion_kind == "translation" else _articulation(5, 0.5, moving)
    against = _judged(motion, box, [detector], {0: PART}, overlap_min=0.3)[0]
    assert against == ([detector] if dropped else [])


def test_a_detector_fit_that_misses_its_own_masks_contradicts_nothing() -> None:
    # the detector's rotation models its part at IoU 0.3 over its moving window (0.9 elsewhere): no witness
    detector = _articulation(0, 0.4, (0, 12))
    poor = dataclasses.replace(detector, iou=tuple(0.3 if f <= 12 else 0.9 for f in detector.frames))
    motion = _translation(5, (5, 19))
    assert window_iou(poor) == pytest.approx(0.3)
    assert _judged(motion, SAME_PART, [poor], {0: PART}, overlap_min=0.3, iou_min=0.5)[0] == []
    assert _judged(motion, SAME_PART, [poor], {0: PART}, overlap_min=0.3, iou_min=0.25)[0] == [poor]
    assert _judged(motion, SAME_PART, [detector], {0: PART}, overlap_min=0.3, iou_min=0.5)[0] == [detector]


@pytest.mark.parametrize(("motion_kind", "moving", "box", "replaced"), [
    ("translation", (5, 19), SAME_PART, True),  # the part moves as its pixels say: the poor fit goes
    ("rotation", (5, 19), SAME_PART, False),  # the same type: one_per_part decides
    ("translation", (13, 19), SAME_PART, False),  # after the detector's part stopped moving
    ("translation", (5, 19), ELSEWHERE, False),  # another part
], ids=["other-type", "same-type", "later", "elsewhere"])
def test_a_motion_region_replaces_a_detector_fit_of_its_part_that_misses_its_masks(
        motion_kind: str, moving: tuple[int, int], box: tuple[float, float, float, float], replaced: bool) -> None:
    detector = _articulation(0, 0.4, (0, 12))
    poor = dataclasses.replace(detector, iou=tuple(0.3 if f <= 12 else 0.9 for f in detector.frames))
    motion = _translation(5, moving) if motion_kind == "translation" else _articulation(5, 0.5, moving)
    assert _judged(motion, box, [poor], {0: PART}, overlap_min=0.3, iou_min=0.5)[1] == ([poor] if replaced else [])
    # a fit of its part (IoU 0.9 everywhere) vetoes the region instead (contradicted), and is never replaced
    assert _judged(motion, box, [detector], {0: PART}, overlap_min=0.3, iou_min=0.5)[1] == []
    # iou_min 0 replaces none
    assert _judged(motion, box, [poor], {0: PART}, overlap_min=0.3, iou_min=0.0)[1] == []


def test_window_iou_skips_frames_without_a_detection_and_falls_back_to_all() -> None:
    art = _articulation(0, 0.4, (0, 3))
    n = len(art.frames)
    filled = dataclasses.replace(art, iou=(0.8, 0.0, 0.6, 0.7) + (0.1,) * (n - 4),
                                 interpolated=(False, True, False, False) + (False,) * (n - 4))
    assert window_iou(filled) == pytest.approx(0.7)  # frames 0, 2, 3; frame 1 was filled in
    outside = dataclasses.replace(art, moving_frames=(30, 40), iou=(0.5,) * n)
    assert window_iou(outside) == pytest.approx(0.5)
    assert window_iou(dataclasses.replace(art, moving_frames=None, iou=(0.2,) * n)) == pytest.approx(0.2)


def _opened_held_shut(rest_after: float) -> Articulation:
    """A door opened 0 -> 30 deg over frames 10-20, held open over 20-40, shut to ``rest_after`` over 40-50."""
    frames = np.arange(0, 70)
    angle = np.interp(frames, [0, 10, 20, 40, 50, 69], [0.0, 0.0, 30.0, 30.0, rest_after, rest_after])
    art = _articulation(0, 0.5, (9, 51))
    n = frames.size
    return dataclasses.replace(art, frames=tuple(int(f) for f in frames), angle_deg=tuple(map(float, angle)),
                               interpolated=(False,) * n, inliers=(True,) * n, iou=(0.9,) * n,
                               axis_lines_px=(None,) * n)


def test_a_stroke_after_a_hold_open_joins_the_main_one() -> None:
    door = _opened_held_shut(rest_after=0.0)
    # the shutting stroke: 30 deg of change, and the door stays open in between
    assert held_strokes(door, (10, 20), [(40, 50)], 0.25) == [(40, 50)]
    assert held_strokes(door, (40, 50), [(10, 20)], 0.25) == [(10, 20)]  # the other way round too
    # a blip of flow inside the hold changes nothing: not a stroke
    assert held_strokes(door, (10, 20), [(28, 31), (40, 50)], 0.25) == [(40, 50)]
    assert held_strokes(door, (10, 20), [(40, 50)], 0.0) == []  # turned off
    # after the door is back at rest, a later stretch (a wobble, another visit) is another motion
    wobble = dataclasses.replace(door, angle_deg=tuple(a + (8.0 if 58 <= f <= 62 else 0.0)
                                                     for f, a in zip(door.frames, door.angle_deg, strict=True)))
    assert held_strokes(wobble, (10, 50), [(56, 64)], 0.25) == []
    span = np.arange(0, 70, dtype=np.int64)
    assert moving_window((10, 20), (9, 51), span, 3, [(40, 50)]) == (10, 50)
    assert moving_window((10, 20), (9, 51), span, 3) == (10, 20)
    # a joined stretch is cut to the values' window; one outside it is not joined
    assert moving_window((10, 20), (9, 45), span, 3, [(40, 50), (60, 66)]) == (10, 45)


@pytest.mark.parametrize(("predicted_px", "observed_px", "kept"), [
    (40.0, 35.0, True),  # the look sees the shutting stroke as fitted
    (40.0, 5.0, False),  # the fitted stroke goes nowhere: parallax summed pair by pair
    (100.0, 20.0, True),  # a real stroke the fit overstates: both see more than 1 % of the image
    (4.0, 5.0, True),  # a small stroke seen as fitted
    (3.0, 30.0, False),  # the look saw something else move over the part (a hand), not a stroke of 3 px
    (None, None, True),  # no look can be made: nothing is cut
])
def test_the_strokes_beside_the_largest_count_where_a_direct_look_sees_them(
        monkeypatch: pytest.MonkeyPatch, predicted_px: float | None, observed_px: float | None, kept: bool) -> None:
    door = _opened_held_shut(rest_after=0.0)  # strokes 10-20 (opening) and 20-50 (held, then shut), 30 deg each
    camera = Camera.default(640, 480)
    looked: list[tuple[int, int] | None] = []

    def look(art: Articulation, *_args: object, **_kwargs: object) -> StrokeCheck | None:
        looked.append(art.moving_frames)
        if predicted_px is None or observed_px is None:
            return None
        return StrokeCheck(first_frame=20, last_frame=50, predicted_px=predicted_px, observed_px=observed_px,
                           side_px=640, direct_px=observed_px, chained_px=observed_px, direct_error=1.0,
                           chained_error=1.0, contrast=0.0, decisive=True)

    monkeypatch.setattr(video_module, "observed_stroke", look)
    cfg = ArticulationConfig()
    window = _seen_strokes(door, np.ones((480, 640), dtype=bool), None, camera, np.arange(70), cfg, 0)  # type: ignore[arg-type]
    assert looked == [(20, 50)]  # the largest stroke (the first of two equal ones) is not looked at
    assert window == ((9, 51) if kept else (10, 20))  # the values' own window, or the opening stroke's
    off = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, stroke_reversal_frac=0.0))
    assert _seen_strokes(door, np.ones((480, 640), dtype=bool), None, camera, np.arange(70), off, 0) == (9, 51)  # type: ignore[arg-type]


@pytest.mark.parametrize("share", [-0.1, 0.6])
def test_held_stroke_share_out_of_range_is_rejected(share: float) -> None:
    from arti3d.articulate.flow_fit import FlowTrackConfig

    with pytest.raises(ValueError, match="held_stroke_share must be in"):
        FlowTrackConfig(held_stroke_share=share)


def test_a_door_shut_only_halfway_back_is_still_one_motion() -> None:
    door = _opened_held_shut(rest_after=20.0)  # closes from 30 to 20: a third of its range
    assert held_strokes(door, (10, 20), [(40, 50)], 0.25) == [(40, 50)]
    assert held_strokes(door, (10, 20), [(40, 50)], 0.4) == []  # 10 of 30 deg is under 0.4 of the range


def test_moving_window_is_where_the_flow_moves_and_the_values_change() -> None:
    span = np.arange(0, 200, dtype=np.int64)
    assert moving_window((0, 120), (90, 140), span, 3) == (90, 120)  # a hand passes over the lid before it turns
    assert moving_window((10, 20), None, span, 3) == (10, 20)  # values never change: the flow's window
    assert moving_window((10, 20), (30, 40), span, 3) == (10, 20)  # they do not meet: the flow's window
    # they meet on one frame only: fewer than 3 analysed frames move, nothing to report
    assert moving_window((10, 44), (44, 60), span, 3) is None
    # the count is of analysed frames: with stride 4, frames 40-48 hold 3 of them (40, 44, 48)
    assert moving_window((40, 48), None, np.arange(0, 200, 4, dtype=np.int64), 3) == (40, 48)
    assert moving_window((41, 48), None, np.arange(0, 200, 4, dtype=np.int64), 3) is None



def _side_matches(side: NDArray[np.float64], a: tuple[float, float], b: tuple[float, float], tol_px: float) -> bool:
    ends = side.reshape(2, 2)
    return bool(min(np.abs(ends - [a, b]).max(), np.abs(ends - [b, a]).max()) <= tol_px)


def test_outline_sides_are_the_quadrilateral_of_a_part_seen_in_perspective() -> None:
    from arti3d.articulate.flow_track import outline_sides
    from arti3d.articulate.hypotheses import mask_outline_px

    corners = [(200.0, 100.0), (420.0, 130.0), (410.0, 330.0), (210.0, 380.0)]
    mask = polygon_to_mask(np.array(corners), 480, 640)
    outline = mask_outline_px(mask)
    assert outline is not None
    sides = outline_sides(outline)
    assert len(sides) == 4
    for i in range(4):  # each true side found to within the mask's pixel rounding
        assert any(_side_matches(s, corners[i], corners[(i + 1) % 4], 3.0) for s in sides)
    # a rounded front (an ellipse) still gives four sides: its minimum-area box when no four corners stand out
    yy, xx = np.mgrid[0:480, 0:640]
    blob = ((xx - 320) / 120.0) ** 2 + ((yy - 240) / 60.0) ** 2 <= 1.0
    blob_outline = mask_outline_px(blob)
    assert blob_outline is not None
    rounded = outline_sides(blob_outline)
    assert len(rounded) == 4
    ends = np.concatenate([s.reshape(2, 2) for s in rounded])
    assert np.all(np.abs(ends[:, 0] - 320) <= 125) and np.all(np.abs(ends[:, 1] - 240) <= 65)
    assert outline_sides(np.zeros((2, 2))) == []


def _hands_on_the_door(camera: Camera, edge: tuple[int, int], every: int = 3) -> HandsOnFrames:
    """A hand at the middle of the door's edge between corners ``edge`` (0-1 top, 2-3 bottom...), looked for on
    every ``every``-th frame as the pipeline does (the frames here are the positions themselves)."""
    angles = np.radians(np.linspace(0.0, OPENING_DEG, N))

    def hand(position: NDArray[np.uint8]) -> NDArray[np.float64]:
        corners = rotate_points(_door_corners(), HINGE_POINT, HINGE_DIRECTION, [angles[int(position[0, 0, 0])]])[0]
        return camera.project(corners[list(edge)].mean(axis=0)[None])

    return HandsOnFrames(lambda i: np.full((1, 1, 3), i, np.uint8), hand, every)


def test_the_hinge_lies_far_from_the_hands_that_turn_the_door(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, OPENING_DEG)

    def hinge_offset_m(hands: HandsOnFrames | None) -> float:
        out = articulate_video(detections, small_camera, ArticulationConfig(), timestamps_s=TIMES,
                               flow=_video_flow(frames, detections), hands_at=hands)
        art = max(out.articulations, key=lambda a: a.confidence)
        assert art.kind == "rotation"
        d = np.asarray(art.axis.direction)
        offset = np.asarray(art.axis.point_m) - HINGE_POINT
        return float(np.linalg.norm(offset - (offset @ d) * d))

    # a hand at the free edge (corners 1-2) agrees with the flow: the hinge stays on the left edge
    assert hinge_offset_m(None) < 0.05
    assert hinge_offset_m(_hands_on_the_door(small_camera, (1, 2))) < 0.05
    # hands held over the left edge cannot turn the door about it: the hinge goes to the side farthest from them,
    # the right edge, half a metre away (measured: 0.50 m)
    held_at_hinge = _hands_on_the_door(small_camera, (0, 3))
    assert hinge_offset_m(held_at_hinge) == pytest.approx(0.5, abs=0.1)
    assert held_at_hinge(1) is None and held_at_hinge(3) is not None  # every third frame is looked at


def test_hinge_lever_is_the_hands_distance_over_the_parts_width() -> None:
    from arti3d.articulate.flow_track import hinge_lever

    square = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    left = np.array([[0.0, 0.0], [0.0, 100.0]])
    middle = np.array([[50.0, 0.0], [50.0, 100.0]])
    at_handle = np.array([[90.0, 50.0], [95.0, 40.0], [10.0, 50.0]])  # two of three at the right edge
    assert hinge_lever(left, at_handle, square) == pytest.approx(0.9)
    assert hinge_lever(middle, at_handle, square) == pytest.approx(0.4)  # a middle hinge: half a width at most
    assert hinge_lever(left, np.zeros((0, 2)), square) == 0.0


def _boxed(track_id: int, confidence: float, moving: tuple[int, int], box: tuple[float, float, float, float],
           hinge: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> Articulation:
    """A rotation over frames 0-79 whose projected part box is ``box`` at every frame."""
    n = 80
    art = _articulation(track_id, confidence, moving)
    return dataclasses.replace(
        art, frames=tuple(range(n)), angle_deg=(0.0,) * n, interpolated=(False,) * n, inliers=(True,) * n,
        iou=(0.9,) * n, axis_lines_px=(None,) * n, part_boxes_px=(box,) * n,
        axis=Axis3D.from_point_direction([0.0, 0.0, 2.0], list(hinge)))


RULE = FragmentRule(gap_s=1.0, axis_deg=30.0, inside_min=0.5)
#: A thin box inside PART (a lid seen edge-on as it shuts onto its base), and one beside it.
LID_EDGE = (110.0, 150.0, 190.0, 170.0)


def test_a_successive_fragment_of_a_part_is_dropped_with_its_duplicates() -> None:
    lid = _boxed(0, 0.6, (10, 30), LID_EDGE)
    base = _boxed(1, 0.4, (35, 45), PART, hinge=(0.0, 0.95, 0.31))  # 18 deg off, 5 frames later
    echo = _boxed(2, 0.3, (38, 50), PART, hinge=(1.0, 0.0, 0.0))  # the fragment's duplicate (other hinge)
    boxes = {0: LID_EDGE, 1: PART, 2: PART}
    (kept,) = one_per_part([lid, base, echo], boxes, iou_min=0.3, fragments=RULE)
    assert kept.track_id == 0 and kept.moving_frames == (10, 45)  # the lid, moving over both windows
    # without the rule the fragment and its group stay (the lead's box has IoU 0.11 with theirs)
    assert one_per_part([lid, base, echo], boxes, iou_min=0.3) == [lid, base]
    # the same holds with the fragment first in time
    early = _boxed(1, 0.4, (0, 6), PART)
    (kept,) = one_per_part([early, lid], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=RULE)
    assert kept.track_id == 0 and kept.moving_frames == (0, 30)
    # a moving region's fragment (an arm reaching in before the drawer moves) is dropped, not followed
    reach = dataclasses.replace(early, source="motion")
    assert one_per_part([reach, lid], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=RULE) == [lid]


@pytest.mark.parametrize("later", [
    _boxed(1, 0.4, (70, 79), PART),  # 40 frames (1.3 s) after the lead stops: a second interaction
    _boxed(1, 0.4, (35, 45), PART, hinge=(1.0, 0.0, 0.0)),  # a hinge 90 deg off: another part
    _boxed(1, 0.4, (35, 45), ELSEWHERE),  # elsewhere at the junction
    _boxed(1, 0.4, (25, 45), PART),  # overlapping in time: one_per_part's duplicate test decides
], ids=["late", "other-hinge", "elsewhere", "overlapping"])
def test_articulations_that_do_not_continue_the_lead_are_kept(later: Articulation) -> None:
    lid = _boxed(0, 0.6, (10, 30), LID_EDGE)
    assert one_per_part([lid, later], {0: LID_EDGE, 1: later.part_boxes_px[0]}, iou_min=0.3,  # type: ignore[index]
                        fragments=RULE) == [lid, later]


def test_by_default_a_part_has_one_joint_whatever_its_fragments_hinge() -> None:
    # the demo's real laptop clip: the lid's last press, tracked on its own, is read about a vertical hinge
    lid = _boxed(0, 0.6, (10, 30), LID_EDGE)
    press = _boxed(1, 0.4, (35, 45), PART, hinge=(1.0, 0.0, 0.0))  # 90 deg off the lid's hinge
    default = ArticulationConfig().fragment_axis_deg
    assert default is None
    rule = FragmentRule(gap_s=1.0, axis_deg=default, inside_min=0.5)
    (kept,) = one_per_part([lid, press], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=rule)
    assert kept.track_id == 0 and kept.moving_frames == (10, 45)  # one part, moving over both windows
    # the box test still tells parts apart, and with an axis limit the hinge 90 deg off is another part
    beside = _boxed(1, 0.4, (35, 45), ELSEWHERE, hinge=(1.0, 0.0, 0.0))
    assert one_per_part([lid, beside], {0: LID_EDGE, 1: ELSEWHERE}, iou_min=0.3, fragments=rule) == [lid, beside]
    assert one_per_part([lid, press], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=RULE) == [lid, press]


def test_fragment_gaps_are_measured_in_seconds_when_the_times_are_known() -> None:
    lid = _boxed(0, 0.6, (10, 30), LID_EDGE)
    later = _boxed(1, 0.4, (40, 45), PART)  # 10 frames: 0.33 s at 30 fps, 2 s at 5 fps
    slow = FragmentRule(gap_s=1.0, axis_deg=30.0, inside_min=0.5, frame_times_s={f: f / 5.0 for f in range(80)})
    assert len(one_per_part([lid, later], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=RULE)) == 1
    assert one_per_part([lid, later], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=slow) == [lid, later]


def test_a_fragment_is_judged_by_what_its_group_reports() -> None:
    # rbo_laptop01: the lid's last stroke is tracked twice; the more confident track's hinge is 90 deg off the lid's,
    # the stiller one's, which that group reports, lies 18 deg from it: the stroke continues the lid's first track
    lid = _with_stillness(_boxed(0, 0.5, (10, 30), LID_EDGE), 0.5)
    off = _with_stillness(_boxed(1, 0.6, (35, 45), PART, hinge=(1.0, 0.0, 0.0)), 0.2)
    along = _with_stillness(_boxed(2, 0.4, (35, 45), PART, hinge=(0.0, 0.95, 0.31)), 0.9)
    boxes = {0: LID_EDGE, 1: PART, 2: PART}
    (kept,) = one_per_part([lid, off, along], boxes, iou_min=0.3, fragments=RULE)
    assert kept.track_id == 0 and kept.moving_frames == (10, 45) and kept.confidence == 0.6
    # without the stiller member the group reports the hinge 90 deg off: another part
    assert one_per_part([lid, off], {0: LID_EDGE, 1: PART}, iou_min=0.3, fragments=RULE) == [lid, off]


def test_of_successive_fragments_the_one_moving_longest_is_reported_with_the_best_confidence() -> None:
    brief = _boxed(0, 0.6, (50, 60), PART)  # the detector's confident last glimpse of a door
    long = _boxed(1, 0.3, (5, 45), PART)  # the track that followed most of its swing
    (kept,) = one_per_part([long, brief], {0: PART, 1: PART}, iou_min=0.3, fragments=RULE)
    assert kept.track_id == 1 and kept.moving_frames == (5, 60) and kept.confidence == 0.6


def test_a_stitched_articulation_continues_with_the_fragments_value_changes() -> None:
    """The base (frames 0-39, 1 deg per frame) and a later fragment about the opposite axis direction (frames
    50-79, -2 deg per frame there: +2 deg per frame about the base's axis); frames 40-49 saw neither."""
    base = _boxed(0, 0.6, (5, 39), PART)
    base = dataclasses.replace(base, frames=tuple(range(40)), angle_deg=tuple(float(f) for f in range(40)),
                               interpolated=(False,) * 40, inliers=(True,) * 40, iou=(0.9,) * 40,
                               axis_lines_px=((1.0, 2.0, 3.0, 4.0),) * 40, part_boxes_px=(PART,) * 40)
    other = _boxed(1, 0.4, (50, 70), SAME_PART, hinge=(0.0, -1.0, 0.0))
    other = dataclasses.replace(other, frames=tuple(range(50, 80)),
                                angle_deg=tuple(100.0 - 2.0 * (f - 50) for f in range(50, 80)),
                                interpolated=(False,) * 30, inliers=(True,) * 30, iou=(0.8,) * 30,
                                axis_lines_px=(None,) * 30, part_boxes_px=(SAME_PART,) * 30)
    out = stitched(base, other)
    assert out.frames == tuple(range(80)) and out.moving_frames == (5, 70)
    assert out.angle_deg is not None
    np.testing.assert_allclose(out.angle_deg[:40], np.arange(40.0))
    np.testing.assert_allclose(out.angle_deg[40:50], 39.0)  # held over the unseen stretch
    np.testing.assert_allclose(out.angle_deg[50:], 39.0 + 2.0 * np.arange(30.0))
    assert out.interpolated[40:50] == (True,) * 10 and out.interpolated[50:] == (False,) * 30
    assert out.iou[45] == 0.0 and out.iou[60] == 0.8 and out.part_boxes_px is not None
    assert out.part_boxes_px[45] is None and out.part_boxes_px[60] == SAME_PART
    assert set(out.axis_lines_px) == {(1.0, 2.0, 3.0, 4.0)}  # one 3D axis: one 2D line
    assert out.axis == base.axis and out.track_id == 0


# ------------------------------------------------------------------------------ hiding more confident parts
def _with_static_neighbour(detections: list[list[FrameDetection]]) -> list[list[FrameDetection]]:
    """Each frame's detections plus a still region (a table top, a cabinet front) right of the door whose mask
    reaches over the strip its free edge sweeps (x 145-189 of the door's 128-189 at the start, 128-154 at the
    end): flow of the door inside it."""
    mask = np.zeros((H, W), dtype=bool)
    mask[100:190, 145:215] = True
    plane = Plane.from_point_normal(np.array([0.3, 0.1, 2.4]), np.array([0.0, 0.0, -1.0]))
    return [frame + [FrameDetection(frame_index=k, box_xyxy_px=(145.0, 100.0, 215.0, 190.0), score=0.6,
                                    kind="rotation", mask=mask_to_rle(mask), plane_normal=plane.normal,
                                    plane_offset_m=plane.offset_m,
                                    rotation_axis=line_params_from_points(np.array([145.0, 100.0]),
                                                                          np.array([145.0, 190.0]),
                                                                          np.array([180.0, 145.0])))]
            for k, frame in enumerate(detections)]


def test_a_still_neighbour_moved_only_by_a_turning_doors_pixels_is_dropped(small_camera: Camera) -> None:
    frames, detections = _clip(small_camera, OPENING_DEG)
    both = _with_static_neighbour(detections)
    flow = _video_flow(frames, both)
    cfg = dataclasses.replace(ArticulationConfig(), motion_tracks=dataclasses.replace(
        ArticulationConfig().motion_tracks, enabled=False))
    out = articulate_video(both, small_camera, cfg, timestamps_s=TIMES, flow=flow)
    assert len(out.tracks) == 2
    (door,) = out.articulations  # the neighbour's flow, with the door's box hidden, is still
    assert door.kind == "rotation" and out.tracks[door.track_id].detection_indices[0] == 0
    # without the rule the neighbour is articulated, unless the stroke check drops it as well (its pixels moved
    # 2.6 px of the image's 320 between its extreme fitted states): that check is off here, to test the rule alone
    shown = dataclasses.replace(cfg, hide_stronger_parts=False,
                                flow=dataclasses.replace(cfg.flow, min_stroke_frac=0.0))
    assert len(articulate_video(both, small_camera, shown, timestamps_s=TIMES, flow=flow).articulations) == 2


# ------------------------------------------------------------------------------ occluders at the later frame
def test_part_pixels_an_arm_covers_by_the_later_frame_are_not_sampled(small_camera: Camera) -> None:
    """A still door with an arm (a bar of its own texture) sweeping over it at 8 px per frame: the door's pixels
    the arm covers by a pair's later frame have no match there, and their flow follows the arm. They are left
    out (also those the flow carries under it), as the arm's own pixels are at the earlier frame."""
    from arti3d.articulate.flow_track import track_flow_samples
    from arti3d.articulate.observations import observe_track
    from arti3d.results import Track

    frames, detections = _clip(small_camera, 0.0)
    arm = _texture(np.random.default_rng(7), H, W)
    occluders = []
    for k, frame in enumerate(frames):
        x0 = 90 + 8 * k
        cover = np.zeros((H, W), dtype=bool)
        cover[105:135, x0:x0 + 40] = True
        frame[cover] = arm[cover][:, None]
        occluders.append(cover)
    flow = _video_flow(frames, detections)
    track = Track(track_id=0, kind="rotation", frames=tuple(range(N)), detection_indices=(0,) * N)
    obs = observe_track(track, detections, {k: k for k in range(N)}, np.arange(N, dtype=np.int64), small_camera,
                        ArticulationConfig(), occluders, TIMES)
    assert obs is not None
    samples = track_flow_samples(obs, flow, small_camera, occluders, max_points=400)
    moved = np.concatenate([np.linalg.norm(r, axis=1) for r in samples.residuals_px])
    # every sampled pixel of the still door stays still (measured: largest 0.05 px; 2.8 px with the pixels the arm
    # covers at the later frame kept, 0.5 % of them above 1 px)
    assert moved.size > 1000 and float(moved.max()) < 0.5


def test_a_part_has_one_joint_so_a_fragment_of_the_other_type_is_dropped() -> None:
    """The last press shutting a laptop lid (a few degrees about a far hinge) moves its pixels alike and reads as
    a slide, more confident than the long turn before it: the turn is reported, with its own confidence."""
    lid = _boxed(0, 0.25, (10, 40), PART)
    press = dataclasses.replace(_boxed(1, 0.35, (45, 52), SAME_PART), kind="translation", angle_deg=None,
                                displacement_m=(0.0,) * 80)
    kept = one_per_part([lid, press], {0: PART, 1: SAME_PART}, iou_min=0.3, fragments=RULE)
    assert [(a.track_id, a.kind, a.confidence) for a in kept] == [(0, "rotation", 0.25)]
    assert kept[0].moving_frames == (10, 40)  # not followed across a fragment of the other type
    # the longer motion decides the type: a long slide keeps its type over a brief turn after it
    drawer = dataclasses.replace(press, moving_frames=(5, 40))
    flick = dataclasses.replace(lid, confidence=0.5, moving_frames=(45, 50))
    assert [a.track_id for a in one_per_part([drawer, flick], {0: PART, 1: SAME_PART}, iou_min=0.3,
                                             fragments=RULE)] == [1]


# ------------------------------------------------------------------------------------- hands that move with it
def test_hand_agreement_is_the_share_of_the_hands_motion_a_candidate_predicts(small_camera: Camera) -> None:
    """A hand on the test door's free edge, seen every third frame: predicted exactly by the door's own turn (1),
    not at all by a door that stays (0); a hand resting but for one 12 px shift is predicted worse by the turn than
    by nothing (< 0)."""
    from arti3d.articulate.flow_track import hand_following
    from arti3d.articulate.hypotheses import Hypothesis
    from arti3d.articulate.motion_fit import FitSummary
    from arti3d.articulate.search import FrameFit
    from arti3d.articulate.solve import Solution

    corners = _door_corners()
    plane = Plane.from_point_normal(corners.mean(axis=0), np.cross(corners[1] - corners[0], corners[3] - corners[0]))
    hyp = Hypothesis(kind="rotation", reference_position=0, plane=plane,
                     axis=Axis3D.from_point_direction(HINGE_POINT, HINGE_DIRECTION),
                     outline_px=small_camera.project(corners), outline_m=corners,
                     axis_px=small_camera.project(corners[[0, 3]]), direction_source="flow")
    positions = np.arange(N, dtype=np.int64)
    angles = np.radians(np.linspace(0.0, OPENING_DEG, N))

    def solution(values: NDArray[np.float64]) -> Solution:
        summary = FitSummary(inliers=np.ones(N, dtype=bool), r2=1.0, slope=0.0, normalised_slope=0.0,
                             inlier_fraction=1.0, mean_iou=1.0, score=1.0, accepted=True, reason="")
        return Solution(hyp, FrameFit(values=values, iou=np.ones(N)), summary)

    edge = 0.5 * (corners[1] + corners[2])  # the middle of the free edge, where a hand pulls
    held = [(int(p), small_camera.project(rotate_points(edge[None], HINGE_POINT, HINGE_DIRECTION,
                                                        [angles[p]])[0])) for p in range(0, N, 3)]
    turning, still = solution(angles), solution(np.zeros(N))
    moved_px = sum(float(np.linalg.norm(b[1] - a[1])) for a, b in zip(held[:-1], held[1:], strict=True))
    assert moved_px > 20.0
    assert hand_following(turning, held, positions, small_camera, 1.0) == pytest.approx(1.0, abs=1e-6)
    assert hand_following(still, held, positions, small_camera, 1.0) == pytest.approx(0.0, abs=1e-9)
    resting = [(p, held[0][1]) for p, _ in held[:3]] + [(p, held[0][1] + 12.0) for p, _ in held[3:]]
    assert hand_following(turning, resting, positions, small_camera, 1.0) < 0.0
    # too little motion of the hands in all: no verdict
    assert hand_following(turning, held, positions, small_camera, moved_px + 1.0) is None


def test_a_motion_region_no_hand_comes_near_while_hands_are_in_view_is_dropped(small_camera: Camera) -> None:
    """A region in the image's corner (a head the segmenter missed) moving while the only hand seen works on a
    door across the image: no part; with a hand at its edge, or no hand found at all, nothing is decided."""
    from arti3d.articulate.motion_tracks import MotionTrackConfig
    from arti3d.articulate.video import _far_from_hands

    region = _boxed(5, 0.2, (10, 30), (0.0, 180.0, 60.0, 240.0))
    positions = {f: f for f in range(N)}
    cfg = MotionTrackConfig()  # 10 frames looked at, reach 0.1 of the diagonal (40 px at 320x240)

    def hands(at: tuple[float, float] | None) -> HandsAt:
        return lambda p: None if p % 3 else (np.zeros((0, 2)) if at is None else np.array([at]))

    assert _far_from_hands(region, region.part_boxes_px[0], hands((250.0, 60.0)), positions, small_camera, cfg)
    assert not _far_from_hands(region, region.part_boxes_px[0], hands((90.0, 200.0)), positions, small_camera, cfg)
    assert not _far_from_hands(region, region.part_boxes_px[0], hands(None), positions, small_camera, cfg)
    off = dataclasses.replace(cfg, hand_frames=0)
    assert not _far_from_hands(region, region.part_boxes_px[0], hands((250.0, 60.0)), positions, small_camera, off)
    with pytest.raises(ValueError, match="hand_frames"):
        MotionTrackConfig(hand_frames=-1)
