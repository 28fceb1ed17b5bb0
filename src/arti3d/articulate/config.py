"""Settings of the temporal optimisation (spec section 5, paper section 4.2). Units are in the field names.

Angles are radians inside the code; the degree fields here are user-facing settings converted once
(:attr:`ArticulationConfig.rotation_grid_rad` and friends).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.flow_fit import FlowTrackConfig
from arti3d.articulate.motion_tracks import MotionTrackConfig
from arti3d.track.config import TrackerConfig

__all__ = ["ArticulationConfig"]


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"ArticulationConfig.{name} must be a positive number. Got {value}")


@dataclass(frozen=True, slots=True, kw_only=True)
class ArticulationConfig:
    """How tracks are explained by one 3D plane, one 3D axis and a per-frame angle or displacement.

    Attributes:
        method: how a track is explained. ``"flow"`` (default): by the optical flow of its pixels
            (``arti3d.articulate.flow_track``: the motion that explains the flow decides rotation or translation,
            the axis and the values; a part that does not move gets no articulation), when the flow is given to
            :func:`arti3d.articulate.articulate_video`, else as ``"masks"``. ``"masks"``: the paper's
            optimisation, reprojected outlines against the detected masks (spec 5.2).
        flow: settings of the flow explanation.
        motion_tracks: candidate parts from motion alone (``arti3d.articulate.motion_tracks``), explained like
            tracks of detections when the method is "flow" and the flow is given.
        motion_tracker: how those candidates are tracked (their regions change shape as a part turns, so boxes
            are linked at a lower IoU and shorter tracks are kept).
        duplicate_iou_min: of two articulations whose moving windows overlap and whose parts' boxes overlap by
            more than this IoU, only the more confident is kept (``articulate.video.one_per_part``; flow method).
        duplicate_inside_min: ... or, both being detector tracks, where the smaller of the two boxes lies at least this
            share inside the larger: the detector boxed a part twice, whole and its lower half (a dishwasher door
            under a reaching arm, the demo's generated clip: IoU 0.30, 0.73 inside), and the half moves with the
            whole. None: not tested. Motion regions are left to the IoU: a region's box is the moving share of its
            part (with it, itaco_room_storage's drawer was reported by the detector's shorter track of it: window
            0.74 -> 0.43).
        fragment_gap_s, fragment_axis_deg, fragment_inside_min: an articulation is a *successive fragment* of a more
            confident one of the same part when its moving window starts (ends) at most ``fragment_gap_s`` after
            (before) the other's ends (starts) without overlapping it, and at the junction (the earlier's last moving
            frame, the later's first) the smaller of their parts' boxes lies at least ``fragment_inside_min`` inside the
            larger: the detector followed one part with two tracks in turn (a laptop lid closing onto its base leaves
            the lid's box for the base's). Of such a chain ``one_per_part`` (flow method) reports the fragment moving
            longest, followed across the others of its type when they are all detector tracks
            (``articulate.video.stitched``): one part has one joint, so the type of its longest motion is kept (the last
            press that shuts a laptop lid, a few degrees about a far hinge, moves the lid's pixels alike and reads as a
            slide). 2 s: twice the tracker's own reach (``merge_max_gap`` 30 analysed frames, 1 s at 30 fps); the parts
            are told apart by the box test (and the axis test when set), not by the gap (at 1 s, itaco_cabinet_door2's
            two windows, exactly 1.0 s apart, sat at the limit; 2 s changed no scored result on the dev videos and
            dropped three motion-region duplicates of parts already reported, benchmarks/RESULTS.md).
            ``fragment_axis_deg``: also require the axis direction within this of the other's (either sign; between two
            rotations or two translations); None (the default): not tested. One part has one joint, and a successive
            fragment of the other type is already taken for the same part; a hinge of the same type far off the lead's,
            in a box nested in the lead's, is more likely a wrong fit of the same part than a second part (the demo's
            real laptop clip: the lid's last press, read about a vertical hinge, was reported as a second part). With 30
            deg the dev set's scores were the same, and one part came out as two on rbo_cabinet01 (both copies), the
            mirrored itaco_room_storage and the demo clip (benchmarks/RESULTS.md, session 23).
        hide_stronger_parts: flow method: each detector track is explained again where more confident
            articulations move at the same time, with their parts' boxes hidden like people, and dropped when it
            no longer moves (``articulate.video._apart_from_stronger``: flow bleeds across a moving part's outline
            into whatever borders it).
        tracker: settings of the tracking stage (used by :func:`arti3d.articulate.articulate_video`).
        num_hypotheses: reference frames drawn per track (spec section 5.2: 5).
        seed: seed of the reference-frame draw; combined with the track id, so a track's result does not
            depend on the other tracks (the official code shares one global RNG, spec 5.2 1a).
        rotation_grid_start_deg, rotation_grid_stop_deg, rotation_grid_step_deg: the angle grid
            [start, stop) in degrees (spec 5.2 1c: -90, 180, 6 -> -90 ... 174, 45 values).
        rotation_refine_steps_deg: successive local grids around each frame's best angle, each of
            +-``refine_half_width`` steps of this size (degrees); the last step is the final resolution.
        translation_grid_start_m, translation_grid_stop_m, translation_grid_step_m: displacement grid
            [start, stop) in metres (spec 5.3: -1.0 ... 0.9, 20 values).
        translation_refine_steps_m: as ``rotation_refine_steps_deg``, in metres.
        refine_half_width: number of steps on each side of the current best in a refinement level.
        ranking_frame_stride: hypotheses are ranked by their grid score on every this-many-th observed
            frame (1: all frames); the chosen one is then fitted on all frames.
        refine_top: at most this many hypotheses (best grid scores first) are refined and tested, stopping
            at the first accepted one.
        inlier_iou: a frame is an inlier when its best reprojection IoU is strictly above this (paper: 0.5).
        min_inliers: fewest inlier frames an accepted hypothesis needs (spec 5.2 2: 5).
        min_inlier_fraction: fewest inliers as a fraction of the track's frames with a mask.
        min_r2: least coefficient of determination of the linear fit value ~ time over the inliers
            (paper: 0.4; the official code uses 0.3).
        min_abs_slope: least absolute slope of that fit, in radians (rotation) or metres (translation)
            per track duration, i.e. with time normalised to [0, 1] over the track's span: the fitted
            change of angle or displacement from the first to the last frame (paper: k > 0.1, unit
            unspecified). The slope reported in :class:`arti3d.results.FitStats` is in deg/s or m/s
            (deg/frame or m/frame when no timestamps are given).
        motion_model: the model of value ~ time behind ``min_r2`` and ``min_abs_slope``. ``"linear"`` is the
            paper's single line. ``"two_strokes"`` (default) also tries a continuous two-segment line with
            the break at any inlier frame (at least 3 inliers per side), so a part that opens and then
            closes again (or the reverse) within the clip is explained; its R^2 is the better of the two
            models and its slope test uses the larger change of the two segments. A static track still
            fails the slope test.
        continuity_window: a frame's value is compared with the robust (Theil-Sen) local trend of its
            inlier neighbours within this many observed frames on each side.
        max_jump_deg, max_jump_m: a frame further than this from that trend is searched again around
            it (see ``arti3d.articulate.search.enforce_continuity``); 0 disables the check.
        smoothing_window: the output values of inlier frames are smoothed by a local IoU-weighted linear
            fit over this many inlier frames on each side (0: raw per-frame values). Per-frame IoU
            maxima of noisy masks scatter by several degrees, most near fronto-parallel views.
        front_only: reject candidate states in which the part would show the camera its other side
            (the projected outline's winding flips), which removes the near-mirror solutions around
            +-180 degrees of nearly edge-on references. Off by default: real parts do turn their other
            side to the camera (a laptop lid opening past the line of sight); the continuity check
            handles the mirror solutions instead.
        reference_mask_window: a hypothesis' outline is that of the pixel-wise median of the unoccluded
            masks within this many analysed frames of the reference frame (0: its own mask).
        reference_normal_window: a hypothesis' plane normal is a tricube-weighted local linear fit (in
            time) of the detected normals within this many analysed frames of the reference frame,
            evaluated there (0: the reference detection's own normal).
        consensus_iterations: how many times the reference plane normal is re-estimated from all
            inlier frames' detected normals (each rotated back to the reference state by its fitted
            angle) before refitting; a refit is kept when accepted and its score is at least the
            previous one minus ``consensus_tolerance``. 0 disables it.
        consensus_tolerance: see ``consensus_iterations`` (score units, i.e. IoU).
        consensus_stop_deg: stop iterating once the normal moves by less than this (degrees).
        crop_margin_frac: the working crop is the union of the track's boxes grown by this fraction of
            its size on each side, plus ``crop_margin_px``. Masks only need to lie inside it: polygon
            pixels outside it still count (as false positives), so no margin is needed for them;
            occluder pixels outside it are not ignored.
        crop_margin_px: see ``crop_margin_frac`` (pixels).
        unexplained_score_factor: score multiplier of detections not explained by an accepted track
            (spec 5.2: 0.6).
        rewrite_explained_axes: give explained detections the 2D axis re-projected from the 3D axis
            (the official code overwrites them with the reference frame's line).
        moving_tolerance_deg, moving_tolerance_m: a frame counts as moved away from the track's start
            (or not yet at its end) when its value differs by more than this from the median of the
            first (last) three values (``Articulation.moving_frames``), or by more than
            ``moving_range_fraction`` of the values' whole range where that is larger.
    """

    method: Literal["flow", "masks"] = "flow"
    flow: FlowTrackConfig = field(default_factory=FlowTrackConfig)
    motion_tracks: MotionTrackConfig = field(default_factory=MotionTrackConfig)
    motion_tracker: TrackerConfig = field(default_factory=lambda: TrackerConfig(iou_min=0.2, min_track_frames=5))
    duplicate_iou_min: float = 0.3
    duplicate_inside_min: float | None = 0.7
    fragment_gap_s: float = 2.0
    hide_stronger_parts: bool = True
    fragment_axis_deg: float | None = None
    fragment_inside_min: float = 0.5
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    num_hypotheses: int = 5
    seed: int = 2020
    rotation_grid_start_deg: float = -90.0
    rotation_grid_stop_deg: float = 180.0
    rotation_grid_step_deg: float = 6.0
    rotation_refine_steps_deg: tuple[float, ...] = (1.5, 0.25)
    translation_grid_start_m: float = -1.0
    translation_grid_stop_m: float = 1.0
    translation_grid_step_m: float = 0.1
    translation_refine_steps_m: tuple[float, ...] = (0.025, 0.005)
    refine_half_width: int = 3
    ranking_frame_stride: int = 2
    refine_top: int = 2
    inlier_iou: float = 0.5
    min_inliers: int = 5
    min_inlier_fraction: float = 0.3
    min_r2: float = 0.4
    min_abs_slope: float = 0.1
    motion_model: Literal["linear", "two_strokes"] = "two_strokes"
    continuity_window: int = 8
    max_jump_deg: float = 15.0
    max_jump_m: float = 0.1
    smoothing_window: int = 8
    front_only: bool = False
    reference_mask_window: int = 2
    reference_normal_window: int = 15
    consensus_iterations: int = 4
    consensus_tolerance: float = 0.0
    consensus_stop_deg: float = 0.5
    crop_margin_frac: float = 0.0
    crop_margin_px: int = 1
    unexplained_score_factor: float = 0.6
    rewrite_explained_axes: bool = True
    moving_tolerance_deg: float = 2.0
    moving_tolerance_m: float = 0.01
    moving_range_fraction: float = 0.05

    def __post_init__(self) -> None:
        if self.method not in ("flow", "masks"):
            raise ValueError(f"ArticulationConfig.method must be 'flow' or 'masks'. Got {self.method!r}")
        if self.motion_model not in ("linear", "two_strokes"):
            raise ValueError(f"ArticulationConfig.motion_model must be 'linear' or 'two_strokes'. "
                             f"Got {self.motion_model!r}")
        if not isinstance(self.tracker, TrackerConfig):
            raise ValueError(f"ArticulationConfig.tracker must be a TrackerConfig. Got {type(self.tracker).__name__}")
        for name in ("num_hypotheses", "min_inliers", "refine_top", "refine_half_width", "continuity_window",
                     "ranking_frame_stride"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"ArticulationConfig.{name} must be >= 1. Got {getattr(self, name)}")
        for name in ("rotation_grid_step_deg", "translation_grid_step_m", "moving_tolerance_deg",
                     "moving_tolerance_m"):
            _check_positive(name, getattr(self, name))
        if not 0.0 <= self.moving_range_fraction < 0.5:
            raise ValueError(f"ArticulationConfig.moving_range_fraction must be in [0, 0.5). "
                             f"Got {self.moving_range_fraction}")
        if self.rotation_grid_stop_deg <= self.rotation_grid_start_deg:
            raise ValueError("ArticulationConfig.rotation_grid_stop_deg must exceed rotation_grid_start_deg. "
                             f"Got {self.rotation_grid_start_deg}, {self.rotation_grid_stop_deg}")
        if self.translation_grid_stop_m <= self.translation_grid_start_m:
            raise ValueError("ArticulationConfig.translation_grid_stop_m must exceed translation_grid_start_m. "
                             f"Got {self.translation_grid_start_m}, {self.translation_grid_stop_m}")
        for name in ("rotation_refine_steps_deg", "translation_refine_steps_m"):
            steps = getattr(self, name)
            if not all(math.isfinite(s) and s > 0 for s in steps):
                raise ValueError(f"ArticulationConfig.{name} must hold positive step sizes. Got {steps}")
        for name in ("inlier_iou", "min_inlier_fraction", "min_r2", "unexplained_score_factor", "fragment_inside_min"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"ArticulationConfig.{name} must be in [0, 1]. Got {value}")
        if self.duplicate_inside_min is not None and not 0.0 < self.duplicate_inside_min <= 1.0:
            raise ValueError("ArticulationConfig.duplicate_inside_min must be in (0, 1] or None. "
                             f"Got {self.duplicate_inside_min}")
        for name in ("min_abs_slope", "consensus_tolerance", "consensus_stop_deg", "crop_margin_frac", "max_jump_deg",
                     "max_jump_m", "fragment_gap_s", "fragment_axis_deg"):
            value = getattr(self, name)
            if value is None and name == "fragment_axis_deg":
                continue
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"ArticulationConfig.{name} must be >= 0. Got {value}")
        for name in ("reference_mask_window", "reference_normal_window", "consensus_iterations", "smoothing_window",
                     "crop_margin_px"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"ArticulationConfig.{name} must be >= 0. Got {getattr(self, name)}")

    @property
    def rotation_grid_rad(self) -> NDArray[np.float64]:
        """The rotation grid in radians (spec 5.2: 45 values, -90 ... 174 degrees)."""
        deg = np.arange(self.rotation_grid_start_deg, self.rotation_grid_stop_deg - 1e-9, self.rotation_grid_step_deg)
        return np.radians(deg)

    @property
    def rotation_refine_steps_rad(self) -> tuple[float, ...]:
        """``rotation_refine_steps_deg`` in radians."""
        return tuple(math.radians(s) for s in self.rotation_refine_steps_deg)

    @property
    def translation_grid_m(self) -> NDArray[np.float64]:
        """The displacement grid in metres (spec 5.3: 20 values, -1.0 ... 0.9)."""
        return np.arange(self.translation_grid_start_m, self.translation_grid_stop_m - 1e-9,
                         self.translation_grid_step_m)
