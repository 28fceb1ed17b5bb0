"""Flow-consistent fit of a track: which rigid motion of the part's plane explains the pixels' motion.

Frame: camera, metres; pixels of the working frames; time: seconds (or frame indices).

For every analysed frame pair (p, q = partner(p)) inside a track's span, the camera-compensated optical flow
``r_k`` of points ``u_k`` sampled on the part (its mask, people's pixels left out) is compared with what a
small motion of the part's plane predicts. The points are lifted onto the part's plane at p (``X_k``) and the
projection is linearised there (``J_k`` = d pixel / d X), so each hypothesis predicts ``r_k ~ delta_p g_k``
with one unknown per pair:

* rotation about a hinge ``(a, d)`` lying in the reference plane: ``g_k = J_k (d x (X_k - a))``. With the
  hinge written as ``d = cos(phi) e1 + sin(phi) e2`` and ``a = c + s m`` (``c`` the part's centroid,
  ``m = n x d`` the in-plane normal of the hinge, ``n`` the plane normal), ``g_k = A_k - s B_k`` with
  ``A_k = J_k (d x (X_k - c))`` and ``B_k = J_k n``, so five sums per pair and angle give the best
  ``delta_p`` and the explained flow energy ``(sum g.r)^2 / sum g.g`` for every hinge offset ``s`` at once;
* translation along a direction ``d``: ``g_k = J_k d``; per pair ``M_p = sum J^T J`` and ``b_p = sum J^T r``
  give the explained energy ``(d.b_p)^2 / d^T M_p d``.

Both models have two global parameters (hinge angle and offset in the plane; direction on the sphere) and one
value per pair, so their explained energies compare fairly. The model that explains more of the flow wins;
its share of the residual flow energy (``explained``) and its lead over the other model (``margin``) say how
sure the choice is. A second pass re-lifts the points onto the plane as moved by the first pass' values (the
plane of a door turns as it opens) and refines the parameters locally.

Per-frame values: the per-pair increments ``delta_p`` (radians or metres between p and q) are integrated by
least squares over the span (``theta_q - theta_p = delta_p``, weighted by each pair's information, with a
small second-difference penalty that ties the interleaved chains of pairs together), ``theta = 0`` at the
span's first frame.

Rotation angles do not depend on the scene's scale (the plane's distance); displacements do: they are in the
metres of the detected plane offset.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.geometry.motion import rotation_matrices
from arti3d.geometry.plane import Plane
from arti3d.results import MotionType

__all__ = ["FlowFitConfig", "FlowFitResult", "FlowGradient", "FlowHinge", "FlowModel", "FlowSamples", "FlowTrackConfig",
           "PairFlowLike", "PairSource", "best_hinge", "fit_flow", "flow_gradient", "flow_hinge", "hinge_stillness",
           "hinges_in_view_plane", "integrate_increments", "model_for_axis", "plane_basis", "projection_jacobians",
           "translation_in_plane"]


class PairSource(Protocol):
    """What the fit needs from the flow stage (``arti3d.flow.VideoFlow``)."""

    def partner(self, i: int) -> int | None:
        """The analysed frame paired with ``i`` (later), or None."""
        ...

    def pair(self, i: int, j: int) -> PairFlowLike:
        """The flow from ``i`` to ``j``."""
        ...

    def grey(self, i: int) -> tuple[NDArray[np.uint8], float]:
        """The grey image the flow of ``i`` is computed on, and its pixels per working pixel."""
        ...

    def steady(self, i: int, j: int) -> bool:
        """Whether the flow between ``i`` and ``j`` can be trusted: no exposure jump between them."""
        ...


class PairFlowLike(Protocol):
    """One pair's flow (``arti3d.flow.PairFlow``): raw and camera-compensated displacements, working pixels."""

    def displacement_px(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """Flow at points (N, 2)."""
        ...

    def residual_px(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """Flow minus the whole frame's camera motion at points (N, 2)."""
        ...

    def texture_at(self, points_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """How textured the source image is at points (N, 2) (structure-tensor eigenvalue)."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class FlowFitConfig:
    """Settings of the flow-consistent fit.

    Attributes:
        max_points: most points sampled on the part per pair (a regular grid over its mask).
        angle_steps: hinge directions tried in the plane (over 180 degrees).
        offset_steps: hinge offsets tried, from ``-offset_reach`` to ``+offset_reach`` times the part's radius.
        offset_reach: see ``offset_steps``.
        direction_steps: translation directions tried (a Fibonacci half-sphere).
        smoothness: weight of the second-difference penalty when integrating increments (relative to the mean
            pair weight).
        min_flow_px: least flow (working pixels) that counts as motion (see :meth:`FlowSamples.moving`).
        noise_factor: motion must also exceed this many times the pair's noise level.
        still_flow_px, still_noise_factor: pairs below these (the same test) are still: their value change is 0.
            Pairs between the two tests are solved (their value change counts) but do not score the candidates.
        search_points: points per pair used in the coarse search over the whole grid of axes.
        passes: Huber re-weighting passes of the chosen axis.
        huber_scale: the models are compared by the Huber loss of the points' residuals with the threshold
            this many times the median residual flow magnitude on the part (at least ``min_flow_px``):
            ``explained = 1 - loss(model) / loss(no motion)``.
        exact_steps: correct each pair's value, solved on the first-order flow at its first frame, for the
            points' exact motion over the pair (the local search and the final fits; :func:`_exact_values`). A turn
            of 20-27 deg per pair comes out 10-50 % short to first order, and then right within 2 %. Off by
            default: on DIS flow it helped where a part turns fast (synthetic 12 of seed 90210, clip 7: angle
            RMSE 9.7 -> 2.4 deg) and cost elsewhere (clip 0 3.2 -> 4.8; rbo_laptop01 in fp32 lost its type: its
            changed candidate scores no longer reach the upright snap), see ``benchmarks/RESULTS.md``, session 19.
    """

    max_points: int = 400
    angle_steps: int = 24
    offset_steps: int = 25
    offset_reach: float = 1.6
    direction_steps: int = 400
    smoothness: float = 0.05
    min_flow_px: float = 1.0
    noise_factor: float = 3.0
    still_flow_px: float = 0.3
    still_noise_factor: float = 1.5
    search_points: int = 120
    passes: int = 2
    huber_scale: float = 2.0
    exact_steps: bool = False

    def __post_init__(self) -> None:
        for name in ("max_points", "angle_steps", "offset_steps", "direction_steps"):
            if int(getattr(self, name)) < 3:
                raise ValueError(f"FlowFitConfig.{name} must be >= 3. Got {getattr(self, name)}")
        if self.passes < 0 or self.search_points < 3:
            raise ValueError(f"FlowFitConfig: passes >= 0 and search_points >= 3 are needed. Got {self.passes}, "
                             f"{self.search_points}")
        if not (self.offset_reach > 0 and self.smoothness >= 0 and self.min_flow_px >= 0 and self.huber_scale > 0):
            raise ValueError("FlowFitConfig: offset_reach > 0, smoothness >= 0, min_flow_px >= 0 and huber_scale > 0 "
                             "are needed")


@dataclass(frozen=True, slots=True, kw_only=True)
class FlowTrackConfig:
    """Settings of a track's flow explanation.

    Attributes:
        fit: the flow fit's own settings.
        min_range_deg: least range of the fitted angle for a rotating part, degrees.
        min_range_m: least range of the fitted displacement for a translating part, metres.
        min_explained: least share of the part's flow the chosen candidate must predict.
        min_moving_pairs: fewest frame pairs in which the part moves for it to be articulated at all; its moving
            window (where the flow moves and the fitted values change, ``articulate.video``) must also span at
            least this many analysed frames.
        min_moving_s: ... and last at least this many seconds: a hand opens or closes a part over a third of a
            second or more (the quickest stroke on the real dev set, d3dhoi_oven's door, takes 0.4 s), while a
            tracker's flicker or a jolt moves a few frames (at 30 fps three frames are 0.07 s).
        min_stroke_frac: least displacement of the part's pixels between its lowest and highest fitted state as
            one direct look between those two frames sees it (``articulate.stroke_check``: the direct flow pair or
            the chain of short pairs), as a share of the image's longer side; below it the pair-by-pair motion is a
            sum of biases (parallax under a hand-held camera) and no articulation is reported. 0 turns the check off.
        stroke_contrast_min: the direct pair overrules the chain only where the part's patches can tell them
            apart: where the later frame's patches at the two estimates differ by at least this share of the better
            estimate's patch difference (``StrokeCheck.decisive``). On a plain panel (a white lid re-shaded as it
            turns) every position looks alike, the direct pair's long jump is the one DIS misses, and the larger
            of the two is taken. 0: the patches always decide.
        still_end_frac: each end of a moving window moves in over the frames where one direct flow pair from the
            end frame sees the part's pixels move less than this share of the image's longer side
            (``articulate.still_ends``): under a hand-held camera a part shut or not yet opened drifts by parallax
            pair after pair and goes nowhere ...
        still_end_min_s: ... where it rests there for at least this many seconds: a hand's stroke leaves rest
            within a fraction of a second, and its first and last pixels move slowly.
        evidence_pairs: the confidence is the chosen candidate's flow agreement, times ``0.5 + 0.5 lead`` (its
            score's lead over the best candidate of the other type, relative), times ``1 - exp(-moving pairs /
            evidence_pairs)``: a part seen moving over a few pairs only is not a confident answer.
        stretch_gap_s: moving pairs closer in time than this form one stretch of motion; an articulation's
            ``moving_frames`` is its stretch with the most flow (``flow_track.main_stretch``) ...
        held_stroke_share: ... joined by its other stretches that are strokes after a hold
            (``articulate.video.held_strokes``: each changes the fitted value by this share of its range, and in
            between the part stays this share of the range away from both its start and end values): a door
            opened, held open for a second and shut is one motion. 0 turns it off.
        stroke_reversal_frac: the fitted values' side of the moving window spans their largest monotone stroke
            (turning where they go back by more than this share of their range) and the strokes before and after
            it that the video sees (``articulate.video._seen_strokes``): a part shut under a hand-held camera keeps
            changing its fitted value by parallax. 0 turns it off (the values' window is
            ``Articulation.moving_frames``).
        stroke_seen_share: ... a stroke counts where one direct look across it (``stroke_check``) sees the part's
            pixels move by between this share and its inverse of what the fitted stroke predicts ...
        stroke_seen_frac: ... or where both move them by at least this share of the image's longer side.
        mask_weight: candidates are ranked by ``flow agreement + mask_weight * mean IoU`` with the masks.
        still_edge_weight: among the rotation candidates (once the type is decided by the ranking above), the
            reported one maximises that score plus ``still_edge_weight`` times its hinge's stillness
            (:func:`hinge_stillness`: the part's flow next to the hinge line against its flow farthest from it).
            The flow agreement of a rotation depends on the detector's plane, which is often tens of degrees off
            on real footage; a hinge's stillness is read off the 2D flow alone. 0 turns it off.
        outline_sides: also try hinges along the sides of the quadrilateral fitted to the reference mask's outline
            (a door's or lid's hinge is one of its edges) whose stillness is at least ``side_stillness_min``.
        rotation_uniformity, translation_uniformity: the type is decided by how uniform the part's flow is
            (:class:`FlowGradient`: low / high magnitude across the part) when it is below the first (rotation:
            the flow grows from a still edge) or above the second (translation); in between by the candidates'
            scores.
        normal_window: analysed frames on each side whose detected normals give the reference normal.
        continue_frames: an accepted articulation is continued over at most this many analysed frames after (and
            before) its track while its part, where the articulation puts it at the track's last (first) frame,
            keeps moving (``flow_track.continue_by_flow``); a motion region's articulation too, once accepted on the
            region's own frames (``articulate.video._explain(judged_alone)``). 0 turns it off.
        slide_share: a part decided to translate is reported sliding within its plane (a sliding door or window:
            the best in-plane direction, ``translation_in_plane``) where that explains at least this share of the
            best translation candidate's flow agreement; only a free 3D direction that explains clearly more is
            reported instead: the flow sees motion in depth weakly, and a free direction takes up whatever depth
            component fits the noise (the synthetic sliding doors: 40 deg out of their plane). There is no such
            preference for a pull along the plane's normal (a drawer): that is a single direction, as wrong as the
            detected normal, tens of degrees on real footage, while an in-plane direction only needs the normal
            to be perpendicular to it. 1 turns it off.
        plane_tilts_deg: every rotation candidate is also tried with the part's plane turned about its hinge by
            these angles, degrees (the values then fitted to the flow on that plane). A turn about a hinge moves
            each point of the part along the plane's normal, so on a plane tens of degrees off (the detector's
            normal on real footage) the right hinge predicts the pixels' motion in the wrong direction, while a
            translation, whose direction is free, can follow them. Empty turns it off.
        vertical_slide_deg, vertical_slide_penalty: a translation within ``vertical_slide_deg`` of the vertical
            (the room's up direction where ``arti3d.upright`` finds it, else the camera's y axis) ranks with its
            score lowered by this share: household parts slide horizontally
            (drawers, sliding doors, trays; a sash window is the exception), and a camera pitched down by less
            than 90 deg minus this angle sees every horizontal direction at least this far from its y axis. 40, not
            20: on the mirrored real dev set d3dhoi_oven's dropping door fits best as a slide 33 deg off the
            vertical (down and towards the camera), while the drawers' best slides lie 58-90 deg off it
            (``benchmarks/RESULTS.md``, session 26). When
            the best translation is vertical, rotations are tried even where the flow's uniformity alone leaves
            translations only: a uniform flow along the image's vertical is as well the fast-moving share of a
            part turning about a horizontal hinge beyond it (an oven door, a lid). A vertical slide must then
            explain clearly more than every rotation: d3dhoi_oven's door (the detector misses it; its moving
            region is a translation by 1.2 % of score) is a rotation, a rendered panel sliding vertically (a
            rotation scores 32 % less) a translation. ``vertical_slide_deg`` 0 turns it off.
        across_slide_deg, across_slide_penalty: where the best candidate of a part whose plane is borrowed (a
            motion region's: an overlapping detection's plane, or one facing the camera at a default depth;
            ``solve_track_by_flow(plane_seen=False)``) is a translation reported within ``across_slide_deg`` of
            that plane (a slide across the view), every translation ranks with its score lowered by
            ``across_slide_penalty``, and rotations are tried too, with hinges beyond the part among them
            (``beyond_*``). A flow running alike across the view is as well the fast-moving share of a door the
            detector lost, turning about a hinge beyond it on a plane turned away from the camera; a turn about a
            hinge there explains about as much as the slide, and parts that slide across the view (sliding doors)
            are rarer than doors. The penalty is small: a panel sliding in its plane (its best rotation explains
            4.5 % less flow) stays a translation. A drawer pulled towards the camera moves out of that plane and
            is not affected. ``across_slide_deg`` 0 turns it off.
        beyond_reach, beyond_steps, beyond_tilts_deg: those hinges run along the room's up (the camera's y axis
            where unknown) and across it within the borrowed plane, at ``beyond_steps`` offsets from
            ``-beyond_reach`` to ``+beyond_reach`` times the part's radius, each on the plane turned about it by each
            of ``beyond_tilts_deg`` (degrees, 0 the plane itself; ``turned_hinges.hinges_beyond``); per direction,
            the one whose turn explains the most flow is refitted and ranked with the other candidates. A region
            grown to 35 % of its speed (``MotionTrackConfig.grow_share``) holds a door from about a fifth of its
            width out, so its hinge is about 1.5 radii from its centroid; a reach of 4 lets a far hinge on a plane
            nearly edge-on mimic the slide, off the image (mirrored a3d_teaser_microwave).
        view_turns_deg: the reported hinge is also tried turned by these angles, degrees, within its view plane
            (the plane through the camera centre and the hinge; :func:`hinges_in_view_plane`), its part's plane
            turned with it: each turn projects onto the same 2D line, and only the hinge's run in depth changes,
            which the lifted 2D line takes from the detected plane. The turn whose flow is explained best is
            refitted and kept where it ranks above the hinge itself. Empty turns it off.
        upright_snap_deg, upright_tolerance: where the room's axes are known (``arti3d.upright``: the vanishing
            points of its vertical and horizontal edges), the reported axis is also tried snapped to the nearest of
            them within ``upright_snap_deg``: a hinge to the vertical (its part's plane then turned upright about
            it: a door hangs vertically) or to one of the room's horizontal axes (a flap, an oven door), a slide to
            one of the room's horizontal axes (drawers and sliding doors run along their cabinets and walls; not a
            motion region's slide, mostly an arm, a tool or parallax: ``solve_track_by_flow(plane_seen)``); where
            none of these is kept, a hinge along its plane's horizontal or a slide along its horizontal share (a
            laptop set askew on its desk). The snapped axis, through the same point, its values refitted, is
            reported where its ranking score falls short of the axis' own by at most ``upright_tolerance`` of the
            latter's flow and mask share (the hands' agreement, ``hand_follow_weight``, is not part of the slack):
            the flow and the masks rarely fix a hinge's direction to better than 10-25 deg on real footage, the
            room's edges fix its axes to a degree or two. ``upright_snap_deg`` 0 turns it off.
        hand_lever_min, hand_min_contacts, hand_max_frames, hand_box_grow: where hands are found
            (``arti3d.occluders.HandFinder``, on the first ``hand_max_frames`` of the part's moving frames that are
            looked at: each costs 26-36 ms) inside the part's box grown by ``hand_box_grow`` of its size,
            ``hand_min_contacts`` times or more, the reported hinge is chosen among the rotation candidates whose
            hinge lies at least ``hand_lever_min`` of the part's width from them (``flow_track.hinge_lever``): a
            hand turns a door, a lid or an oven door at its handle or free edge, not next to its hinge, and a
            hinge through the part's middle is half a width from any hand at most. Where no candidate does, the
            outline's side farthest from the hands is tried. Only the hinge is chosen so: the type is decided
            before. ``hand_lever_min`` 0 turns it off.
        hand_follow_weight: a hand that holds a part moves with it: where hands are found on the part at two or
            more of those frames and move by at least ``hand_follow_min_frac`` of the image's longer side in all,
            each rotation candidate's ranking score (flow agreement, mask IoU, stillness) gains this weight times
            its *hand agreement*: ``1 - sum |observed - predicted| / sum |observed|`` over the hands' steps between
            those frames, the hand's pixel lifted onto the candidate's plane, moved by its values and projected
            (``flow_track.hand_following``). It speaks where the flow is weakest: the hand hides the part's fastest
            edge, and the part's flow there is the hand's. 0 turns it off.
    """

    fit: FlowFitConfig = FlowFitConfig()
    min_range_deg: float = 8.0
    min_range_m: float = 0.03
    min_explained: float = 0.1
    min_moving_pairs: int = 3
    min_moving_s: float = 0.25
    min_stroke_frac: float = 0.01
    stroke_contrast_min: float = 0.5
    still_end_frac: float = 0.005
    still_end_min_s: float = 1.0
    evidence_pairs: float = 10.0
    mask_weight: float = 1.0
    still_edge_weight: float = 1.0
    outline_sides: bool = True
    side_stillness_min: float = 0.5
    rotation_uniformity: float = 0.4
    stretch_gap_s: float = 0.5
    held_stroke_share: float = 0.25
    stroke_reversal_frac: float = 0.1
    stroke_seen_share: float = 0.5
    stroke_seen_frac: float = 0.01
    translation_uniformity: float = 0.55
    normal_window: int = 15
    continue_frames: int = 15
    plane_tilts_deg: tuple[float, ...] = (-40.0, -20.0, 20.0, 40.0)
    slide_share: float = 0.97
    vertical_slide_deg: float = 40.0
    vertical_slide_penalty: float = 0.1
    across_slide_deg: float = 30.0
    across_slide_penalty: float = 0.03
    beyond_reach: float = 1.6
    beyond_steps: int = 17
    beyond_tilts_deg: tuple[float, ...] = tuple(float(t) for t in range(-70, 71, 10))
    view_turns_deg: tuple[float, ...] = (-12.0, -6.0, 6.0, 12.0)
    upright_snap_deg: float = 40.0
    upright_tolerance: float = 0.1
    hand_lever_min: float = 0.6
    hand_min_contacts: int = 3
    hand_max_frames: int = 10
    hand_box_grow: float = 0.1
    hand_follow_weight: float = 0.5
    hand_follow_min_frac: float = 0.05

    def __post_init__(self) -> None:
        if not (0.0 <= self.hand_lever_min <= 1.0 and 1 <= self.hand_min_contacts
                and self.hand_max_frames >= 1 and self.hand_box_grow >= 0.0):
            raise ValueError("FlowTrackConfig: hand_lever_min in [0, 1], hand_min_contacts >= 1, hand_max_frames >= 1 "
                             f"and hand_box_grow >= 0 are needed. Got {self.hand_lever_min}, {self.hand_min_contacts}, "
                             f"{self.hand_max_frames}, {self.hand_box_grow}")
        if not (math.isfinite(self.hand_follow_weight) and self.hand_follow_weight >= 0
                and 0.0 <= self.hand_follow_min_frac <= 1.0):
            raise ValueError("FlowTrackConfig: hand_follow_weight >= 0 and hand_follow_min_frac in [0, 1] are needed. "
                             f"Got {self.hand_follow_weight}, {self.hand_follow_min_frac}")
        if not (math.isfinite(self.upright_snap_deg) and 0.0 <= self.upright_snap_deg <= 90.0
                and 0.0 <= self.upright_tolerance < 1.0):
            raise ValueError("FlowTrackConfig: upright_snap_deg in [0, 90] degrees and upright_tolerance in [0, 1) "
                             f"are needed. Got {self.upright_snap_deg}, {self.upright_tolerance}")
        if any(not (math.isfinite(t) and 0 < abs(t) < 90) for t in self.plane_tilts_deg):
            raise ValueError("FlowTrackConfig.plane_tilts_deg must be non-zero angles strictly between -90 and 90 "
                             f"degrees. Got {self.plane_tilts_deg}")
        if any(not (math.isfinite(t) and 0 < abs(t) < 90) for t in self.view_turns_deg):
            raise ValueError("FlowTrackConfig.view_turns_deg must be non-zero angles strictly between -90 and 90 "
                             f"degrees. Got {self.view_turns_deg}")
        if not (math.isfinite(self.min_moving_s) and self.min_moving_s >= 0):
            raise ValueError(f"FlowTrackConfig.min_moving_s must be >= 0 seconds. Got {self.min_moving_s}")
        if not 0.0 < self.stroke_seen_frac <= 1.0:
            raise ValueError(f"FlowTrackConfig.stroke_seen_frac must be in (0, 1]. Got {self.stroke_seen_frac}")
        if not 0.0 <= self.stroke_seen_share <= 1.0:
            raise ValueError(f"FlowTrackConfig.stroke_seen_share must be in [0, 1]. Got {self.stroke_seen_share}")
        if not 0.0 <= self.stroke_reversal_frac < 1.0:
            raise ValueError(f"FlowTrackConfig.stroke_reversal_frac must be in [0, 1). Got {self.stroke_reversal_frac}")
        if not 0.0 <= self.held_stroke_share <= 0.5:
            raise ValueError(f"FlowTrackConfig.held_stroke_share must be in [0, 0.5]. Got {self.held_stroke_share}")
        if not 0.0 <= self.min_stroke_frac < 1.0:
            raise ValueError(f"FlowTrackConfig.min_stroke_frac must be in [0, 1). Got {self.min_stroke_frac}")
        if not (0.0 <= self.still_end_frac < 1.0 and math.isfinite(self.still_end_min_s)
                and self.still_end_min_s >= 0.0):
            raise ValueError("FlowTrackConfig: still_end_frac in [0, 1) and still_end_min_s >= 0 seconds are needed. "
                             f"Got {self.still_end_frac}, {self.still_end_min_s}")
        if not (math.isfinite(self.stroke_contrast_min) and self.stroke_contrast_min >= 0.0):
            raise ValueError(f"FlowTrackConfig.stroke_contrast_min must be >= 0. Got {self.stroke_contrast_min}")
        if not (math.isfinite(self.vertical_slide_deg) and 0.0 <= self.vertical_slide_deg < 90.0):
            raise ValueError("FlowTrackConfig.vertical_slide_deg must be in [0, 90) degrees. "
                             f"Got {self.vertical_slide_deg}")
        if not 0.0 <= self.vertical_slide_penalty < 1.0:
            raise ValueError("FlowTrackConfig.vertical_slide_penalty must be in [0, 1). "
                             f"Got {self.vertical_slide_penalty}")
        if not (math.isfinite(self.across_slide_deg) and 0.0 <= self.across_slide_deg < 90.0
                and 0.0 <= self.across_slide_penalty < 1.0):
            raise ValueError("FlowTrackConfig: across_slide_deg in [0, 90) degrees and across_slide_penalty in [0, 1) "
                             f"are needed. Got {self.across_slide_deg}, {self.across_slide_penalty}")
        if not (math.isfinite(self.beyond_reach) and self.beyond_reach > 0 and self.beyond_steps >= 1
                and all(math.isfinite(t) and abs(t) < 90 for t in self.beyond_tilts_deg)):
            raise ValueError("FlowTrackConfig: beyond_reach > 0, beyond_steps >= 1 and beyond_tilts_deg strictly "
                             f"between -90 and 90 degrees are needed. Got {self.beyond_reach}, {self.beyond_steps}, "
                             f"{self.beyond_tilts_deg}")
        if not 0.0 < self.slide_share <= 1.0:
            raise ValueError(f"FlowTrackConfig.slide_share must be in (0, 1]. Got {self.slide_share}")
        if self.continue_frames < 0:
            raise ValueError(f"FlowTrackConfig.continue_frames must be >= 0. Got {self.continue_frames}")
        if not (self.min_range_deg >= 0 and self.min_range_m >= 0 and 0 <= self.min_explained <= 1):
            raise ValueError("FlowTrackConfig: min_range_deg >= 0, min_range_m >= 0 and 0 <= min_explained <= 1 "
                             "are needed")


@dataclass(frozen=True, slots=True, eq=False)
class FlowSamples:
    """The flow observed on a part over its span.

    Attributes:
        sources: (P,) positions p of the pairs' first frames.
        targets: (P,) positions q of their second frames.
        points_px: P arrays (K_p, 2) of sampled working pixels in frame p.
        residuals_px: P arrays (K_p, 2) of their camera-compensated flow from p to q.
        noise_px: (P,) the flow's noise level per pair (median residual magnitude of static surroundings),
            working pixels; None: unknown (``FlowFitConfig.min_flow_px`` alone decides what moves).
    """

    sources: NDArray[np.int64]
    targets: NDArray[np.int64]
    points_px: tuple[NDArray[np.float64], ...]
    residuals_px: tuple[NDArray[np.float64], ...]
    noise_px: NDArray[np.float64] | None = None

    @property
    def mean_flow_px(self) -> NDArray[np.float64]:
        """(P,) mean residual flow magnitude per pair, working pixels."""
        return np.array([float(np.linalg.norm(r, axis=1).mean()) if r.size else 0.0 for r in self.residuals_px])

    def moving(self, min_flow_px: float, noise_factor: float) -> NDArray[np.bool_]:
        """(P,) pairs in which the part moves: the median of its flow magnitudes exceeds both ``min_flow_px``
        and ``noise_factor`` times the pair's noise level."""
        upper = np.array([float(np.median(np.linalg.norm(r, axis=1))) if r.size else 0.0 for r in self.residuals_px])
        floor = np.full(upper.size, min_flow_px)
        if self.noise_px is not None:
            floor = np.maximum(floor, noise_factor * self.noise_px)
        return np.asarray(upper > floor, dtype=bool)


