"""Candidate parts from motion alone, for where the detector misses. Frame: working pixels; camera metres.

For every analysed frame with a flow partner, the camera-compensated flow magnitude (``arti3d.flow``) marks
the pixels that move relative to the room: above ``min_flow_px`` and ``noise_factor`` times the frame's median,
on textured pixels, outside people (their masks grown, as flow bleeds across an arm's outline). After a
morphological closing, each connected region larger than ``min_area_frac`` of the image that touches the
neighbourhood of a person (parts are moved by hands; in a frame without a person mask any region counts,
unless ``require_person``) becomes a detection-like record: its box and mask, the plane of the detector's
best-overlapping detection in that frame when there is one, else a plane facing the camera at
``default_depth_m``. These records are tracked like detections and explained by their flow like any track
(:func:`arti3d.articulate.flow_track.solve_track_by_flow`); their articulations say ``source="motion"``.

A region of moving pixels is the moving share of the part (pixels near a hinge move little); its box is smaller
than the part's. Each region grows once (``grow_share``) into the connected textured pixels outside people that
move its way at 35 % of its speed or more: a hinged part's pixels slow down towards its hinge, so the grown
region reaches nearer the hinge and its flow shows the hinge's gradient; a drawer's front moves alike all over
and stops at its outline, so its region barely grows. The threshold above (four times the frame's median flow
under a hand-held camera) otherwise keeps only the free edge of a door, whose flow a slide explains as well.

The same regions confirm candidate detections from elsewhere (:func:`motion_confirmed`): a candidate whose box
holds most of a moving region's box in its frame, where no kept detection overlaps it, is tracked with the kept
ones. The pipeline's candidates are the detector's answers on the frame mirrored left-right
(``arti3d.detect.mirror``, ``RunConfig.flip_rescue``), looked for only where a region lies outside every kept
detection. On real footage the moving part's score sits around the threshold (0.1-0.45 on the dev set), and the
mirrored view moves it across (benchmarks/RESULTS.md, session 20); a moving region alone is only the fast share of
the part, without its hinge or its plane, where a detection has both. A static candidate is never taken: nothing
moves in it. The same frame's detections under the threshold, as candidates, made more wrong answers than they
mended (session 21: a track of weak detections is fitted as unreliably as they are scored).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.flow_fit import PairSource
from arti3d.geometry.boxes import box_iou, inside_share
from arti3d.geometry.masks import mask_to_rle, resize_mask
from arti3d.results import FrameDetection

__all__ = ["MotionTrackConfig", "covered", "motion_confirmed", "motion_detections"]


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionTrackConfig:
    """Settings of the motion candidates (see the module docstring).

    Attributes:
        enabled: build them at all.
        min_flow_px: least camera-compensated flow of a moving pixel, working pixels.
        noise_factor: ... and at least this many times the frame's median flow magnitude.
        min_texture: least structure-tensor eigenvalue of a moving pixel (``arti3d.flow.PairFlow.texture``).
        min_area_frac: least area of a moving region, as a fraction of the image.
        person_grow_frac: people's masks are grown by this fraction of the image diagonal before their pixels
            are removed.
        person_reach_frac: a region must come within this fraction of the image diagonal of a person, when the
            frame has a person mask.
        require_person: only frames with a person in view (a non-empty person mask) give records. Off by
            default: the person segmenter often misses a lone arm or hand (rbo_ikeasmall01, itaco_room_storage),
            and requiring a person there lost 9 of 23 right translation directions on the real dev set for one
            negative frame fewer (benchmarks/RESULTS.md). Off: frames without a person mask take any region.
        default_depth_m: depth of the plane given to a region that overlaps no detection.
        score: the score of the records (they are not detections: tracking needs one).
        min_moving_pairs: fewest moving frame pairs a motion track needs to be explained at all (more than a
            track of detections needs: a moving region is weaker evidence of a part than a detection).
        confidence_factor: its articulation's confidence is multiplied by this, so that where the detector found
            the part its articulation is preferred (``articulate.video.one_per_part`` keeps the more confident,
            and the most confident articulation is the video's answer).
        rescue_inside_min: a candidate detection is confirmed by motion (:func:`motion_confirmed`) when at least
            this share of a moving region's box lies inside the candidate's box,
        rescue_cover_min: ... and that region's box is at least this share of the candidate box's area (a small
            moving patch, a hand's edge, does not confirm a large box),
        rescue_overlap_max: ... and no kept detection of that frame overlaps the candidate's box at an IoU above
            this (where the detector kept the part, a second look's duplicate is not wanted).
        grow_share: a moving region grows into the connected textured pixels (outside people) that move its way
            at at least this share of its median speed along its mean direction (and at least half the moving
            threshold): a hinged part's pixels slow down towards its hinge, so the region above the threshold is
            only its fast share and the slow share tells where the hinge is; a drawer's front moves alike all
            over and stops at its edge, so its region barely grows. 0 turns it off.
        grow_cos: ... and whose own direction is within acos of this of the region's.
        covered_min: a region with at least this share of its box inside a kept detection's box is
            :func:`covered`, and no candidate is looked for for it. 0.3 looked at 403 frames of the real dev set's
            1703 again where ``rescue_inside_min`` (0.6) looked at 514, with the same answers (session 21).
        hand_frames, hand_reach_frac: where hands are looked for (``articulate_video(hands_at)``), a motion
            track's articulation is dropped when hands are found at one or more of the first ``hand_frames``
            frames of its moving window that are looked at and none comes within ``hand_reach_frac`` of the image
            diagonal of its part's box (``articulate.video._far_from_hands``): a part moves because a hand moves
            it. 0 frames turn it off.
        contradiction_overlap: a motion track's articulation is dropped when a detector track's articulation of
            the other type moves at the same time and the motion region's box lies at least this share inside
            that part's box (the region is then the moving share of that part, or of the hand moving it: one
            hand moves one part at a time; see ``articulate.video``). The region's box often reaches past the
            part's, over the arm: 0.29 inside the door's box on a3d_teaser_microwave.
        contradiction_iou_min: ... and only when that articulation explains its own detected masks over its moving
            window at a mean IoU of at least this (``articulate.video.window_iou``; the paper's inlier IoU, 0.5):
            a fit whose modelled part misses the detected one (rbo_ikeasmall01's drawer front, fitted as a turning
            panel at IoU 0.22 on bf16 detections) does not outweigh a region whose pixels slide. Every detector
            articulation that vetoes a motion region on the real dev set explains its masks at 0.66 or more. A
            detector articulation under it that the region would contradict is replaced by the region's
            (``articulate.video._judged``: one part moves one way at a time, and such a fit does not describe
            it). 0 turns the test off.
    """

    enabled: bool = True
    min_flow_px: float = 1.5
    noise_factor: float = 4.0
    min_texture: float = 1.0
    min_area_frac: float = 0.015
    person_grow_frac: float = 0.02
    person_reach_frac: float = 0.12
    require_person: bool = False
    default_depth_m: float = 2.0
    score: float = 0.5
    min_moving_pairs: int = 10
    confidence_factor: float = 0.25
    contradiction_overlap: float = 0.1
    contradiction_iou_min: float = 0.5
    hand_frames: int = 10
    hand_reach_frac: float = 0.1
    rescue_inside_min: float = 0.6
    rescue_cover_min: float = 0.1
    rescue_overlap_max: float = 0.3
    covered_min: float = 0.3
    grow_share: float = 0.35
    grow_cos: float = 0.7

    def __post_init__(self) -> None:
        if not (self.min_flow_px > 0 and self.noise_factor >= 0 and 0 < self.min_area_frac < 1
                and self.person_grow_frac >= 0 and self.person_reach_frac > 0 and self.default_depth_m > 0
                and 0 < self.score <= 1 and 0 < self.confidence_factor <= 1
                and 0 <= self.contradiction_overlap <= 1 and 0 <= self.contradiction_iou_min <= 1):
            raise ValueError("MotionTrackConfig: min_flow_px > 0, noise_factor >= 0, 0 < min_area_frac < 1, "
                             "person_grow_frac >= 0, person_reach_frac > 0, default_depth_m > 0 and "
                             "0 < score <= 1, 0 < confidence_factor <= 1, 0 <= contradiction_overlap <= 1 and "
                             "0 <= contradiction_iou_min <= 1 "
                             "are needed")
        if not (0 <= self.rescue_inside_min <= 1 and 0 <= self.rescue_cover_min <= 1
                and 0 <= self.rescue_overlap_max <= 1 and 0 <= self.covered_min <= 1):
            raise ValueError("MotionTrackConfig: rescue_inside_min, rescue_cover_min, rescue_overlap_max and "
                             f"covered_min must lie in [0, 1]. Got {self.rescue_inside_min}, {self.rescue_cover_min}, "
                             f"{self.rescue_overlap_max}, {self.covered_min}")
        if not (0 <= self.grow_share < 1 and -1 <= self.grow_cos <= 1):
            raise ValueError("MotionTrackConfig: grow_share must lie in [0, 1) and grow_cos in [-1, 1]. "
                             f"Got {self.grow_share}, {self.grow_cos}")
        if self.hand_frames < 0 or not self.hand_reach_frac >= 0:
            raise ValueError("MotionTrackConfig: hand_frames >= 0 and hand_reach_frac >= 0 are needed. "
                             f"Got {self.hand_frames}, {self.hand_reach_frac}")


def _dilated(mask: NDArray[np.bool_], radius: int) -> NDArray[np.bool_]:
    """The pixels within ``radius`` (Euclidean, pixel centres) of ``mask``: a dilation by a disc, from the exact
    distance transform (its cost does not grow with the radius, unlike a disc-shaped structuring element's)."""
    if radius <= 0 or not mask.any():
        return mask
    distance = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.asarray(distance <= radius)


#: The closing that joins a moving region's pixels (and its grown share) into one region.
_CLOSING = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))


def _moving_pixels(pair: object, person: NDArray[np.bool_] | None, cfg: MotionTrackConfig, diagonal: float
                   ) -> tuple[NDArray[np.bool_], NDArray[np.bool_] | None, NDArray[np.bool_], float]:
    """At the analysis size: the moving pixels, the (grown) person mask, the pixels a region may hold (textured,
    outside people: those it may also grow into), and the moving threshold (analysis pixels)."""
    magnitude = pair.residual_magnitude()  # type: ignore[attr-defined]
    scale = float(pair.scale)  # type: ignore[attr-defined]
    allowed = np.asarray(pair.texture, dtype=np.float32) >= cfg.min_texture  # type: ignore[attr-defined]
    h, w = magnitude.shape
    threshold = max(cfg.min_flow_px * scale, cfg.noise_factor * float(np.median(magnitude)))
    grown = None
    if person is not None:
        grown = _dilated(resize_mask(person, w, h), max(1, round(cfg.person_grow_frac * diagonal * scale)))
        allowed &= ~grown
    moving = (magnitude > threshold) & allowed
    closed = cv2.morphologyEx(moving.astype(np.uint8), cv2.MORPH_CLOSE, _CLOSING)
    opened = cv2.morphologyEx(closed, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return np.asarray(opened > 0), grown, allowed, threshold


def _grown_region(region: NDArray[np.bool_], field: NDArray[np.float32], magnitude: NDArray[np.float32],
                  allowed: NDArray[np.bool_], threshold: float, cfg: MotionTrackConfig) -> NDArray[np.bool_]:
    """``region`` (analysis size) grown into the pixels of ``allowed`` connected to it whose residual flow
    (``field``, its norm ``magnitude``) runs along the region's mean direction at ``grow_share`` of its median
    speed or more, within ``grow_cos`` of that direction (see ``MotionTrackConfig.grow_share``)."""
    inside = field[region].astype(np.float64)
    mean = inside.mean(axis=0)
    norm = float(np.hypot(mean[0], mean[1]))
    if norm <= 0:
        return region
    direction = mean / norm
    speed = float(np.median(inside @ direction))
    along = field[..., 0] * np.float32(direction[0]) + field[..., 1] * np.float32(direction[1])
    weak = (along >= max(cfg.grow_share * speed, 0.5 * threshold)) & (along >= cfg.grow_cos * magnitude) & allowed
    joined = cv2.morphologyEx((weak | region).astype(np.uint8), cv2.MORPH_CLOSE, _CLOSING)
    count, labels = cv2.connectedComponents(joined, connectivity=8)
    keep = np.zeros(count, dtype=bool)
    keep[labels[region & (joined > 0)]] = True
    keep[0] = False
    return np.asarray(keep[labels] | region)


def motion_detections(flow: PairSource, count: int, width: int, height: int,
                      detections: Sequence[Sequence[FrameDetection]],
                      occluders: Sequence[NDArray[np.bool_] | None] | None,
                      frame_indices: Sequence[int], config: MotionTrackConfig | None = None,
                      ) -> list[list[FrameDetection]]:
    """Detection-like records of the moving regions of each analysed frame (see the module docstring).

    Args:
        flow: the video's flow (``arti3d.flow.VideoFlow``).
        count: analysed frames.
        width, height: the working frames' size.
        detections: the detector's detections per analysed frame (their planes are borrowed).
        occluders: person masks per analysed frame (working size) or None.
        frame_indices: the video frame index of each analysed frame.
        config: settings.
    """
    cfg = config or MotionTrackConfig()
    out: list[list[FrameDetection]] = [[] for _ in range(count)]
    if not cfg.enabled:
        return out
    diagonal = math.hypot(width, height)
    for p in range(count):
        q = flow.partner(p)
        if q is None:
            continue
        pair = flow.pair(p, q)
        person = None if occluders is None else occluders[p]
        moving, grown, allowed, threshold = _moving_pixels(pair, person, cfg, diagonal)
        h, w = moving.shape
        field = None
        sx, sy = width / w, height / h
        labels, stats = cv2.connectedComponentsWithStats(moving.astype(np.uint8), connectivity=8)[1:3]
        reach = None
        if grown is not None and grown.any():
            reach = _dilated(grown, max(1, round(cfg.person_reach_frac * diagonal / sx)))
        elif cfg.require_person:
            continue
        for label in range(1, stats.shape[0]):
            x, y, bw, bh, area = (int(v) for v in stats[label])
            if area < cfg.min_area_frac * w * h:
                continue
            region = labels == label
            if reach is not None and not (region & reach).any():
                continue
            if cfg.grow_share > 0:
                if field is None:
                    field = pair.residual_field()  # type: ignore[attr-defined]
                region = _grown_region(region, field, pair.residual_magnitude(),  # type: ignore[attr-defined]
                                       allowed, threshold, cfg)
                ys, xs = np.nonzero(region)
                x, y, bw, bh = int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)
            box = (x * sx, y * sy, min((x + bw) * sx, width), min((y + bh) * sy, height))
            mask = resize_mask(region, width, height)
            normal, offset = _borrowed_plane(box, detections[p], cfg.default_depth_m)
            out[p].append(FrameDetection(frame_index=int(frame_indices[p]), box_xyxy_px=box, score=cfg.score,
                                         kind="rotation", mask=mask_to_rle(mask), plane_normal=normal,
                                         plane_offset_m=offset))
    return out


def motion_confirmed(candidates: Sequence[Sequence[FrameDetection]], kept: Sequence[Sequence[FrameDetection]],
                     records: Sequence[Sequence[FrameDetection]], config: MotionTrackConfig | None = None,
                     ) -> list[list[FrameDetection]]:
    """The candidate detections that motion confirms (see the module docstring), per analysed frame, unchanged
    (their own score, box, mask, plane and axis).

    Args:
        candidates: per analysed frame, detections from elsewhere (another view of the frame).
        kept: per analysed frame, the detections the run kept.
        records: per analysed frame, the moving regions (:func:`motion_detections`).
        config: settings (``rescue_*``).
    """
    cfg = config or MotionTrackConfig()
    if not (len(candidates) == len(kept) == len(records)):
        raise ValueError(f"motion_confirmed: expected as many frames of candidates, kept detections and moving "
                         f"regions. Got {len(candidates)}, {len(kept)}, {len(records)}")
    out: list[list[FrameDetection]] = [[] for _ in candidates]
    for p, (offered, frame_kept, regions) in enumerate(zip(candidates, kept, records, strict=True)):
        if not regions:
            continue
        held = np.asarray([d.box_xyxy_px for d in frame_kept], dtype=np.float64).reshape(-1, 4)
        for det in offered:
            box = np.asarray([det.box_xyxy_px], dtype=np.float64)
            if held.shape[0] and float(box_iou(box, held).max()) > cfg.rescue_overlap_max:
                continue
            if any(_confirms(r.box_xyxy_px, det.box_xyxy_px, cfg) for r in regions):
                out[p].append(det)
    return out


def _confirms(region: tuple[float, float, float, float], box: tuple[float, float, float, float],
              cfg: MotionTrackConfig) -> bool:
    """Whether a moving region's box lies inside a detection's box and is not a speck of it (the box's share: the
    share of the region's own pixels inside confirmed more false parts on the real dev set, session 21)."""
    region_area = max(0.0, region[2] - region[0]) * max(0.0, region[3] - region[1])
    box_area = max(0.0, box[2] - box[0]) * max(0.0, box[3] - box[1])
    if region_area <= 0 or box_area <= 0:
        return False
    return inside_share(region, box) >= cfg.rescue_inside_min and region_area >= cfg.rescue_cover_min * box_area


def covered(region: tuple[float, float, float, float], boxes: Sequence[tuple[float, float, float, float]],
            config: MotionTrackConfig | None = None) -> bool:
    """Whether at least ``covered_min`` of a moving region's box lies inside one of ``boxes`` (a kept detection
    holds it, or reaches into it: no candidate is looked for there)."""
    cfg = config or MotionTrackConfig()
    if (region[2] - region[0]) <= 0 or (region[3] - region[1]) <= 0:
        return True
    return any(inside_share(region, box) >= cfg.covered_min for box in boxes)


def _borrowed_plane(box: tuple[float, float, float, float], detections: Sequence[FrameDetection],
                    depth_m: float) -> tuple[tuple[float, float, float], float]:
    """The plane of the detection overlapping ``box`` most (box IoU > 0.1), else one facing the camera."""
    best, best_iou = None, 0.1
    for det in detections:
        if det.plane_normal is None or det.plane_offset_m is None:
            continue
        iou = float(box_iou(np.asarray([box]), np.asarray([det.box_xyxy_px]))[0, 0])
        if iou > best_iou:
            best, best_iou = det, iou
    if best is not None:
        assert best.plane_normal is not None and best.plane_offset_m is not None
        return best.plane_normal, float(best.plane_offset_m)
    return (0.0, 0.0, 1.0), float(depth_m)
