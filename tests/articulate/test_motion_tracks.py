"""Candidate parts from motion alone, on rendered frames whose flow is real: a textured rectangle that rests, then
slides over a textured background (DIS flow, ``arti3d.flow.VideoFlow``)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.articulate.motion_tracks import MotionTrackConfig, covered, motion_confirmed, motion_detections
from arti3d.flow import VideoFlow
from arti3d.geometry.boxes import box_iou
from arti3d.geometry.masks import rle_to_mask
from arti3d.results import FrameDetection

from .flow_scenes import X0, X1, Y0, Y1, H, N, W, render_frames, slide, swing, texture

FRAMES = 14
#: The rectangle rests until frame 6, then slides right by 3 px a frame (9 px per flow pair at 30 fps).
START = 6
TIMES = [k / 30 for k in range(FRAMES)]


def _left(k: int) -> float:
    return X0 + 3.0 * max(0, k - START)


def _frames(seed: int = 0) -> list[NDArray[np.uint8]]:
    rng = np.random.default_rng(seed)
    background, part = texture(rng, H, W), texture(rng, Y1 - Y0, X1 - X0)
    frames = []
    for k in range(FRAMES):
        place = np.array([[1.0, 0.0, _left(k)], [0.0, 1.0, Y0]])
        warped = cv2.warpAffine(part, place, (W, H), flags=cv2.INTER_LINEAR)
        inside = cv2.warpAffine(np.ones_like(part), place, (W, H), flags=cv2.INTER_NEAREST) > 0
        frames.append(np.repeat(np.where(inside, warped, background)[:, :, None], 3, axis=2))
    return frames


@pytest.fixture(scope="module")
def flow() -> VideoFlow:
    frames = _frames()
    return VideoFlow(lambda i: frames[i], TIMES)


def _records(flow: VideoFlow, detections: list[list[FrameDetection]] | None = None,
             occluders: list[NDArray[np.bool_] | None] | None = None,
             config: MotionTrackConfig | None = None) -> list[list[FrameDetection]]:
    return motion_detections(flow, FRAMES, W, H, detections or [[] for _ in range(FRAMES)], occluders,
                             list(range(100, 100 + FRAMES)), config)


def _moves(p: int, flow: VideoFlow) -> bool:
    q = flow.partner(p)
    return q is not None and _left(q) != _left(p)


ANYWHERE = MotionTrackConfig()  # the default: frames without a person take any moving region
PERSON_NEEDED = MotionTrackConfig(require_person=True)


def test_with_require_person_no_region_is_a_candidate_without_a_person_in_view(flow: VideoFlow) -> None:
    assert any(_records(flow))  # by default the rectangle is found without any person mask
    assert all(frame == [] for frame in _records(flow, config=PERSON_NEEDED))  # no person masks at all
    nobody = [np.zeros((H, W), dtype=bool)] * FRAMES
    assert all(frame == [] for frame in _records(flow, occluders=nobody, config=PERSON_NEEDED))  # empty masks


def test_the_sliding_rectangle_is_found_where_it_moves(flow: VideoFlow) -> None:
    out = _records(flow, config=ANYWHERE)
    assert len(out) == FRAMES
    for p, frame in enumerate(out):
        if not _moves(p, flow):  # pairs 0-3 (the rectangle rests until 6) and the last frame (no partner)
            assert frame == [], p
            continue
        assert len(frame) == 1, p
        rec = frame[0]
        assert rec.frame_index == 100 + p and rec.score == MotionTrackConfig().score and rec.kind == "rotation"
        part = (_left(p), float(Y0), _left(p) + (X1 - X0), float(Y1))  # where it is in the pair's first frame
        assert float(box_iou([rec.box_xyxy_px], [part])[0, 0]) > 0.5, (p, rec.box_xyxy_px, part)
        assert rec.mask is not None and rle_to_mask(rec.mask).shape == (H, W)
        # no detection to borrow a plane from: one facing the camera at the default depth
        assert rec.plane_normal == (0.0, 0.0, 1.0) and rec.plane_offset_m == MotionTrackConfig().default_depth_m
    assert sum(bool(frame) for frame in out) == sum(_moves(p, flow) for p in range(FRAMES))  # pairs 4-12


def test_a_person_covering_the_rectangle_removes_it(flow: VideoFlow) -> None:
    person = np.zeros((H, W), dtype=bool)
    person[Y0 - 5:Y1 + 5, X0 - 5:X1 + 40] = True  # the rectangle over its whole slide
    assert all(frame == [] for frame in _records(flow, occluders=[person] * FRAMES))


def test_a_moving_region_must_be_near_a_person_when_there_is_one(flow: VideoFlow) -> None:
    far, near = np.zeros((H, W), dtype=bool), np.zeros((H, W), dtype=bool)
    far[:, W - 10:] = True  # the right edge: 40+ px from the rectangle (reach: 12 % of the diagonal, 36 px)
    near[Y1:Y1 + 10, X0:X1] = True  # a hand just below it
    assert all(frame == [] for frame in _records(flow, occluders=[far] * FRAMES))
    found = _records(flow, occluders=[near] * FRAMES)
    assert [bool(frame) for frame in found] == [_moves(p, flow) for p in range(FRAMES)]


def test_the_plane_of_an_overlapping_detection_is_borrowed(flow: VideoFlow) -> None:
    part = FrameDetection(frame_index=0, box_xyxy_px=(float(X0), float(Y0), float(X1 + 30), float(Y1)), score=0.9,
                          kind="translation", plane_normal=(0.6, 0.0, 0.8), plane_offset_m=1.5)
    elsewhere = FrameDetection(frame_index=0, box_xyxy_px=(0.0, 0.0, 30.0, 30.0), score=0.9, kind="rotation",
                               plane_normal=(0.0, 0.0, 1.0), plane_offset_m=3.0)
    dets = [[dataclasses.replace(elsewhere, frame_index=100 + p), dataclasses.replace(part, frame_index=100 + p)]
            for p in range(FRAMES)]
    out = _records(flow, detections=dets, config=ANYWHERE)
    moving = [frame[0] for frame in out if frame]
    assert moving and all(r.plane_normal == (0.6, 0.0, 0.8) and r.plane_offset_m == 1.5 for r in moving)


def _offered(box: tuple[float, float, float, float], score: float) -> list[list[FrameDetection]]:
    return [[FrameDetection(frame_index=100 + p, box_xyxy_px=box, score=score, kind="translation")]
            for p in range(FRAMES)]


PART_BOX = (float(X0 - 5), float(Y0 - 5), float(X1 + 40), float(Y1 + 5))  # the rectangle's whole path


def test_a_candidate_holding_a_moving_region_is_confirmed_only_where_it_moves(flow: VideoFlow) -> None:
    records = _records(flow, config=ANYWHERE)
    offered = _offered(PART_BOX, 0.6)
    out = motion_confirmed(offered, [[] for _ in range(FRAMES)], records, ANYWHERE)
    assert [len(frame) for frame in out] == [int(_moves(p, flow)) for p in range(FRAMES)]
    assert all(frame[0] is offered[p][0] for p, frame in enumerate(out) if frame)  # unchanged, its own score


def test_candidates_elsewhere_too_large_or_beside_a_kept_detection_are_not_confirmed(flow: VideoFlow) -> None:
    records = _records(flow, config=ANYWHERE)
    none: list[list[FrameDetection]] = [[] for _ in range(FRAMES)]
    assert not any(motion_confirmed(_offered((0.0, 0.0, 40.0, 40.0), 0.6), none, records, ANYWHERE))  # elsewhere
    whole = (0.0, 0.0, float(W), float(H))  # holds the region, but the region is a speck of it
    assert not any(motion_confirmed(_offered(whole, 0.6), none, records, MotionTrackConfig(rescue_cover_min=0.5)))
    kept = _offered(PART_BOX, 0.9)  # the detector kept the part: a second look's duplicate is not wanted
    assert not any(motion_confirmed(_offered(PART_BOX, 0.6), kept, records, ANYWHERE))
    with pytest.raises(ValueError, match="as many frames"):
        motion_confirmed(_offered(PART_BOX, 0.6)[:3], none, records, ANYWHERE)


def test_a_region_inside_a_kept_box_is_covered() -> None:
    region = (10.0, 10.0, 30.0, 30.0)
    assert covered(region, [(0.0, 0.0, 40.0, 40.0)])
    assert covered(region, [(0.0, 0.0, 18.0, 40.0)])  # 0.4 of it inside (covered_min 0.3)
    assert not covered(region, [(0.0, 0.0, 14.0, 40.0)])  # 0.2 inside
    assert not covered(region, [(40.0, 40.0, 60.0, 60.0)]) and not covered(region, [])
    assert not covered(region, [(0.0, 0.0, 18.0, 40.0)], MotionTrackConfig(covered_min=0.5))


def test_disabled_candidates_are_none(flow: VideoFlow) -> None:
    assert _records(flow, config=MotionTrackConfig(enabled=False)) == [[] for _ in range(FRAMES)]


def _first_boxes(motion: object, config: MotionTrackConfig) -> list[tuple[float, float, float, float]]:
    """Each analysed frame's moving-region box (the scene's rectangle moved by ``motion``, 30 fps, no people)."""
    frames = render_frames(motion)  # type: ignore[arg-type]
    flow = VideoFlow(lambda i: frames[i], [k / 30 for k in range(N)])
    out = motion_detections(flow, N, W, H, [[] for _ in range(N)], None, list(range(N)), config)
    return [frame[0].box_xyxy_px for frame in out if frame]


def test_a_turning_part_region_grows_towards_its_hinge() -> None:
    # the door closes about its left edge (x = 80): its flow falls from 9.5 px at its free edge to 0 at the hinge.
    # Above 5 px only its fast share moves; the region grows into the slower pixels that move its way.
    fast = _first_boxes(swing, MotionTrackConfig(min_flow_px=5.0, grow_share=0.0))
    grown = _first_boxes(swing, MotionTrackConfig(min_flow_px=5.0))
    assert len(fast) == len(grown) >= 4
    for (fx0, fy0, fx1, fy1), (gx0, gy0, gx1, gy1) in zip(fast, grown, strict=True):
        assert fx0 > X0 + 30  # the fast share: 5 px is reached 42 px from the hinge
        assert X0 + 10 < gx0 < fx0 - 15, (fx0, gx0)  # at 35 % of the region's speed: about 21 px from the hinge
        assert abs(gx1 - fx1) <= 3 and abs(gy0 - fy0) <= 3 and abs(gy1 - fy1) <= 3  # the rest of the box stays


def test_a_sliding_part_region_barely_grows() -> None:
    # a slide moves alike all over and stops at its outline: the surroundings do not move its way
    fast = _first_boxes(slide, MotionTrackConfig(min_flow_px=5.0, grow_share=0.0))
    grown = _first_boxes(slide, MotionTrackConfig(min_flow_px=5.0))
    assert len(fast) == len(grown) >= 4
    for a, b in zip(fast, grown, strict=True):
        assert max(abs(x - y) for x, y in zip(a, b, strict=True)) <= 4, (a, b)  # the door's grew by 20 or more


def test_growing_never_takes_a_persons_pixels() -> None:
    person = np.zeros((H, W), dtype=bool)
    person[:, : X0 + 25] = True  # covers the door's slow share next to its hinge
    frames = render_frames(swing)
    flow = VideoFlow(lambda i: frames[i], [k / 30 for k in range(N)])
    cfg = MotionTrackConfig(min_flow_px=5.0, person_reach_frac=0.5)
    out = motion_detections(flow, N, W, H, [[] for _ in range(N)], [person] * N, list(range(N)), cfg)
    grow_px = round(cfg.person_grow_frac * float(np.hypot(W, H)))
    boxes = [frame[0].box_xyxy_px for frame in out if frame]
    assert boxes and all(box[0] >= X0 + 25 + grow_px - 1 for box in boxes), boxes


@pytest.mark.parametrize("kwargs", [{"grow_share": 1.0}, {"grow_share": -0.1}, {"grow_cos": 1.5}])
def test_config_rejects_bad_growth_values(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="grow_share must lie in"):
        MotionTrackConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs", [{"min_flow_px": 0.0}, {"min_area_frac": 1.0}, {"score": 0.0},
                                    {"default_depth_m": -1.0}, {"person_reach_frac": 0.0},
                                    {"contradiction_iou_min": 1.5}])
def test_config_rejects_bad_values(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="MotionTrackConfig: min_flow_px > 0"):
        MotionTrackConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs", [{"rescue_inside_min": -0.1}, {"rescue_cover_min": 2.0},
                                    {"rescue_overlap_max": -1.0}, {"covered_min": 1.5}])
def test_config_rejects_bad_rescue_values(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="rescue_inside_min, rescue_cover_min"):
        MotionTrackConfig(**kwargs)  # type: ignore[arg-type]