@dataclass(frozen=True, slots=True, eq=False)
class FlowModel:
    """The best model of one kind.

    Attributes:
        kind: "rotation" or "translation".
        point_m, direction: rotation: a hinge point and the hinge direction; translation: the centroid and the
            motion direction (camera frame).
        increments: (P,) per-pair value changes (radians or metres), 0 for pairs that do not move.
        values: (S,) per-span-position values, 0 at the span's first frame.
        explained: its robust share of the part's flow on the moving pairs.
    """

    kind: MotionType
    point_m: NDArray[np.float64]
    direction: NDArray[np.float64]
    increments: NDArray[np.float64]
    values: NDArray[np.float64]
    explained: float


@dataclass(frozen=True, slots=True, eq=False)
class FlowFitResult:
    """The motion that best explains a part's flow.

    Attributes:
        kind: the winning model.
        point_m, direction: rotation: a point of the hinge and its unit direction; translation: the part's
            centroid and the unit motion direction (camera frame, metres).
        increments: (P,) per-pair value change (radians or metres).
        values: (S,) per-span-position values, 0 at the span's first frame.
        explained: share of the residual flow energy on the part explained by the winner, in [0, 1].
        explained_other: the same for the other model.
        margin: ``explained - explained_other``.
        moving_pairs: (P,) bool, the pairs in which the part moves (:meth:`FlowSamples.moving`); the other
            pairs' increments are taken as 0 and they do not count in ``explained``.
        models: the best model of each kind tried, the winner first.
        scale_px: the Huber threshold the models were compared with (working pixels).
    """

    kind: MotionType
    point_m: NDArray[np.float64]
    direction: NDArray[np.float64]
    increments: NDArray[np.float64]
    values: NDArray[np.float64]
    explained: float
    explained_other: float
    margin: float
    moving_pairs: NDArray[np.bool_]
    models: tuple[FlowModel, ...] = ()
    scale_px: float = 1.0


def plane_basis(normal: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit in-plane vectors (e1, e2) with e1 x e2 = n; e1 is as horizontal (camera x-z) as possible."""
    n = np.asarray(normal, dtype=np.float64) / float(np.linalg.norm(normal))
    up = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(up, n)
    e1 /= float(np.linalg.norm(e1))
    e2 = np.cross(n, e1)
    return e1, e2


def projection_jacobians(points_m: NDArray[np.float64], camera: Camera) -> NDArray[np.float64]:
    """(K, 2, 3) derivative of the pixel (u, v) with respect to the 3D point (x, y, z), camera frame."""
    x, y, z = points_m[:, 0], points_m[:, 1], points_m[:, 2]
    jac = np.zeros((points_m.shape[0], 2, 3))
    jac[:, 0, 0] = camera.fx / z
    jac[:, 0, 2] = -camera.fx * x / z**2
    jac[:, 1, 1] = camera.fy / z
    jac[:, 1, 2] = -camera.fy * y / z**2
    return jac


def integrate_increments(sources: NDArray[np.int64], targets: NDArray[np.int64], increments: NDArray[np.float64],
                         weights: NDArray[np.float64], first: int, count: int,
                         smoothness: float) -> NDArray[np.float64]:
    """Values (count,) at positions ``first .. first + count - 1`` with value 0 at ``first``, least squares of
    ``v[q] - v[p] = increment`` (weighted) plus ``smoothness`` times the mean weight on second differences."""
    if count <= 1:
        return np.zeros(count)
    rows: list[NDArray[np.float64]] = []
    rhs: list[float] = []
    w = np.sqrt(np.maximum(weights, 0.0))
    mean_w = float(np.mean(weights)) if weights.size else 1.0
    for p, q, inc, wk in zip(sources, targets, increments, w, strict=True):
        row = np.zeros(count)
        row[q - first] += wk
        row[p - first] -= wk
        rows.append(row)
        rhs.append(float(wk * inc))
    lam = math.sqrt(max(smoothness * mean_w, 1e-12))
    for i in range(1, count - 1):
        row = np.zeros(count)
        row[i - 1], row[i], row[i + 1] = lam, -2.0 * lam, lam
        rows.append(row)
        rhs.append(0.0)
    a = np.array(rows)[:, 1:]  # value 0 at the first position
    sol = np.linalg.lstsq(a, np.array(rhs), rcond=None)[0]
    return np.concatenate([[0.0], sol])


def _fibonacci_half_sphere(count: int) -> NDArray[np.float64]:
    k = np.arange(count) + 0.5
    z = k / count  # z in (0, 1): one hemisphere (a direction and its opposite explain the same flow)
    r = np.sqrt(1.0 - z**2)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    pts = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return pts / np.linalg.norm(pts, axis=1, keepdims=True)


@dataclass(frozen=True, slots=True, eq=False)
class _Candidates:
    """C motion hypotheses of one kind: rotation: hinge points and directions; translation: directions; each on
    the reference plane, or (rotation) on its own plane through its hinge, of normal ``normals0`` (C, 3)."""

    kind: MotionType
    points: NDArray[np.float64]  # (C, 3)
    directions: NDArray[np.float64]  # (C, 3)
    normals0: NDArray[np.float64] | None = None  # (C, 3)

    def take(self, index: int) -> _Candidates:
        normals0 = None if self.normals0 is None else self.normals0[index:index + 1]
        return _Candidates(self.kind, self.points[index:index + 1], self.directions[index:index + 1], normals0)


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross`` of 3-vectors along the last axis, broadcast, without its axis handling (the sweep's hot loop
    calls it tens of thousands of times on small arrays, where that handling costs more than the products)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _rotation_candidates(centroid: NDArray[np.float64], normal: NDArray[np.float64], phis: NDArray[np.float64],
                         offsets: NDArray[np.float64]) -> _Candidates:
    """Hinges in the plane: direction ``cos(phi) e1 + sin(phi) e2``, through ``centroid + s (n x d)``."""
    e1, e2 = plane_basis(normal)
    phi, off = np.meshgrid(phis, offsets, indexing="ij")
    d = np.cos(phi.ravel())[:, None] * e1[None] + np.sin(phi.ravel())[:, None] * e2[None]
    m = np.cross(normal[None], d)
    return _Candidates("rotation", centroid[None] + off.ravel()[:, None] * m, d)


def _hinge_parameters(point: NDArray[np.float64], direction: NDArray[np.float64], centroid: NDArray[np.float64],
                      normal: NDArray[np.float64]) -> tuple[float, float]:
    e1, e2 = plane_basis(normal)
    phi = math.atan2(float(direction @ e2), float(direction @ e1)) % math.pi
    d = math.cos(phi) * e1 + math.sin(phi) * e2
    return phi, float((point - centroid) @ np.cross(normal, d))


@dataclass(frozen=True, slots=True, eq=False)
class _Fixed:
    """What a sweep's hot loop needs of its candidates that does not change from pair to pair: rotation: the
    starting normals n (C, 3), d x n (C, 3) and e = d x p (C, 3); translation: d . n0 (C,)."""

    start: NDArray[np.float64] | None
    turned: NDArray[np.float64] | None
    moment: NDArray[np.float64] | None
    along_normal: NDArray[np.float64] | None

    @staticmethod
    def of(cands: _Candidates, reference: Plane) -> _Fixed:
        n0 = reference.n
        if cands.kind != "rotation":
            return _Fixed(None, None, None, cands.directions @ n0)
        start = np.broadcast_to(n0[None], cands.directions.shape) if cands.normals0 is None else cands.normals0
        return _Fixed(start, _cross(cands.directions, start), _cross(cands.directions, cands.points), None)


def _plane_states(cands: _Candidates, reference: Plane, values: NDArray[np.float64], fixed: _Fixed
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(C, 3) normals and (C,) offsets of the part's plane after moving each candidate by its value
    (``fixed``: :meth:`_Fixed.of` the candidates)."""
    if fixed.start is not None and fixed.turned is not None:
        # the hinge lies in the plane (d . n0 = 0): Rodrigues without the d (d . n) term
        normals = fixed.start * np.cos(values)[:, None] + fixed.turned * np.sin(values)[:, None]
        return normals, np.einsum("ci,ci->c", normals, cands.points)
    assert fixed.along_normal is not None
    return np.broadcast_to(reference.n, cands.directions.shape), reference.offset_m + values * fixed.along_normal


def _ray_terms(rays: NDArray[np.float64]) -> NDArray[np.float64]:
    """(4, 3, K) per-point coefficients of :func:`_pair_terms` for rays (K, 3) with z = 1: ``a_u``, ``a_v``,
    ``b_u = (1, 0, -x)``, ``b_v = (0, 1, -y)``."""
    x, y = rays[:, 0], rays[:, 1]
    out = np.zeros((4, 3, x.size))
    out[0, 0], out[0, 1], out[0, 2] = -x * y, 1.0 + x * x, -y
    out[1, 0], out[1, 1], out[1, 2] = -1.0 - y * y, x * y, x
    out[2, 0], out[2, 2] = 1.0, -x
    out[3, 1], out[3, 2] = 1.0, -y
    return out


def _inverse_depths(rays: NDArray[np.float64], normals: NDArray[np.float64], offsets: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """(C, K) inverse depths of the points on ``rays`` (K, 3, z = 1) on each candidate's plane state, and which the
    first-order solve uses: in front of the camera, farther than 1 mm."""
    denom = normals @ rays.T  # (C, K)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = denom * (1.0 / offsets)[:, None]  # 1 / z: a product, as a (C, K) division is 20x slower
    return inv, (denom * offsets[:, None] > 1e-9) & (inv < 1e3)


def _pair_terms(cands: _Candidates, rays: NDArray[np.float64], residuals: NDArray[np.float64],
                weights: NDArray[np.float64], normals: NDArray[np.float64], offsets: NDArray[np.float64],
                camera: Camera, terms: NDArray[np.float64] | None = None, moment: NDArray[np.float64] | None = None
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per candidate: sum w g.r (C,), sum w g.g (C,) and the predicted unit flows g = (g_u, g_v) (two (C, K)) of
    one pair (``terms``: :func:`_ray_terms` of ``rays``, ``moment``: d x p of the hinges, when already known).

    A point on ray ``r = (x, y, 1)`` at depth ``z`` (the plane's) moving with velocity ``v`` flows by
    ``f (v_x - x v_z) / z`` (and likewise in y). For a hinge of direction ``d`` through ``p``, ``v = z (d x r) -
    d x p``, so ``g_u = fx (d . a_u - e . b_u / z)`` with ``e = d x p``, ``a_u = (-x y, 1 + x^2, -y)`` and
    ``b_u = (1, 0, -x)`` (``a_v = (-1 - y^2, x y, x)``, ``b_v = (0, 1, -y)``): (C, 3) x (3, K) products instead of
    (C, K, 3) points and velocities (and of broadcast outer differences, 20x slower here); for a slide ``v = d``
    and ``g_u = fx (d . b_u) / z``."""
    t = _ray_terms(rays) if terms is None else terms
    inv, ok = _inverse_depths(rays, normals, offsets)
    inv = np.where(ok, inv, 1.0)
    d = cands.directions
    if cands.kind == "rotation":
        e = _cross(d, cands.points) if moment is None else moment
        gu = camera.fx * (d @ t[0] - inv * (e @ t[2]))
        gv = camera.fy * (d @ t[1] - inv * (e @ t[3]))
    else:
        gu = camera.fx * inv * (d @ t[2])
        gv = camera.fy * inv * (d @ t[3])
    w = weights[None] * ok
    gr = (gu * w) @ residuals[:, 0] + (gv * w) @ residuals[:, 1]
    gg = ((gu * gu + gv * gv) * w).sum(axis=1)
    return gr, gg, gu, gv


#: A pair's step (radians or metres) from which the local search corrects it (:func:`_exact_values`).
_EXACT_FROM = 0.03
#: The share of a pair's flow energy the exact motion must explain for its least-squares value (:func:`_exact_values`).
_EXACT_SHARE = 0.8


@dataclass(frozen=True, slots=True, eq=False)
class _Lifted:
    """The points on one pair's rays (K, 3, z = 1), lifted onto each candidate's plane state, ready to be moved by
    any values: ``flow`` gives their exact flow (C, K, 2) and whether each point is in front of the camera before
    and after (C, K). A rotation by ``a`` about the hinge (``d`` through ``p``) takes a point to
    ``fixed + across cos a + turn sin a``, with ``fixed = p + d (d . (x - p))``, ``across = x - fixed`` and
    ``turn = d x (x - p)``; a slide by ``s`` to ``x + s d``."""

    fixed: NDArray[np.float64]  # (C, K, 3): the points (slides), their feet on the hinge (rotations)
    across: NDArray[np.float64] | None  # (C, K, 3), rotations
    turn: NDArray[np.float64]  # (C, K, 3): d x (x - p) (rotations), d broadcast (slides)
    visible: NDArray[np.bool_]  # (C, K): lifted in front of the camera
    rays: NDArray[np.float64]
    fx: float
    fy: float

    @classmethod
    def of(cls, cands: _Candidates, rays: NDArray[np.float64], normals: NDArray[np.float64],
           offsets: NDArray[np.float64], camera: Camera) -> _Lifted:
        inv, visible = _inverse_depths(rays, normals, offsets)  # the first-order solve's points, in front
        points = (1.0 / np.where(visible, inv, 1.0))[..., None] * rays[None]
        d = cands.directions[:, None, :]
        if cands.kind == "rotation":
            arm = points - cands.points[:, None, :]
            fixed = cands.points[:, None, :] + d * np.sum(arm * d, axis=2, keepdims=True)
            return cls(fixed, points - fixed, _cross(np.broadcast_to(d, arm.shape), arm), visible, rays,
                       camera.fx, camera.fy)
        return cls(points, None, np.broadcast_to(d, points.shape), visible, rays, camera.fx, camera.fy)

    def flow(self, values: NDArray[np.float64], index: NDArray[np.int64] | None = None
             ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """The exact flow of the candidates ``index`` (default: all) moved by ``values`` (radians or metres)."""
        pick = slice(None) if index is None else index
        v = values[:, None, None]
        if self.across is not None:
            moved = self.fixed[pick] + self.across[pick] * np.cos(v) + self.turn[pick] * np.sin(v)
        else:
            moved = self.fixed[pick] + self.turn[pick] * v
        ok = self.visible[pick] & (moved[..., 2] > 1e-3)
        z = np.where(ok, moved[..., 2], 1.0)
        flow = np.stack([self.fx * (moved[..., 0] / z - self.rays[None, :, 0]),
                         self.fy * (moved[..., 1] / z - self.rays[None, :, 1])], axis=2)
        return np.where(ok[..., None], flow, 0.0), ok


def _refined(lifted: _Lifted, residuals: NDArray[np.float64], weights: NDArray[np.float64],
             delta: NDArray[np.float64], iterations: int = 2
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The pair's values (C,) refined from the linearised ``delta`` by Gauss-Newton on the exact flow of the
    moved points (:class:`_Lifted`), that flow (C, K, 2) and its cost (C,): the weighted squared residuals
    (see :func:`_exact_values`)."""
    step_size = 1e-4

    def cost(flow: NDArray[np.float64]) -> NDArray[np.float64]:
        return _residual_cost(residuals, weights, flow)

    flow, ok = lifted.flow(delta)
    best, best_flow, best_cost = delta.copy(), flow.copy(), cost(flow)
    for _ in range(iterations):
        ahead, _ = lifted.flow(delta + step_size)
        jac = (ahead - flow) / step_size  # (C, K, 2)
        w = weights[None] * ok
        num = np.einsum("ck,ckj,kj->c", w, jac, residuals) - np.einsum("ck,ckj,ckj->c", w, jac, flow)
        den = np.einsum("ck,ckj,ckj->c", w, jac, jac)
        step = np.where(den > 1e-18, num / np.where(den > 1e-18, den, 1.0), 0.0)
        if not np.all(np.isfinite(step)):
            break
        delta = delta + step
        flow, ok = lifted.flow(delta)
        now = cost(flow)
        better = now < best_cost  # a step is kept only where it explains the pair's flow better
        best = np.where(better, delta, best)
        best_flow = np.where(better[:, None, None], flow, best_flow)
        best_cost = np.where(better, now, best_cost)
        if float(np.max(np.abs(step))) < 1e-6:
            break
    return best, best_flow, best_cost


def _residual_cost(residuals: NDArray[np.float64], weights: NDArray[np.float64], flow: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """(C,) weighted squared residuals of a pair's flow ``residuals`` (K, 2) against predicted flows (C, K, 2); a
    point a move takes out of view has zero flow: it counts as unexplained, it is not dropped."""
    return np.einsum("k,ck->c", weights, np.sum((residuals[None] - flow) ** 2, axis=2))


def _debiased(lifted: _Lifted, index: NDArray[np.int64], weights: NDArray[np.float64], normals: NDArray[np.float64],
              offsets: NDArray[np.float64], delta: NDArray[np.float64], gu: NDArray[np.float64],
              gv: NDArray[np.float64], gg: NDArray[np.float64], iterations: int = 3
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The values (C',) of the candidates ``index`` (C',) (their ``normals``, ``offsets``, ``delta``, ``gu``, ``gv``,
    ``gg``) whose exact motion (:class:`_Lifted`) the first-order solve would read as its
    solution ``delta``, and that motion's flow (C', K, 2): the first-order solve is the linear functional
    ``L(r) = sum w g.r / sum w g.g`` of the observed flow ``r``, and ``phi(v) = L(flow of the exact motion by v)``
    is inverted (Newton from ``delta``; ``phi'(0) = 1``). The data enter only through ``delta``."""
    step_size = 1e-4
    w = weights[None] * _inverse_depths(lifted.rays, normals, offsets)[1]  # the points the linear solve used
    scale = np.where(gg > 1e-18, 1.0 / np.where(gg > 1e-18, gg, 1.0), 0.0)

    def phi(flow: NDArray[np.float64]) -> NDArray[np.float64]:
        return scale * np.einsum("ck,ck->c", w, gu * flow[..., 0] + gv * flow[..., 1])

    value = delta.copy()
    flow, _ = lifted.flow(value, index)
    for _ in range(iterations):
        ahead, _ = lifted.flow(value + step_size, index)
        at, slope = phi(flow), (phi(ahead) - phi(flow)) / step_size
        # phi saturates (slope -> 0) only past the part's edge-on view: there the value is left where it is
        usable = np.isfinite(slope) & np.isfinite(at) & (slope > 0.2)
        step = np.where(usable, (delta - at) / np.where(usable, slope, 1.0), 0.0)
        value = value + step
        flow, _ = lifted.flow(value, index)
        if float(np.max(np.abs(step))) < 1e-6:
            break
    return value, flow


def _exact_values(cands: _Candidates, rays: NDArray[np.float64], residuals: NDArray[np.float64],
                  weights: NDArray[np.float64], normals: NDArray[np.float64], offsets: NDArray[np.float64],
                  delta: NDArray[np.float64], gu: NDArray[np.float64], gv: NDArray[np.float64],
                  gg: NDArray[np.float64], camera: Camera
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """One pair's values (C,) corrected from the first-order ``delta`` for the points' exact motion, their explained
    flow energy (C,) and that motion's flow (C, K, 2).

    Each pair's value solves the first-order flow at its first frame. A turn of 20 deg between the two frames of one
    pair (a door swung fast: synthetic clip 7 of seed 90210 turns 20 deg in 0.1 s) moves the points less than that
    flow says, so the value comes out short, and the chain of values with it. Where the exact motion explains at
    least ``_EXACT_SHARE`` of the pair's flow energy, the value is its least-squares solution (:func:`_refined`).
    Where it explains less, the large unexplained flow (a hand, a wrong hinge) correlates with the motion's
    second-order term and moves that minimum far from ``delta`` (rbo_laptop01's lid about a wrong hinge explains ~1 %
    of some pairs, and the exact solve took their values 1.4-2.7 times further, changing the real fits); there the
    value is only corrected for the motion's own curvature (:func:`_debiased`), which the unexplained flow does not
    enter."""
    total = float(np.sum(weights * np.sum(residuals * residuals, axis=1)))
    lifted = _Lifted.of(cands, rays, normals, offsets, camera)
    values, flow, cost = _refined(lifted, residuals, weights, delta)
    explained = total - cost
    weak = explained < _EXACT_SHARE * total
    if np.any(weak):
        k = np.flatnonzero(weak)
        other, other_flow = _debiased(lifted, k, weights, normals[k], offsets[k], delta[k], gu[k], gv[k], gg[k])
        values[k], flow[k] = other, other_flow
        explained[k] = total - _residual_cost(residuals, weights, other_flow)
    return values, explained, flow


@dataclass(frozen=True, slots=True, eq=False)
class _Sweep:
    """Per candidate: LS explained flow energy (C,) and per-pair increments (C, P); per-point residual norms of
    the first candidate when asked for."""

    explained: NDArray[np.float64]
    increments: NDArray[np.float64]
    residuals: tuple[NDArray[np.float64], ...] | None


def _sweep(cands: _Candidates, samples: FlowSamples, rays: Sequence[NDArray[np.float64]],
           weights: Sequence[NDArray[np.float64]], active: NDArray[np.bool_], reference: Plane,
           reference_position: int, camera: Camera, scored: NDArray[np.bool_], with_residuals: bool = False,
           exact: bool = False) -> _Sweep:
    """Follow every candidate from the reference frame outward, pair by pair, moving the part's plane by the
    values found so far, so the points of each pair are lifted onto the plane where that candidate has put the
    part (forward pairs in time order, then backward pairs in reverse order, each backward pair solved twice:
    once on the plane at its later frame, once on the plane its first solution gives). Each pair's value solves
    the first-order flow at its first frame; with ``exact`` it is then corrected for the points' exact motion
    (:func:`_exact_values`), which also gives the explained energy (without ``with_residuals`` only in the pairs
    where some candidate steps at least ``_EXACT_FROM``)."""
    count = len(cands.points)
    pairs = samples.sources.size
    increments = np.zeros((count, pairs))
    explained = np.zeros(count)
    residuals = [np.linalg.norm(r, axis=1) for r in samples.residuals_px]  # still pairs: residual = flow
    state: dict[int, NDArray[np.float64]] = {reference_position: np.zeros(count)}

    def nearest(position: int, forward: bool) -> NDArray[np.float64]:
        """The state at ``position``: known there, or interpolated between the closest known positions on either
        side, or else the closest known one at or before (forward) or after (backward) it. Pairs spanning several
        analysed frames start at every frame: a pair from frame 1 comes after the pair 0 -> 3 has put the part at
        frame 3, and the part at frame 1 is a third of the way there, not still at frame 0 (each of the
        interleaved chains of pairs then starts from where the part was, instead of lagging the first by one or
        two frames of motion and lifting its points onto a plane turned that much less)."""
        if position in state:
            return state[position]
        before = [k for k in state if k < position]
        after = [k for k in state if k > position]
        if before and after:
            lo, hi = max(before), min(after)
            share = (position - lo) / (hi - lo)
            return state[lo] + share * (state[hi] - state[lo])
        known = before if forward else after
        if not known:  # none on that side: the closest known one
            return state[min(state, key=lambda k: abs(k - position))]
        return state[max(known) if forward else min(known)]

    if with_residuals:
        pair_rays, pair_res, pair_w = list(rays), list(samples.residuals_px), list(weights)
    else:  # only the weighted points count (the coarse search weighs a subsample): leave the others out
        kept = [np.flatnonzero(w > 0.0) for w in weights]
        pair_rays = [r[k] for r, k in zip(rays, kept, strict=True)]
        pair_res = [r[k] for r, k in zip(samples.residuals_px, kept, strict=True)]
        pair_w = [w[k] for w, k in zip(weights, kept, strict=True)]

    fixed = _Fixed.of(cands, reference)
    terms: dict[int, NDArray[np.float64]] = {}

    def solve(i: int, values: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                           NDArray[np.float64] | None]:
        """The pair's values (C,), their explained energy (C,) and, with residuals, the first candidate's
        predicted flow (K, 2)."""
        normals, offsets = _plane_states(cands, reference, values, fixed)
        if i not in terms:
            terms[i] = _ray_terms(pair_rays[i])
        gr, gg, gu, gv = _pair_terms(cands, pair_rays[i], pair_res[i], pair_w[i], normals, offsets, camera, terms[i],
                                     fixed.moment)
        delta = np.where(gg > 1e-18, gr / np.where(gg > 1e-18, gg, 1.0), 0.0)
        if not exact or (not with_residuals and float(np.max(np.abs(delta))) < _EXACT_FROM):
            # the coarse search over the whole grid ranks on the first-order flow, and so does the local one
            # where every candidate's step is small (to first order right within ~1-2 %)
            first = np.stack([delta[0] * gu[0], delta[0] * gv[0]], axis=1) if with_residuals else None
            return delta, delta * gr, first
        # the local search and the final fits follow the exact motion of the points over the pair (exact_steps)
        delta, energy, flow = _exact_values(cands, pair_rays[i], pair_res[i], pair_w[i], normals, offsets, delta,
                                            gu, gv, gg, camera)
        return delta, energy, flow[0]

    def record(i: int, delta: NDArray[np.float64], energy: NDArray[np.float64],
               flow: NDArray[np.float64] | None) -> None:
        increments[:, i] = delta
        if scored[i]:
            explained[:] += energy
        if flow is not None:
            residuals[i] = np.linalg.norm(samples.residuals_px[i] - flow, axis=1)

    src, tgt = samples.sources, samples.targets
    for i in sorted((int(k) for k in np.flatnonzero(src >= reference_position)), key=lambda k: src[k]):
        start = nearest(int(src[i]), forward=True)
        if active[i]:
            delta, gr, g = solve(i, start)
            record(i, delta, gr, g)
        state.setdefault(int(tgt[i]), start + increments[:, i])
    for i in sorted((int(k) for k in np.flatnonzero(src < reference_position)), key=lambda k: -tgt[k]):
        end = nearest(int(tgt[i]), forward=False)
        if active[i]:
            delta = solve(i, end)[0]
            delta, gr, g = solve(i, end - delta)
            record(i, delta, gr, g)
        state.setdefault(int(src[i]), end - increments[:, i])
    return _Sweep(explained=explained, increments=increments, residuals=tuple(residuals) if with_residuals else None)


def _huber_weights(residuals: Sequence[NDArray[np.float64]], valid: Sequence[NDArray[np.bool_]],
                   scale: float) -> tuple[NDArray[np.float64], ...]:
    return tuple(np.where(v, np.where(r <= scale, 1.0, scale / np.maximum(r, 1e-12)), 0.0)
                 for r, v in zip(residuals, valid, strict=True))


def _robust_cost(residuals: Sequence[NDArray[np.float64]], valid: Sequence[NDArray[np.bool_]], scale: float) -> float:
    """Sum of Huber losses of per-point residual norms (threshold ``scale``) over valid points."""
    total = 0.0
    for r, v in zip(residuals, valid, strict=True):
        a = r[v] if r.size else r
        total += float(np.sum(np.where(a <= scale, 0.5 * a**2, scale * (a - 0.5 * scale))))
    return total


def _subsampled(weights: Sequence[NDArray[np.float64]], most: int) -> list[NDArray[np.float64]]:
    """Weights with all but about ``most`` evenly spread points of each pair set to 0 (for the coarse search)."""
    out = []
    for w in weights:
        step = max(1, math.ceil(w.size / most))
        keep = np.zeros(w.size)
        keep[::step] = 1.0
        out.append(w * keep)
    return out


def _fit_kind(kind: MotionType, samples: FlowSamples, rays: Sequence[NDArray[np.float64]],
              valid: Sequence[NDArray[np.bool_]], active: NDArray[np.bool_], moving: NDArray[np.bool_],
              reference: Plane, centroid: NDArray[np.float64], radius_m: float, reference_position: int, camera: Camera,
              cfg: FlowFitConfig, scale: float) -> tuple[float, NDArray[np.float64], NDArray[np.float64],
                                                         NDArray[np.float64]]:
    """(robust explained share, point, direction, increments) of the best ``kind`` model: a coarse search over
    the whole grid on a subsample of the points, a local search on all points, then Huber re-weighting. The
    ``active`` pairs (not still) are solved, the ``moving`` ones score the candidates; ``valid`` marks the points
    of the active pairs."""
    weights = [v.astype(np.float64) for v in valid]
    normal = reference.n
    if kind == "rotation":
        phis = np.linspace(0.0, math.pi, cfg.angle_steps, endpoint=False)
        offsets = np.linspace(-cfg.offset_reach, cfg.offset_reach, cfg.offset_steps) * radius_m
        cands = _rotation_candidates(centroid, normal, phis, offsets)
    else:
        dirs = _fibonacci_half_sphere(cfg.direction_steps)
        cands = _Candidates("translation", np.broadcast_to(centroid, dirs.shape).copy(), dirs)
    coarse = _sweep(cands, samples, rays, _subsampled(weights, cfg.search_points), active, reference,
                    reference_position, camera, moving)
    best = cands.take(int(np.argmax(coarse.explained)))
    if kind == "rotation":
        phi, off = _hinge_parameters(best.points[0], best.directions[0], centroid, normal)
        step_phi, step_s = math.pi / cfg.angle_steps, offsets[1] - offsets[0]
        local = _rotation_candidates(centroid, normal, phi + np.linspace(-1.0, 1.0, 7) * step_phi,
                                     off + np.linspace(-1.0, 1.0, 7) * step_s)
    else:
        dirs = _local_directions(best.directions[0], 1.5 * math.sqrt(4.0 * math.pi / cfg.direction_steps), 48)
        local = _Candidates("translation", np.broadcast_to(centroid, dirs.shape).copy(), dirs)
    fine = _sweep(local, samples, rays, weights, active, reference, reference_position, camera, moving,
                  exact=cfg.exact_steps)
    best = local.take(int(np.argmax(fine.explained)))
    sweep = _sweep(best, samples, rays, weights, active, reference, reference_position, camera, moving,
                   with_residuals=True, exact=cfg.exact_steps)
    for _ in range(cfg.passes):
        assert sweep.residuals is not None
        weights = list(_huber_weights(sweep.residuals, valid, scale))
        sweep = _sweep(best, samples, rays, weights, active, reference, reference_position, camera, moving,
                       with_residuals=True, exact=cfg.exact_steps)
    assert sweep.residuals is not None
    still = [np.linalg.norm(r, axis=1) for r in samples.residuals_px]
    scoring = [v & m for v, m in zip(valid, moving, strict=True)]
    share = 1.0 - _robust_cost(sweep.residuals, scoring, scale) / max(_robust_cost(still, scoring, scale), 1e-18)
    return share, best.points[0], best.directions[0], sweep.increments[0]


@dataclass(frozen=True, slots=True, eq=False)
class FlowGradient:
    """How the part's flow magnitude varies across it (the 2D signature of a hinge).

    Attributes:
        uniformity: median over the moving pairs of (low / high) fitted flow magnitude across the part (10th and
            90th percentiles of a linear model |flow| ~ a + b u + c v over the part's points): near 0 when the
            flow grows from a still edge (rotation about a hinge at that edge), near 1 when the whole part moves
            alike (translation).
        zero_line_px: (4,) two image points (x1, y1, x2, y2) of the line where one linear model fitted to all
            moving pairs (each pair's magnitudes divided by its median) vanishes: the hinge's image for a
            rotation; None when the fit is degenerate.
    """

    uniformity: float
    zero_line_px: tuple[float, float, float, float] | None


def _linear_magnitude(points: NDArray[np.float64], magnitude: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """(a, b, c) of |flow| ~ a + b u + c v, least squares with the worst fifth of the residuals dropped once."""
    if points.shape[0] < 6:
        return None
    design = np.column_stack([np.ones(points.shape[0]), points])
    coef = np.linalg.lstsq(design, magnitude, rcond=None)[0]
    err = np.abs(design @ coef - magnitude)
    keep = err <= np.quantile(err, 0.8)
    if keep.sum() >= 6:
        coef = np.linalg.lstsq(design[keep], magnitude[keep], rcond=None)[0]
    return np.asarray(coef, dtype=np.float64)


def _weighted_quantile(values: Sequence[float] | NDArray[np.float64], weights: Sequence[float] | NDArray[np.float64],
                       q: float) -> float:
    """The smallest of ``values`` whose cumulative weight (values sorted) reaches ``q`` of the total."""
    order = np.argsort(values)
    cum = np.cumsum(np.asarray(weights)[order])
    return float(np.asarray(values)[order][np.searchsorted(cum, q * cum[-1])])


def flow_gradient(samples: FlowSamples, moving: NDArray[np.bool_]) -> FlowGradient | None:
    """The :class:`FlowGradient` of the moving pairs; None without any."""
    ratios, weights, stacked_u, stacked_m = [], [], [], []
    for i in np.flatnonzero(moving):
        u = samples.points_px[i]
        m = np.linalg.norm(samples.residuals_px[i], axis=1)
        coef = _linear_magnitude(u, m)
        if coef is None:
            continue
        fitted = coef[0] + u @ coef[1:]
        high = float(np.quantile(fitted, 0.9))
        if high <= 1e-6:
            continue
        ratios.append(float(np.clip(np.quantile(fitted, 0.1) / high, 0.0, 1.0)))
        weights.append(float(np.median(m)))
        stacked_u.append(u)
        stacked_m.append(m / max(float(np.median(m)), 1e-6))
    if not ratios:
        return None
    uniformity = _weighted_quantile(ratios, weights, 0.5)
    coef = _linear_magnitude(np.concatenate(stacked_u), np.concatenate(stacked_m))
    line = None
    if coef is not None and math.hypot(coef[1], coef[2]) > 1e-9:
        a, b, c = coef
        norm = math.hypot(b, c)
        foot = -a * np.array([b, c]) / norm**2  # the point of the zero line nearest the image origin
        along = np.array([-c, b]) / norm
        centre = np.concatenate(stacked_u).mean(axis=0)
        foot = foot + float((centre - foot) @ along) * along  # moved along the line next to the part
        line = (float(foot[0] - 100 * along[0]), float(foot[1] - 100 * along[1]),
                float(foot[0] + 100 * along[0]), float(foot[1] + 100 * along[1]))
    return FlowGradient(uniformity=uniformity, zero_line_px=line)


@dataclass(frozen=True, slots=True, eq=False)
class FlowHinge:
    """A hinge read off the 2D flow field, camera and plane free.

    Near a hinge a part's flow is, to first order, an affine field ``r(u) = A u + b`` of rank one: every point
    moves along one direction ``t`` by an amount proportional to its signed distance to a line ``n . u = c`` (the
    hinge's image). Fitted per moving pair with RANSAC, ``A = s1 t n^T + ...`` (singular values s1 >= s2), the
    line is ``n . u = -t . b / s1``; the pairs' lines are averaged with weights ``s1 (1 - s2 / s1)``.

    Attributes:
        line_px: (x1, y1, x2, y2) two image points of the hinge line, next to the part.
        rank_one: weighted mean of ``1 - s2 / s1`` (1: a clean hinge pattern; a drawer's expansion about its
            vanishing point gives s2 close to s1, a sideways slide gives a small A altogether).
        pairs: pairs that gave a line.
    """

    line_px: tuple[float, float, float, float]
    rank_one: float
    pairs: int


def flow_hinge(samples: FlowSamples, moving: NDArray[np.bool_], min_gradient_px: float = 0.5) -> FlowHinge | None:
    """The :class:`FlowHinge` of the moving pairs (None when no pair shows a flow gradient of at least
    ``min_gradient_px`` across the part)."""
    import cv2

    angles, offsets, weights, ranks, centres = [], [], [], [], []
    for i in np.flatnonzero(moving):
        u, r = samples.points_px[i], samples.residuals_px[i]
        if u.shape[0] < 10:
            continue
        size = float(np.linalg.norm(u.max(axis=0) - u.min(axis=0)))
        threshold = max(0.5, 0.25 * float(np.median(np.linalg.norm(r, axis=1))))
        affine, inliers = cv2.estimateAffine2D(u.astype(np.float32), (u + r).astype(np.float32), method=cv2.RANSAC,
                                               ransacReprojThreshold=threshold)
        if affine is None or inliers is None or int(inliers.sum()) < 6:
            continue
        a = np.asarray(affine[:, :2], dtype=np.float64) - np.eye(2)
        b = np.asarray(affine[:, 2], dtype=np.float64)
        left, sv, right = np.linalg.svd(a)
        if sv[0] * size < min_gradient_px:
            continue
        n, t = right[0], left[:, 0]
        c = -float(t @ b) / float(sv[0])
        centre = u.mean(axis=0)
        if float(n @ centre) - c < 0:  # orient n so that the part lies on its positive side
            n, c = -n, -c
        rank = 1.0 - float(sv[1] / sv[0])
        angles.append(math.atan2(n[1], n[0]))
        offsets.append(c)
        weights.append(float(sv[0]) * size * rank)
        ranks.append(rank)
        centres.append(centre)
    if not weights or sum(weights) <= 0:
        return None
    w = np.asarray(weights)
    doubled = np.asarray(angles) * 2.0  # lines: n and -n are the same direction
    mean = 0.5 * math.atan2(float(w @ np.sin(doubled)), float(w @ np.cos(doubled)))
    n = np.array([math.cos(mean), math.sin(mean)])
    centre = np.average(np.asarray(centres), axis=0, weights=w)
    if float(n @ centre) < 0:
        n = -n
    # each pair's offset re-expressed along the mean normal: through its line's point nearest the part centre
    projected = []
    for ang, c, cen in zip(angles, offsets, centres, strict=True):
        ni = np.array([math.cos(ang), math.sin(ang)])
        foot = cen - (float(ni @ cen) - c) * ni
        projected.append(float(n @ foot))
    offset = _weighted_quantile(projected, w, 0.5)
    foot = centre - (float(n @ centre) - offset) * n
    along = np.array([-n[1], n[0]])
    line = (float(foot[0] - 100 * along[0]), float(foot[1] - 100 * along[1]),
            float(foot[0] + 100 * along[0]), float(foot[1] + 100 * along[1]))
    return FlowHinge(line_px=line, rank_one=float(np.average(ranks, weights=w)), pairs=len(weights))


def hinge_stillness(samples: FlowSamples, moving: NDArray[np.bool_], line_px: NDArray[np.float64],
                    band: float = 0.2) -> float | None:
    """How still a part's flow is along a 2D line compared with its flow farthest from it, camera and plane free.

    Per moving pair: the part's points are ranked by their distance to the (infinite) line; the ratio of the median
    flow magnitude of the nearest ``band`` of them to that of the farthest ``band``. Every point of a door or lid
    turning about a hinge moves in proportion to its distance from it, so the ratio is small for the hinge's own
    line (the points on it do not move), about 1 for a line across the part and above 1 for its free edge.
    Returns ``1 - ratio`` clipped to [0, 1], the upper quartile of the pairs' values weighted by their median
    flow: a part turns about its hinge during only some of the pairs in which its pixels move (a hand reaching
    for it, an arm crossing it, a reflection), so the hinge must be still in a good share of them, not in most;
    None without a moving pair of at least 10 points.
    """
    ends = np.asarray(line_px, dtype=np.float64).reshape(2, 2)
    along = ends[1] - ends[0]
    length = float(np.linalg.norm(along))
    if length < 1e-9:
        return None
    normal = np.array([-along[1], along[0]]) / length
    values, weights = [], []
    for i in np.flatnonzero(moving):
        u, r = samples.points_px[i], samples.residuals_px[i]
        if u.shape[0] < 10:
            continue
        dist = np.abs((u - ends[0]) @ normal)
        mag = np.linalg.norm(r, axis=1)
        order = np.argsort(dist, kind="stable")
        k = max(3, round(band * u.shape[0]))
        far = float(np.median(mag[order[-k:]]))
        if far <= 1e-9:
            continue
        values.append(float(np.clip(1.0 - float(np.median(mag[order[:k]])) / far, 0.0, 1.0)))
        weights.append(float(np.median(mag)))
    if not values or sum(weights) <= 0:
        return None
    return _weighted_quantile(values, weights, 0.75)


def _pairs(samples: FlowSamples, camera: Camera, cfg: FlowFitConfig
           ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], list[NDArray[np.float64]], list[NDArray[np.bool_]]] | None:
    """What every fit needs of the samples: the moving pairs (which score the candidates), the active ones (not
    still: solved), each pair's viewing rays, and its points' validity (those of the active pairs); None when no
    pair moves."""
    moving = samples.moving(cfg.min_flow_px, cfg.noise_factor)
    if samples.sources.size == 0 or not np.any(moving):
        return None
    active = samples.moving(cfg.still_flow_px, cfg.still_noise_factor) | moving
    rays = [camera.rays(u) for u in samples.points_px]
    valid = [np.full(u.shape[0], bool(m)) for u, m in zip(samples.points_px, active, strict=True)]
    return moving, active, rays, valid


def model_for_axis(kind: MotionType, point_m: NDArray[np.float64], direction: NDArray[np.float64],
                   samples: FlowSamples, reference: Plane, reference_position: int, camera: Camera, span_first: int,
                   span_count: int, config: FlowFitConfig | None = None) -> FlowModel | None:
    """The per-pair values and explained share of one given axis (a hinge lying in ``reference``, or a motion
    direction), with the same sweep, re-weighting and scoring as :func:`fit_flow`; None when no pair moves."""
    cfg = config or FlowFitConfig()
    pairs = _pairs(samples, camera, cfg)
    if pairs is None:
        return None
    moving, active, rays, valid = pairs
    scale = _scale(samples, moving, cfg)
    cands = _Candidates(kind, np.asarray(point_m, dtype=np.float64)[None],
                        np.asarray(direction, dtype=np.float64)[None])
    weights = [v.astype(np.float64) for v in valid]
    sweep = _sweep(cands, samples, rays, weights, active, reference, reference_position, camera, moving,
                   with_residuals=True, exact=cfg.exact_steps)
    for _ in range(cfg.passes):
        assert sweep.residuals is not None
        weights = list(_huber_weights(sweep.residuals, valid, scale))
        sweep = _sweep(cands, samples, rays, weights, active, reference, reference_position, camera, moving,
                       with_residuals=True, exact=cfg.exact_steps)
    assert sweep.residuals is not None
    still = [np.linalg.norm(r, axis=1) for r in samples.residuals_px]
    scoring = [v & m for v, m in zip(valid, moving, strict=True)]
    share = 1.0 - _robust_cost(sweep.residuals, scoring, scale) / max(_robust_cost(still, scoring, scale), 1e-18)
    increments = sweep.increments[0]
    values = integrate_increments(samples.sources, samples.targets, increments, np.ones(increments.size),
                                  span_first, span_count, cfg.smoothness)
    return FlowModel(kind=kind, point_m=cands.points[0], direction=cands.directions[0], increments=increments,
                     values=values, explained=float(np.clip(share, 0.0, 1.0)))


def _explained_energies(cands: _Candidates, samples: FlowSamples, reference: Plane, reference_position: int,
                        camera: Camera, cfg: FlowFitConfig, most_points: int | None = None
                        ) -> NDArray[np.float64] | None:
    """Least-squares explained flow energy (C,) of each candidate in one sweep (on about ``most_points`` points a
    pair when given, as the coarse search); None when no pair moves."""
    pairs = _pairs(samples, camera, cfg)
    if pairs is None:
        return None
    moving, active, rays, valid = pairs
    weights = [v.astype(np.float64) for v in valid]
    if most_points is not None:
        weights = _subsampled(weights, most_points)
    return _sweep(cands, samples, rays, weights, active, reference, reference_position, camera, moving).explained


def best_hinge(points_m: NDArray[np.float64], directions: NDArray[np.float64], normals: NDArray[np.float64],
               samples: FlowSamples, reference_position: int, camera: Camera, config: FlowFitConfig | None = None
               ) -> int | None:
    """Of C hinges, each on its own plane through it (``points_m``, unit ``directions`` and plane ``normals``,
    each (C, 3); every normal perpendicular to its direction), the index of the one about which turning explains
    the most flow energy (one least-squares sweep of all C, as the coarse search scores its candidates); None when
    no pair moves. The same hinge on planes turned about it (``flow_track``'s plane tilts), or a hinge turned within
    its view plane (:func:`hinges_in_view_plane`)."""
    points = np.array(points_m, dtype=np.float64).reshape(-1, 3)  # copies: the callers pass broadcast views
    normals = np.array(normals, dtype=np.float64).reshape(-1, 3)
    cands = _Candidates("rotation", points, np.array(directions, dtype=np.float64).reshape(-1, 3), normals)
    reference = Plane.from_normal_offset(normals[0], float(normals[0] @ points[0]))  # unused: each has its own plane
    energies = _explained_energies(cands, samples, reference, reference_position, camera, config or FlowFitConfig())
    return None if energies is None else int(np.argmax(energies))


def hinges_in_view_plane(point_m: NDArray[np.float64], direction: NDArray[np.float64], normal: NDArray[np.float64],
                         turns_rad: Sequence[float]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                            NDArray[np.float64]]:
    """(points, directions, normals), each (1 + K, 3): a hinge (its part's plane normal with it) and the same hinge
    turned by each of ``turns_rad`` about the normal of its view plane (the plane through the camera centre and
    the hinge), about the camera centre: every turned hinge lies in that view plane, so all project onto the same
    2D line; only how the line runs in depth differs, which a lifted 2D line gets from the detected plane."""
    point = np.asarray(point_m, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    view = np.cross(point, d)
    norm = float(np.linalg.norm(view))
    if norm < 1e-9:
        return point[None], d[None], n[None]
    rots = rotation_matrices(view / norm, [0.0, *turns_rad])
    return rots @ point, rots @ d, rots @ n


def translation_in_plane(samples: FlowSamples, reference: Plane, centroid_m: NDArray[np.float64],
                         reference_position: int, camera: Camera, span_first: int, span_count: int,
                         config: FlowFitConfig | None = None, steps: int = 24) -> FlowModel | None:
    """The translation within ``reference`` (a sliding door's or window's) that best explains ``samples``: the
    best of ``steps`` in-plane directions over 180 degrees on the coarse search's subsample of points, then its
    values and explained share as :func:`model_for_axis` gives them; None when no pair moves."""
    cfg = config or FlowFitConfig()
    e1, e2 = plane_basis(reference.n)
    phis = np.linspace(0.0, math.pi, steps, endpoint=False)
    dirs = np.cos(phis)[:, None] * e1[None] + np.sin(phis)[:, None] * e2[None]
    cands = _Candidates("translation", np.broadcast_to(centroid_m, dirs.shape).copy(), dirs)
    energies = _explained_energies(cands, samples, reference, reference_position, camera, cfg, cfg.search_points)
    if energies is None:
        return None
    best = dirs[int(np.argmax(energies))]
    return model_for_axis("translation", centroid_m, best, samples, reference, reference_position, camera,
                          span_first, span_count, cfg)


def _scale(samples: FlowSamples, moving: NDArray[np.bool_], cfg: FlowFitConfig) -> float:
    """The Huber threshold models are compared with: ``huber_scale`` times the median flow of the moving pairs."""
    chosen = [r for r, m in zip(samples.residuals_px, moving, strict=True) if m and r.size] \
        or list(samples.residuals_px)
    magnitudes = np.concatenate([np.linalg.norm(r, axis=1) for r in chosen])
    return max(cfg.huber_scale * float(np.median(magnitudes)), cfg.min_flow_px)


def fit_flow(samples: FlowSamples, reference: Plane, centroid_m: NDArray[np.float64], radius_m: float,
             camera: Camera, span_first: int, span_count: int, reference_position: int,
             config: FlowFitConfig | None = None, kinds: tuple[MotionType, ...] = ("rotation", "translation"),
             ) -> FlowFitResult | None:
    """The rotation or translation of ``reference`` (the part's plane at ``reference_position``) that best
    explains ``samples``; None when no pair moves.

    Args:
        samples: the part's flow, pairs inside the span.
        reference: the part's plane at ``reference_position`` (camera frame).
        centroid_m: the part's centroid on ``reference``.
        radius_m: the part's size (largest centroid-to-outline distance), scales the hinge offsets tried.
        camera: the working frames' camera.
        span_first, span_count: the positions the values are reported for.
        reference_position: the position the plane belongs to.
        config: settings.
        kinds: the models tried (both by default).
    """
    cfg = config or FlowFitConfig()
    pairs = _pairs(samples, camera, cfg)
    if pairs is None:
        return None
    moving, active, rays, valid = pairs
    scale = _scale(samples, moving, cfg)
    results = {kind: _fit_kind(kind, samples, rays, valid, active, moving, reference, centroid_m, radius_m,
                               reference_position, camera, cfg, scale) for kind in kinds}
    models = []
    for kind in sorted(results, key=lambda k: -results[k][0]):
        explained, point, direction, increments = results[kind]
        values = integrate_increments(samples.sources, samples.targets, increments, np.ones(increments.size),
                                      span_first, span_count, cfg.smoothness)
        models.append(FlowModel(kind=kind, point_m=point, direction=direction, increments=increments, values=values,
                                explained=float(np.clip(explained, 0.0, 1.0))))
    best = models[0]
    other = models[1].explained if len(models) > 1 else 0.0
    return FlowFitResult(kind=best.kind, point_m=best.point_m, direction=best.direction, increments=best.increments,
                         values=best.values, explained=best.explained, explained_other=other,
                         margin=best.explained - other, moving_pairs=moving, models=tuple(models), scale_px=scale)


def _local_directions(centre: NDArray[np.float64], radius_rad: float, count: int) -> NDArray[np.float64]:
    e1, e2 = plane_basis(centre)
    k = np.arange(count) + 0.5
    r = radius_rad * np.sqrt(k / count)
    t = k * math.pi * (3.0 - math.sqrt(5.0))
    dirs = centre[None] + np.tan(r)[:, None] * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
    dirs = np.concatenate([centre[None], dirs])
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


