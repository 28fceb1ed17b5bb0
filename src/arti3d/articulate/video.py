"""Temporal optimisation of a video's detections (paper 4.2, spec 5). Frame: camera, metres; pixels.

``articulate_video`` = tracking (``arti3d.track``) + one 3D explanation per track (solve.py) +
re-scoring: detections of tracks without an accepted explanation, and detections in no track, keep
their data but have their score multiplied by ``unexplained_score_factor`` (spec 5.2, exactly once).
Detections of explained tracks optionally get the 2D axis re-projected from the 3D axis.

With the flow method (``config.method == "flow"`` and a flow given), each track is explained by the flow of its
pixels (``flow_track.py``) and its moving window is where that flow moves and its fitted values change, less the
rests at its ends that direct looks from its end frames see (``still_ends.py``), kept only where one direct look
between its extreme fitted states sees its pixels move (``stroke_check.py``); a track
that moves at the same time as a more confident articulation of another part is explained again with that part's
boxes hidden (``ArticulationConfig.hide_stronger_parts``: flow bleeds across a moving outline). Then moving regions
the detector missed become motion tracks (``motion_tracks.py``), explained the same way (``source="motion"``,
confidence x ``MotionTrackConfig.confidence_factor``) and, once accepted on their own frames, continued by their
flow like a detector track. A motion articulation that contradicts a detector track's
articulation (the other type, at the same time, over the same part) is dropped, unless that articulation's modelled
masks miss its detected ones: then it is the detector's that goes. Finally ``one_per_part`` keeps one
articulation per moving part.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.articulation import build_articulation, moving_span, rest_values, value_strokes
from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.flow_fit import PairSource
from arti3d.articulate.flow_track import (
    AxesAt,
    FlowTrackFit,
    HandsAt,
    continue_by_flow,
    flow_gap_positions,
    solve_track_by_flow,
)
from arti3d.articulate.motion_tracks import MotionTrackConfig, motion_confirmed, motion_detections
from arti3d.articulate.observations import TrackObservations, observe_track, position_frame_indices
from arti3d.articulate.solve import Solution, solve_track
from arti3d.articulate.still_ends import still_ends
from arti3d.articulate.stroke_check import observed_stroke
from arti3d.errors import InputError
from arti3d.geometry.axis2d import encode_translation_axis, line_params_from_points
from arti3d.geometry.boxes import box_area, box_iou, fill_boxes, inside_share
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import simplified_outline
from arti3d.occluders import FrameMasks
from arti3d.results import Articulation, ArticulationMethod, FrameDetection, Track
from arti3d.track import build_tracks, detection_frame_indices

__all__ = ["ArticulationOutput", "CandidatesFor", "articulate_video", "optimize"]

#: The moving regions per analysed frame -> more detections per analysed frame (``articulate_video``).
CandidatesFor = Callable[[Sequence[Sequence[FrameDetection]]], Sequence[Sequence[FrameDetection]]]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True)
class ArticulationOutput:
    """Result of :func:`articulate_video`.

    Attributes:
        tracks: every track built from the detections.
        articulations: the accepted explanations (one per explained track, by track id).
        detections: the input detections re-scored (and, for explained tracks, with re-projected axes).
        tracked: the detections the tracks index, with the detector's scores: the input detections, and after
            each frame's own the candidates that motion confirmed (``articulate_video(candidates_for)``); empty where
            no tracking ran (the baselines).
    """

    tracks: tuple[Track, ...]
    articulations: tuple[Articulation, ...]
    detections: tuple[tuple[FrameDetection, ...], ...]
    tracked: tuple[tuple[FrameDetection, ...], ...] = ()


def _check_inputs(detections: Sequence[Sequence[FrameDetection]], camera: Camera,
                  occluders: Sequence[NDArray[np.bool_] | None] | None, timestamps_s: Sequence[float] | None) -> None:
    n = len(detections)
    if occluders is not None:
        if len(occluders) != n:
            raise InputError(f"occluders: expected one entry per analysed frame ({n}). Got {len(occluders)}")
        for i, occ in enumerate(occluders):
            if occ is not None and np.shape(occ) != (camera.height, camera.width):
                raise InputError(f"occluders[{i}]: expected shape {(camera.height, camera.width)}. "
                                 f"Got {np.shape(occ)}")
    if timestamps_s is not None:
        if len(timestamps_s) != n:
            raise InputError(f"timestamps_s: expected one per analysed frame ({n}). Got {len(timestamps_s)}")
        t = np.asarray(timestamps_s, dtype=np.float64)
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("timestamps_s: expected finite, strictly increasing seconds")


def _rewrite(det: FrameDetection, art: Articulation, i: int) -> FrameDetection:
    line = art.axis_lines_px[i]
    if line is None:
        return det
    if det.kind == "rotation" and art.kind == "rotation":
        params = line_params_from_points(line[:2], line[2:], det.center_px)
        if params[0] == 0.0 and params[1] == 0.0:
            return det
        return dataclasses.replace(det, rotation_axis=params)
    if det.kind == "translation" and art.kind == "translation":
        return dataclasses.replace(det, translation_axis=encode_translation_axis(line, det.center_px))
    return det


def _rescore(detections: Sequence[Sequence[FrameDetection]], tracks: Sequence[Track],
             articulations: Sequence[Articulation], frame_positions: dict[int, int],
             config: ArticulationConfig) -> tuple[tuple[FrameDetection, ...], ...]:
    out = [list(frame) for frame in detections]
    explained: set[tuple[int, int]] = set()
    by_track = {a.track_id: a for a in articulations}
    for track in tracks:
        art = by_track.get(track.track_id)
        if art is None:
            continue
        index_in_art = {f: i for i, f in enumerate(art.frames)}
        for frame, j in zip(track.frames, track.detection_indices, strict=True):
            pos = frame_positions[frame]
            explained.add((pos, j))
            if config.rewrite_explained_axes:
                out[pos][j] = _rewrite(out[pos][j], art, index_in_art[frame])
    for pos, frame_dets in enumerate(out):
        for j, det in enumerate(frame_dets):
            if (pos, j) not in explained:
                frame_dets[j] = dataclasses.replace(det, score=det.score * config.unexplained_score_factor)
    return tuple(tuple(frame_dets) for frame_dets in out)


class _PartsHidden(FrameMasks):
    """Per-analysed-frame occluders with boxes added (built when a frame is asked for): the pixels of the parts
    that more confident articulations move there, hidden from another track's fit like a person's."""

    def __init__(self, base: Sequence[NDArray[np.bool_] | None] | None, count: int, height: int, width: int,
                 boxes_at: dict[int, list[tuple[float, float, float, float]]]) -> None:
        self._base, self._count, self._shape, self._boxes = base, count, (height, width), boxes_at

    def __len__(self) -> int:
        return self._count

    def _mask(self, index: int) -> NDArray[np.bool_] | None:
        base = None if self._base is None else self._base[index]
        boxes = self._boxes.get(index)
        if not boxes:
            return base
        return fill_boxes(np.zeros(self._shape, dtype=bool) if base is None else np.array(base, dtype=bool), boxes)


def _apart_from_stronger(articulations: Sequence[Articulation], tracks: Sequence[Track],
                         detections: Sequence[Sequence[FrameDetection]], frame_positions: dict[int, int],
                         span_frames: NDArray[np.int64], camera: Camera, cfg: ArticulationConfig,
                         occluders: Sequence[NDArray[np.bool_] | None] | None,
                         timestamps_s: Sequence[float] | None, flow: PairSource, axes_at: AxesAt | None,
                         hands_at: HandsAt | None, nested_min: float = 0.5) -> list[Articulation]:
    """The detector tracks' flow articulations, each (most confident first) explained again where more confident
    ones move at the same time, with their parts' boxes (``part_boxes_px``) over their moving windows hidden like
    people: dense flow bleeds across a moving part's outline into whatever borders it (a table top under a
    microwave door that swings over its edge), as it does across an arm's. Only other parts are hidden: not one
    whose box (median over its moving window, ``_part_box``) lies ``nested_min`` or more inside the track's, or
    the track's inside it (the same part found twice, or a part within a part: ``one_per_part`` decides those). A
    track that no longer moves is dropped; one that still does keeps its new fit. Returned in the input's
    order."""
    by_id = {t.track_id: t for t in tracks}
    box_of = {a.track_id: _part_box(a, by_id[a.track_id], detections, frame_positions) for a in articulations}
    kept: list[Articulation] = []
    for art in sorted(articulations, key=lambda a: -a.confidence):
        boxes_at: dict[int, list[tuple[float, float, float, float]]] = {}
        mine = box_of[art.track_id]
        for other in kept:
            theirs = box_of[other.track_id]
            if other.part_boxes_px is None or other.moving_frames is None or not _windows_overlap(
                    other.moving_frames, art.moving_frames) or _nested_share(mine, theirs) >= nested_min:
                continue  # not at the same time, or the same part (or one inside the other): one_per_part decides
            lo, hi = other.moving_frames
            for frame, box in zip(other.frames, other.part_boxes_px, strict=True):
                if box is not None and lo <= frame <= hi and frame in frame_positions:
                    boxes_at.setdefault(frame_positions[frame], []).append(box)
        if boxes_at:
            hidden = _PartsHidden(occluders, len(detections), camera.height, camera.width, boxes_at)
            again = _explain(by_id[art.track_id], detections, frame_positions, span_frames, camera, cfg, hidden,
                             timestamps_s, flow, "flow", axes_at=axes_at, hands_at=hands_at)
            if again is None:
                _LOG.debug("track %d: still once the parts of more confident articulations are hidden; dropped",
                           art.track_id)
                continue
            art = again
        kept.append(art)
    order = {a.track_id: i for i, a in enumerate(articulations)}
    return sorted(kept, key=lambda a: order[a.track_id])


def _explain(track: Track, detections: Sequence[Sequence[FrameDetection]], frame_positions: dict[int, int],
             span_frames: NDArray[np.int64], camera: Camera, cfg: ArticulationConfig,
             occluders: Sequence[NDArray[np.bool_] | None] | None, timestamps_s: Sequence[float] | None,
             flow: PairSource | None, method: ArticulationMethod,
             min_moving_pairs: int | None = None, continue_lost: bool = True,
             axes_at: AxesAt | None = None, hands_at: HandsAt | None = None, plane_seen: bool = True,
             judged_alone: Callable[[Articulation], bool] | None = None) -> Articulation | None:
    """One track's articulation (None: not explained), by its flow when ``flow`` is given, else its masks;
    ``continue_lost``: a flow articulation whose motion reaches an end of its track is continued where the track's
    detections stop (``flow_track.continue_by_flow``). ``judged_alone`` (motion tracks, with ``flow``): the
    articulation is first built on the track's own frames, where it must also pass this test, and only then
    continued so: a region's own test of motion is stricter than the flow fit's (``MotionTrackConfig.min_flow_px``,
    ``noise_factor`` against ``FlowFitConfig``'s), so a part's slow start and end lie outside its region's frames,
    but a motion seen only there is no part's. Should the continued one fail a check, the first is kept."""
    obs = observe_track(track, detections, frame_positions, span_frames, camera, cfg, occluders, timestamps_s)
    if obs is None:
        return None
    if flow is None:
        solved = solve_track(obs, camera, cfg)
        return None if solved is None else _finished(track, detections, frame_positions, span_frames, camera, cfg,
                                                     occluders, timestamps_s, None, method, min_moving_pairs, obs,
                                                     solved, None, None)
    fit = solve_track_by_flow(obs, flow, camera, occluders, cfg.flow, cfg, min_moving_pairs, axes_at, hands_at,
                              plane_seen)
    if fit.solution is None:
        _LOG.debug("track %d: no articulation (%s)", track.track_id, fit.reason)
        return None
    alone = (obs, fit.solution, fit.moving_positions)
    if judged_alone is None:
        grown = _continued(obs, fit, flow, camera, occluders, span_frames, timestamps_s, cfg) if continue_lost else None
        return _finished(track, detections, frame_positions, span_frames, camera, cfg, occluders, timestamps_s, flow,
                         method, min_moving_pairs, *(grown or alone), fit)
    art = _finished(track, detections, frame_positions, span_frames, camera, cfg, occluders, timestamps_s, flow,
                    method, min_moving_pairs, *alone, fit)
    if art is None or not judged_alone(art):
        return None
    grown = _continued(obs, fit, flow, camera, occluders, span_frames, timestamps_s, cfg)
    if grown is None:
        return art
    longer = _finished(track, detections, frame_positions, span_frames, camera, cfg, occluders, timestamps_s, flow,
                       method, min_moving_pairs, *grown, fit)
    if longer is not None and longer.moving_frames != art.moving_frames:
        _LOG.debug("track %d: accepted over %s, continued by its flow over %s", track.track_id, art.moving_frames,
                   longer.moving_frames)
    return art if longer is None else longer


def _continued(obs: TrackObservations, fit: FlowTrackFit, flow: PairSource, camera: Camera,
               occluders: Sequence[NDArray[np.bool_] | None] | None, span_frames: NDArray[np.int64],
               timestamps_s: Sequence[float] | None, cfg: ArticulationConfig
               ) -> tuple[TrackObservations, Solution, tuple[int, int]] | None:
    """(observations, solution, moving positions) of a flow fit continued where its motion reaches an end of its
    track (``flow_track.continue_by_flow``: the detector lost the part while it still moved); None where it does not
    reach one, or the part moves in none of the frames beyond."""
    stretch, sol = fit.moving_positions, fit.solution
    if stretch is None or sol is None or fit.samples is None:
        return None
    first, last = int(obs.span_positions[0]), int(obs.span_positions[-1])
    gap = flow_gap_positions(obs, cfg.flow)
    at_start, at_end = stretch[0] <= first + gap, stretch[1] >= last - gap
    if not (at_start or at_end):
        return None
    continued = continue_by_flow(obs, sol, fit.samples, flow, camera, occluders, span_frames, timestamps_s, cfg.flow,
                                 before=at_start, after=at_end)
    if continued is None:
        return None
    longer, sol = continued
    return longer, sol, (int(longer.span_positions[0]) if at_start else stretch[0],
                         int(longer.span_positions[-1]) if at_end else stretch[1])


def _finished(track: Track, detections: Sequence[Sequence[FrameDetection]], frame_positions: dict[int, int],
              span_frames: NDArray[np.int64], camera: Camera, cfg: ArticulationConfig,
              occluders: Sequence[NDArray[np.bool_] | None] | None, timestamps_s: Sequence[float] | None,
              flow: PairSource | None, method: ArticulationMethod, min_moving_pairs: int | None,
              obs: TrackObservations, sol: Solution, stretch: tuple[int, int] | None,
              fit: FlowTrackFit | None) -> Articulation | None:
    """:func:`_explain`'s articulation of ``sol`` over ``obs`` (continued or not) and, for a flow fit (``fit``;
    None: explained by its masks), its moving window from the positions ``stretch`` where its pixels move, and the
    checks on it."""
    stillness = None if fit is None else fit.hinge_stillness
    room = None if fit is None else fit.room
    runs: tuple[tuple[int, int], ...] = () if fit is None else fit.other_stretches
    art = build_articulation(obs, sol, camera, cfg, method=method)
    if stretch is not None:  # the part moves where its pixels move (flow) and its fitted state changes (values)
        frames = span_frames[list(stretch)]
        least = cfg.flow.min_moving_pairs if min_moving_pairs is None else min_moving_pairs
        main = (int(frames[0]), int(frames[1]))
        others = [(int(span_frames[a]), int(span_frames[b])) for a, b in runs]
        held = held_strokes(art, main, others, cfg.flow.held_stroke_share)
        # the part at the reference frame, for the direct looks across its strokes (the window does not move it)
        mask = None if flow is None else _reference_mask(art, track, detections, frame_positions)
        values_window = art.moving_frames
        if flow is not None:
            values_window = _seen_strokes(art, mask, flow, camera, span_frames, cfg, track.track_id)
        window = moving_window(main, values_window, span_frames, least, held)
        if held:
            _LOG.debug("track %d: its stretches of moving pixels %s continue the main one %s after a hold (values "
                       "%s): moving window %s", track.track_id, held, main, art.moving_frames, window)
        if window is None:  # flow and values agree on no real motion
            _LOG.debug("track %d: its flow and its values move together over < %d analysed frames; "
                       "no articulation", track.track_id, least)
            return None
        if cfg.flow.still_end_frac > 0 and flow is not None:
            window = _moved_in(obs, window, span_frames, flow, camera, occluders, cfg)
            if _analysed_frames(window, span_frames) < least:
                _LOG.debug("track %d: at rest over all but %s of its moving window; no articulation",
                           track.track_id, window)
                return None
        ends = np.searchsorted(span_frames, window)  # the window's analysed positions
        if timestamps_s is not None and (float(timestamps_s[int(ends[1])])
                                         - float(timestamps_s[int(ends[0])])) < cfg.flow.min_moving_s:
            _LOG.debug("track %d: it moves for less than %.2f s (frames %d-%d); no articulation", track.track_id,
                       cfg.flow.min_moving_s, window[0], window[1])
            return None
        art = dataclasses.replace(art, moving_frames=window)
        if cfg.flow.min_stroke_frac > 0 and flow is not None:
            seen = None if mask is None else observed_stroke(art, mask, flow, camera, span_frames,
                                                             contrast_min=cfg.flow.stroke_contrast_min)
            if seen is not None:
                _LOG.debug("track %d: stroke check from frame %d to %d: direct pair %.1f px (patches %.1f), chain "
                           "%.1f px (patches %.1f), patches between them %.1f (%s)", track.track_id,
                           seen.first_frame, seen.last_frame, seen.direct_px, seen.direct_error, seen.chained_px,
                           seen.chained_error, seen.contrast, "decisive" if seen.decisive else "not decisive")
            if seen is not None and seen.observed_frac < cfg.flow.min_stroke_frac:
                _LOG.debug("track %d: from frame %d to %d its pixels moved %.1f px (the fit says %.1f): under %.1f %% "
                           "of the image; no articulation", track.track_id, seen.first_frame, seen.last_frame,
                           seen.observed_px, seen.predicted_px, 100 * cfg.flow.min_stroke_frac)
                return None
    if stillness is not None:
        art = dataclasses.replace(art, fit=dataclasses.replace(art.fit, hinge_stillness=stillness))
    if room is not None:
        art = dataclasses.replace(art, up_direction=(float(room.up[0]), float(room.up[1]), float(room.up[2])))
    _LOG.debug("track %d explained as %s (score %.3f)", track.track_id, art.kind, art.confidence)
    return art


def _seen_strokes(art: Articulation, mask: NDArray[np.bool_] | None, flow: PairSource, camera: Camera,
                  span_frames: NDArray[np.int64], cfg: ArticulationConfig, track_id: int) -> tuple[int, int] | None:
    """The values' moving window (as ``Articulation.moving_frames``) over the strokes that the video shows.

    The fitted values are cut into monotone strokes (``value_strokes``, turning where they go back by more than
    ``stroke_reversal_frac`` of their range). The largest stroke is the motion. The strokes before and after it
    count where the video sees them: one direct look across the stroke (``stroke_check``, the direct flow pair or
    the chain of short pairs, whichever the part's patches match better; ``mask`` is the part at the reference
    frame) sees the part's pixels move as the fitted stroke moves them, within a factor of 1 / ``stroke_seen_share``
    either way, or both the fit and the look move them by ``stroke_seen_frac`` of the image's longer side or more
    (as the whole motion must, ``min_stroke_frac``). Strokes the video does not see are cut from the ends, up to
    the first it sees.

    - A door shut and then filmed from a moving hand keeps changing its fitted angle by parallax pair after pair
      (real dev set, a3d_teaser_microwave: 24 deg closing by frame 40, then 5 deg back and 11 on by frame 89, whose
      40 px the look sees as 6.5): cut.
    - A look that sees far more than a small fitted stroke saw something else move over the part: the mirrored
      rbo_laptop01's lid dips 6 deg before it closes (2.8 px as fitted, 29.9 seen, a hand coming in): cut.
    - A fit that overstates a real stroke, as d3dhoi_oven's door dropping towards the camera (111 px as fitted, 22
      seen), and a door opened, held and shut: kept.
    """
    values = np.asarray(art.values_deg_or_m, dtype=np.float64)
    frames = np.asarray(art.frames, dtype=np.int64)
    if mask is None or values.size < 2 or cfg.flow.stroke_reversal_frac <= 0:
        return art.moving_frames
    strokes = value_strokes(values, cfg.flow.stroke_reversal_frac * float(np.ptp(values)))
    if len(strokes) <= 1:
        return art.moving_frames
    main = int(np.argmax([abs(float(values[b] - values[a])) for a, b in strokes]))
    bar_px = cfg.flow.stroke_seen_frac * max(camera.width, camera.height)
    share = cfg.flow.stroke_seen_share

    def seen(a: int, b: int) -> bool:
        over = dataclasses.replace(art, moving_frames=(int(frames[a]), int(frames[b])))
        look = observed_stroke(over, mask, flow, camera, span_frames, contrast_min=cfg.flow.stroke_contrast_min)
        out = look is None or (share * look.predicted_px <= look.observed_px <= look.predicted_px / max(share, 1e-9)
                               or min(look.predicted_px, look.observed_px) >= bar_px)
        _LOG.debug("track %d: value stroke over frames %d-%d (%.3g): %s%s", track_id, int(frames[a]),
                   int(frames[b]), float(values[b] - values[a]), "no look" if look is None else
                   f"its pixels moved {look.observed_px:.1f} px (the fit says {look.predicted_px:.1f})",
                   "" if out else ": not seen")
        return out

    lo_stroke = next((k for k in range(main) if seen(*strokes[k])), main)
    hi_stroke = next((k for k in range(len(strokes) - 1, main, -1) if seen(*strokes[k])), main)
    if lo_stroke == 0 and hi_stroke == len(strokes) - 1:
        return art.moving_frames
    # values before the first stroke and after the last move by less than the reversal: they stay where it is seen
    lo = 0 if lo_stroke == 0 else strokes[lo_stroke][0]
    hi = values.size - 1 if hi_stroke == len(strokes) - 1 else strokes[hi_stroke][1]
    tol = cfg.moving_tolerance_deg if art.kind == "rotation" else cfg.moving_tolerance_m  # the reported units
    window = moving_span(values[lo:hi + 1], frames[lo:hi + 1], tol, cfg.moving_range_fraction)
    _LOG.debug("track %d: its values move over %s; over the strokes seen, %s", track_id, art.moving_frames, window)
    return window


def _moved_in(obs: TrackObservations, window: tuple[int, int], span_frames: NDArray[np.int64], flow: PairSource,
              camera: Camera, occluders: Sequence[NDArray[np.bool_] | None] | None, cfg: ArticulationConfig
              ) -> tuple[int, int]:
    """``window`` (frames) with its ends moved in over the frames where the part was at rest (``still_ends``)."""
    lo, hi = (int(p) for p in np.searchsorted(span_frames, window))
    partner = flow.partner(lo)
    step = 1 if partner is None else max(1, partner - lo)
    spacing = float(np.median(np.diff(obs.span_times))) if obs.span_times.size > 1 else 0.0
    if obs.time_unit != "s" or spacing <= 0:
        spacing = 1.0 / 30.0  # frame indices as time: 30 fps assumed, as flow_gap_positions does
    min_rest = math.ceil(cfg.flow.still_end_min_s / spacing - 1e-6)
    start, end = still_ends(obs, (lo, hi), flow, camera, occluders, step, min_rest,
                            cfg.flow.still_end_frac * max(camera.width, camera.height), cfg.flow.fit.max_points)
    moved = (int(span_frames[start]), int(span_frames[end]))
    if moved != window:
        _LOG.debug("track %d: at rest at the ends of its moving window %s: %s", obs.track.track_id, window, moved)
    return moved


def moving_window(flow_window: tuple[int, int], value_window: tuple[int, int] | None,
                  span_frames: NDArray[np.int64], least_frames: int,
                  other_stretches: Sequence[tuple[int, int]] = ()) -> tuple[int, int] | None:
    """The moving window of a flow-explained track: where the flow says its pixels move and its fitted values
    change (flow alone also moves with a hand passing over a still part); the flow's window when the values
    never change or the two do not meet. None when that window holds fewer than ``least_frames`` of the
    analysed ``span_frames``: no motion worth reporting.

    ``flow_window`` is the stretch of moving pixels with the most flow; ``other_stretches`` (frames) are the
    track's other stretches. Where the values' window meets the flow's, every other stretch that meets the values'
    window too joins it: a door opened, held open for a second and shut is one motion, its pixels still in
    between, and the values say it stayed open (``moving_span``: from the last frame at the start value to the
    first at the end value)."""
    window = flow_window
    if value_window is not None:
        lo, hi = max(flow_window[0], value_window[0]), min(flow_window[1], value_window[1])
        if lo <= hi:
            joined = [s for s in other_stretches if s[0] <= value_window[1] and s[1] >= value_window[0]]
            first = min([flow_window[0], *(s[0] for s in joined)])
            last = max([flow_window[1], *(s[1] for s in joined)])
            lo, hi = max(first, value_window[0]), min(last, value_window[1])
        window = (lo, hi) if lo <= hi else flow_window
    return window if _analysed_frames(window, span_frames) >= least_frames else None


def _analysed_frames(window: tuple[int, int], span_frames: NDArray[np.int64]) -> int:
    """How many of the analysed ``span_frames`` lie in ``window`` (frames, inclusive)."""
    return int(np.count_nonzero((span_frames >= window[0]) & (span_frames <= window[1])))


def held_strokes(art: Articulation, main: tuple[int, int], others: Sequence[tuple[int, int]], share: float
                 ) -> list[tuple[int, int]]:
    """Of ``others`` (frames), the stretches of moving pixels that continue the main one's motion after the part
    was held still: each changes the fitted value by at least ``share`` of its range (a stroke, not a blip of
    flow), and over every frame between it and the main stretch the part stays at least that share of the range
    away from both its start and its end value (held open, not returned to rest). ``share`` 0 keeps none."""
    if share <= 0 or not others:
        return []
    frames = np.asarray(art.frames, dtype=np.int64)
    values = np.asarray(art.values_deg_or_m, dtype=np.float64)
    span = float(np.ptp(values)) if values.size else 0.0
    if span <= 0:
        return []
    margin = share * span
    start, end = rest_values(values)

    def within(lo: int, hi: int) -> NDArray[np.float64]:
        return values[(frames >= lo) & (frames <= hi)]

    out = []
    for other in others:
        stroke = within(*other)
        gap = within(main[1], other[0]) if other[0] > main[1] else within(other[1], main[0])
        if (stroke.size >= 2 and float(np.ptp(stroke)) >= margin and gap.size
                and float(np.min(np.abs(gap - start))) >= margin and float(np.min(np.abs(gap - end))) >= margin):
            out.append(other)
    return out


def _motion_articulations(records: Sequence[Sequence[FrameDetection]], span_frames: NDArray[np.int64],
                          camera: Camera, cfg: ArticulationConfig,
                          occluders: Sequence[NDArray[np.bool_] | None] | None,
                          timestamps_s: Sequence[float] | None, flow: PairSource,
                          first_id: int, axes_at: AxesAt | None = None, hands_at: HandsAt | None = None
                          ) -> list[tuple[Articulation, tuple[float, float, float, float]]]:
    """Articulations of the tracks of the moving regions ``records`` (``arti3d.articulate.motion_tracks``),
    ``source="motion"``, each with its part's box.

    Their tracks are not in :attr:`ArticulationOutput.tracks` (their records are not detections); their ids
    continue after the detector tracks' ids."""
    positions = {int(f): p for p, f in enumerate(span_frames)}
    out = []
    motion_tracks = [dataclasses.replace(t, track_id=first_id + k)
                     for k, t in enumerate(build_tracks(records, cfg.motion_tracker))]
    for track in motion_tracks:
        def near_hands(art: Articulation, track: Track = track) -> bool:
            box = _part_box(art, track, records, positions)
            return hands_at is None or not _far_from_hands(art, box, hands_at, positions, camera, cfg.motion_tracks)

        art = _explain(track, records, positions, span_frames, camera, cfg, occluders, timestamps_s, flow, "flow",
                       cfg.motion_tracks.min_moving_pairs, continue_lost=False, axes_at=axes_at,
                       hands_at=hands_at, plane_seen=False, judged_alone=near_hands)
        if art is not None:
            box = _part_box(art, track, records, positions)
            art = dataclasses.replace(art, source="motion",
                                      confidence=art.confidence * cfg.motion_tracks.confidence_factor,
                                      part_outline_px=_reference_outline(art, track, records, positions))
            out.append((art, box))
    return out


def _far_from_hands(art: Articulation, box: tuple[float, float, float, float] | None, hands_at: HandsAt,
                    positions: dict[int, int], camera: Camera, cfg: MotionTrackConfig) -> bool:
    """Whether a motion region's articulation moves far from every hand seen while it moves: hands were found at
    one or more of the first ``cfg.hand_frames`` frames of its moving window that ``hands_at`` looks at, and none
    came within ``cfg.hand_reach_frac`` of the image diagonal of its part's box. A part moves because a hand moves
    it; a region no hand comes near while hands are in view is a person's other body part the segmenter missed (a
    head at the image's corner), or a tool. Where no hand is found at all (a lone arm, a hand out of view), nothing
    is decided."""
    if art.moving_frames is None or box is None or cfg.hand_frames <= 0:
        return False
    reach = cfg.hand_reach_frac * math.hypot(camera.width, camera.height)
    x1, y1, x2, y2 = box
    looked = seen = 0
    for frame in range(art.moving_frames[0], art.moving_frames[1] + 1):
        if looked >= cfg.hand_frames:
            break
        if frame not in positions:
            continue
        hands = hands_at(positions[frame])
        if hands is None:
            continue
        looked += 1
        if len(hands) == 0:
            continue
        seen += 1
        du = np.maximum(np.maximum(x1 - hands[:, 0], hands[:, 0] - x2), 0.0)
        dv = np.maximum(np.maximum(y1 - hands[:, 1], hands[:, 1] - y2), 0.0)
        if float(np.min(np.hypot(du, dv))) <= reach:
            return False
    if seen:
        _LOG.debug("motion track %d (frames %s, box %s): no hand within %.0f px of it at %d frames with hands; "
                   "dropped", art.track_id, art.moving_frames, np.round(box).tolist(), reach, seen)
    return seen > 0


def _reference_mask(art: Articulation, track: Track, records: Sequence[Sequence[FrameDetection]],
                    frame_positions: dict[int, int]) -> NDArray[np.bool_] | None:
    """The mask of the track's detection (or record) at the articulation's reference frame, or None when the track
    has none there."""
    if art.reference_frame not in track.frames:
        return None
    j = track.detection_indices[track.frames.index(art.reference_frame)]
    mask = records[frame_positions[art.reference_frame]][j].mask
    return None if mask is None else mask.decode()


def _reference_outline(art: Articulation, track: Track, records: Sequence[Sequence[FrameDetection]],
                       frame_positions: dict[int, int]) -> tuple[tuple[float, float], ...] | None:
    """The outline polygon of a motion track's record at the articulation's reference frame (largest outer
    polygon, simplified to 1 px), or None when the track has no record there."""
    mask = _reference_mask(art, track, records, frame_positions)
    simple = None if mask is None else simplified_outline(mask, 1.0)
    return None if simple is None else tuple((float(u), float(v)) for u, v in simple)


def _same_part_other_type(art: Articulation, box: tuple[float, float, float, float] | None,
                          found: Sequence[Articulation], boxes: dict[int, tuple[float, float, float, float] | None],
                          overlap_min: float) -> list[Articulation]:
    """The detector tracks' articulations of the other type than a motion track's that move at the same time over
    the same part: their moving windows overlap and the motion region's box lies at least ``overlap_min`` inside
    the part's box (or either box is unknown)."""
    out = []
    for other in found:
        if other.kind == art.kind or not _windows_overlap(art.moving_frames, other.moving_frames):
            continue
        ob = boxes.get(other.track_id)
        if box is not None and ob is not None and (share := inside_share(box, ob)) < overlap_min:
            _LOG.debug("motion track %d (box %s) lies %.2f inside track %d's box %s", art.track_id,
                       np.round(box).tolist(), share, other.track_id, np.round(ob).tolist())
            continue
        out.append(other)
    return out


def _judged(art: Articulation, box: tuple[float, float, float, float] | None, found: Sequence[Articulation],
            boxes: dict[int, tuple[float, float, float, float] | None], overlap_min: float,
            iou_min: float = 0.0) -> tuple[list[Articulation], list[Articulation]]:
    """(contradicted, outweighed): the detector tracks' articulations of the same part moving at the same time in
    the other type than a motion track's (:func:`_same_part_other_type`), split by whether each explains its own
    masks over its moving window (:func:`window_iou` at least ``iou_min``).

    A region of moving pixels leaves out a door's still hinge side, so it can look like a translation: the
    detector's track holds the whole part and decides, so a motion articulation that *contradicts* one is dropped
    (``articulate_video``) -- but only where the detector's articulation is a fit of that part. One whose modelled
    masks miss the detected ones (a drawer's front fitted as a turning panel) is no witness against the pixels'
    motion; it is *outweighed* and replaced by the region's: one part moves one way at a time (the mirrored
    a3d_teaser_microwave: the shut door's track, continued back by its flow, is a slide at IoU 0.46 while the
    door's moving region turns about its hinge). ``iou_min`` 0: every one contradicts, none is outweighed.
    Comparing the two confidences instead was tried (session 15): it let a steadily opening door's moving region, a
    confident slide, replace the door's rotation (itaco_cabinet_door2)."""
    contradicted, outweighed = [], []
    for other in _same_part_other_type(art, box, found, boxes, overlap_min):
        if (explained := window_iou(other)) < iou_min:
            _LOG.debug("motion track %d: track %d's %s explains its masks at IoU %.2f < %.2f over its moving window; "
                       "no contradiction", art.track_id, other.track_id, other.kind, explained, iou_min)
            outweighed.append(other)
        else:
            contradicted.append(other)
    return contradicted, outweighed


def window_iou(art: Articulation) -> float:
    """The mean IoU of an articulation's modelled masks with the observed ones over its moving window (its
    frames with a detection; every frame when it has no window, or none inside it): how well the fitted motion
    explains the part it was fitted to."""
    lo, hi = art.moving_frames if art.moving_frames is not None else (art.frames[0], art.frames[-1])
    inside = [iou for f, iou, filled in zip(art.frames, art.iou, art.interpolated, strict=True)
              if lo <= f <= hi and not filled]
    values = inside or list(art.iou)
    return float(np.mean(values)) if values else 0.0


@dataclass(frozen=True, slots=True)
class FragmentRule:
    """When an articulation is a successive fragment of a more confident one (``ArticulationConfig.fragment_*``);
    ``frame_times_s`` maps frame indices to seconds (None: frames counted at 30 per second)."""

    gap_s: float
    axis_deg: float | None
    inside_min: float
    frame_times_s: dict[int, float] | None = None

    def seconds(self, first: int, last: int) -> float:
        if self.frame_times_s is not None and first in self.frame_times_s and last in self.frame_times_s:
            return self.frame_times_s[last] - self.frame_times_s[first]
        return (last - first) / 30.0

    def follows(self, art: Articulation, lead: Articulation) -> bool:
        """Whether ``art`` is a successive fragment of ``lead`` (see ``ArticulationConfig.fragment_gap_s``)."""
        a, b = art.moving_frames, lead.moving_frames
        if a is None or b is None or _windows_overlap(a, b):
            return False
        earlier, later = (art, lead) if a[1] < b[0] else (lead, art)
        assert earlier.moving_frames is not None and later.moving_frames is not None
        end, start = earlier.moving_frames[1], later.moving_frames[0]
        if self.seconds(end, start) > self.gap_s:
            return False
        if self.axis_deg is not None and art.kind == lead.kind:  # a hinge and a slide are not comparable
            cos = abs(float(np.dot(art.axis.d, lead.axis.d)))
            if np.degrees(np.arccos(min(1.0, cos))) > self.axis_deg:
                return False
        box_end, box_start = _box_at(earlier, end), _box_at(later, start)
        if box_end is None or box_start is None:
            return False
        return _nested_share(box_end, box_start) >= self.inside_min


def _nested_share(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    """The share of the smaller of two boxes that lies inside the larger."""
    area_a, area_b = box_area([a, b])
    return inside_share(a, b) if area_a <= area_b else inside_share(b, a)


def _box_at(art: Articulation, frame: int) -> tuple[float, float, float, float] | None:
    """The articulation's projected part box at ``frame`` (``part_boxes_px``), None where it has none."""
    if art.part_boxes_px is None or frame not in art.frames:
        return None
    box = art.part_boxes_px[art.frames.index(frame)]
    return None if box is None else (float(box[0]), float(box[1]), float(box[2]), float(box[3]))


def one_per_part(articulations: Sequence[Articulation],
                 boxes: dict[int, tuple[float, float, float, float] | None], iou_min: float,
                 fragments: FragmentRule | None = None, inside_min: float | None = None) -> list[Articulation]:
    """The articulations with the duplicates of a moving part removed: two are duplicates when their moving windows
    overlap and their parts' boxes (``boxes[track_id]``: the median box of the track's records in the moving window)
    overlap with an IoU above ``iou_min``, or, both being detector tracks, the smaller lies at least ``inside_min``
    inside the larger (None: not tested; a motion region's box is the moving share of its part, smaller than the part's
    by nature, and the IoU decides for it). Taken from the most confident down, each articulation joins the first group
    whose most confident member it duplicates, or starts a group; a group's type is its most confident member's. Of a
    rotation group's rotations the one whose confidence plus hinge stillness (``fit.hinge_stillness``, when known) is
    highest is reported, with the group's best confidence: the tracker's fragments of one door share its evidence, and
    the fragment that saw the hinge best describes it, unless its own flow barely explains it (rbo_microwave01 mirrored:
    a fragment at 0.10 with stillness 0.92 took over the door's 0.23 and its window; as in ``flow_track``, where a
    candidate's score and its stillness are added). Other groups report their most confident member. With ``fragments``,
    once the groups are formed, a group whose report is a successive fragment of a more confident group's report
    (:meth:`FragmentRule.follows`) joins that one's chain (the report, not the lead: rbo_laptop01's last stroke is
    tracked twice, and only the stiller track's hinge lies along the lid's), and of a chain only the group whose report
    moves longest is reported (as above), with the chain's best confidence in its type: the tracker followed one part
    with two tracks in turn, and the longer one saw more of its motion (a part has one joint, so a fragment of the
    other type is dropped too: the last press closing a laptop lid looks like a slide). A reported detector
    articulation whose group holds a moving region of its type whose window reaches beyond its own is continued over
    it (:func:`stitched`): the region saw the part move where the track did not (the mirrored rbo_cabinet01: the
    drawer's track moves over 106-142, its region over 110-190, the annotation 110-196). The order of
    ``articulations`` is kept."""
    groups: list[list[Articulation]] = []
    for art in sorted(articulations, key=lambda a: -a.confidence):
        box = boxes[art.track_id]
        home = None
        for group in groups:
            ob = boxes[group[0].track_id]
            if (_windows_overlap(art.moving_frames, group[0].moving_frames) and box is not None and ob is not None
                    and (float(box_iou([box], [ob])[0, 0]) > iou_min
                         or (inside_min is not None and art.source == group[0].source == "detector"
                             and _nested_share(box, ob) >= inside_min))):
                home = group
                break
        if home is None:
            groups.append([art])
        else:
            home.append(art)
    reps = [_representative(group) for group in groups]
    # the groups' chains of successive fragments, judged on what each group reports (its lead's hinge may not be
    # the one it reports: rbo_laptop01's last stroke is a fragment of the lid's first track through its stiller
    # member only)
    continues: dict[int, int] = {}  # group of a successive fragment -> the group whose report it continues
    if fragments is not None:
        for h in range(len(groups)):
            for g in range(h):
                if g not in continues and fragments.follows(reps[h], reps[g]):
                    continues[h] = g
                    break
    kept = []
    for g in range(len(groups)):
        if g in continues:
            continue
        # of a part's successive fragments the one moving longest describes its motion best
        chain = [g] + [f for f, to in continues.items() if to == g]
        best = max(chain, key=lambda k: _window_length(reps[k].moving_frames))
        for k in chain:
            if k != best:
                _LOG.debug("track %d (frames %s) is a successive fragment of track %d (frames %s); dropped",
                           reps[k].track_id, reps[k].moving_frames, reps[best].track_id, reps[best].moving_frames)
        lead, pick = groups[best][0], reps[best]
        # the chain's best confidence in the reported type (a fragment of the other type lost on its length)
        confidence = max(groups[k][0].confidence for k in chain if groups[k][0].kind == lead.kind)
        if pick.source == "detector":  # the detector's fragments of one part: one motion, followed across them
            for k in chain:
                if k != best and reps[k].source == "detector" and reps[k].kind == pick.kind:
                    pick = stitched(pick, reps[k])
            # the part's moving region, of the same type, moving on where the detector's track stops seeing it
            for other in groups[best][1:]:
                if (other.source == "motion" and other.kind == pick.kind and other.moving_frames is not None
                        and pick.moving_frames is not None
                        and (other.moving_frames[1] > pick.moving_frames[1]
                             or other.moving_frames[0] < pick.moving_frames[0])):
                    _LOG.debug("track %d: its window %s joined by its motion region's (track %d) %s",
                               pick.track_id, pick.moving_frames, other.track_id, other.moving_frames)
                    pick = stitched(pick, other)
        kept.append(pick if pick is lead and confidence == lead.confidence
                    else dataclasses.replace(pick, confidence=confidence))
    order = {a.track_id: i for i, a in enumerate(articulations)}
    return sorted(kept, key=lambda a: order[a.track_id])


def _representative(group: Sequence[Articulation]) -> Articulation:
    """What a group of duplicates reports on its own: its most confident member, or, for a rotation, the rotation
    whose confidence plus hinge stillness is highest (see :func:`one_per_part`)."""
    lead = group[0]
    same = [a for a in group if a.kind == lead.kind]
    if lead.kind == "rotation" and any(a.fit.hinge_stillness is not None for a in same):
        return max(same, key=lambda a: a.confidence + (-1.0 if a.fit.hinge_stillness is None
                                                       else a.fit.hinge_stillness))
    return lead


def stitched(base: Articulation, other: Articulation) -> Articulation:
    """``base`` continued over the frames of ``other``, a successive fragment of the same part
    (:meth:`FragmentRule.follows`): its axis, plane and fit, its own values on its own frames, and beyond them
    ``other``'s value changes (sign-matched to ``base``'s axis direction) from where ``base``'s frames end (begin);
    frames between the two spans hold ``base``'s last (first) value and are ``interpolated``. The moving window
    spans both windows; the re-projected axis is ``base``'s; the part boxes are each fragment's own."""
    sign = 1.0 if float(np.dot(base.axis.d, other.axis.d)) >= 0.0 else -1.0
    mine = base.angle_deg if base.kind == "rotation" else base.displacement_m
    theirs = other.angle_deg if other.kind == "rotation" else other.displacement_m
    assert mine is not None and theirs is not None
    step = min((b - a for a, b in zip(base.frames, base.frames[1:], strict=False)), default=1)
    lo, hi = min(base.frames[0], other.frames[0]), max(base.frames[-1], other.frames[-1])
    frames = tuple(range(lo, hi + 1, step))
    if not set(base.frames) | set(other.frames) <= set(frames):  # not on one grid of analysed frames
        frames = tuple(sorted(set(base.frames) | set(other.frames)))
    at_base = {f: i for i, f in enumerate(base.frames)}
    at_other = {f: i for i, f in enumerate(other.frames)}
    first, last = base.frames[0], base.frames[-1]
    after = [f for f in other.frames if f >= last]
    before = [f for f in other.frames if f <= first]
    line = next((a for a in base.axis_lines_px if a is not None), None)
    values, interpolated, inliers, iou, boxes = [], [], [], [], []
    for f in frames:
        if f in at_base:
            i = at_base[f]
            values.append(mine[i])
            interpolated.append(base.interpolated[i])
            inliers.append(base.inliers[i])
            iou.append(base.iou[i])
            boxes.append(None if base.part_boxes_px is None else base.part_boxes_px[i])
            continue
        if f in at_other and not first <= f <= last:  # then ``after`` (f > last) or ``before`` (f < first) holds f
            j = at_other[f]
            frame0, value0 = (after[0], mine[-1]) if f > last else (before[-1], mine[0])
            values.append(value0 + sign * (theirs[j] - theirs[at_other[frame0]]))
            interpolated.append(other.interpolated[j])
            inliers.append(other.inliers[j])
            iou.append(other.iou[j])
            boxes.append(None if other.part_boxes_px is None else other.part_boxes_px[j])
        else:  # between the two spans: neither fragment saw the part
            values.append(mine[-1] if f > last else mine[0])
            interpolated.append(True)
            inliers.append(False)
            iou.append(0.0)
            boxes.append(None)
    wa, wb = base.moving_frames, other.moving_frames
    window = wa if wb is None else wb if wa is None else (min(wa[0], wb[0]), max(wa[1], wb[1]))
    lines = tuple(base.axis_lines_px[at_base[f]] if f in at_base else line for f in frames)
    angles = tuple(values) if base.kind == "rotation" else None
    shifts = None if base.kind == "rotation" else tuple(values)
    return dataclasses.replace(base, frames=frames, interpolated=tuple(interpolated), inliers=tuple(inliers),
                               iou=tuple(iou), axis_lines_px=lines, moving_frames=window, part_boxes_px=tuple(boxes),
                               angle_deg=angles, displacement_m=shifts)


def _window_length(window: tuple[int, int] | None) -> int:
    return 0 if window is None else window[1] - window[0] + 1


def _windows_overlap(a: tuple[int, int] | None, b: tuple[int, int] | None) -> bool:
    if a is None or b is None:
        return True
    return a[0] <= b[1] and b[0] <= a[1]


def _part_box(art: Articulation, track: Track, detections: Sequence[Sequence[FrameDetection]],
              frame_positions: dict[int, int]) -> tuple[float, float, float, float]:
    """The median box of the track's records inside the articulation's moving window (all of them if none)."""
    lo, hi = art.moving_frames if art.moving_frames is not None else (track.frames[0], track.frames[-1])
    boxes = [detections[frame_positions[f]][j].box_xyxy_px for f, j in zip(track.frames, track.detection_indices,
                                                                          strict=True) if lo <= f <= hi]
    if not boxes:
        boxes = [detections[frame_positions[f]][j].box_xyxy_px
                 for f, j in zip(track.frames, track.detection_indices, strict=True)]
    m = np.median(np.asarray(boxes, dtype=np.float64), axis=0)
    return (float(m[0]), float(m[1]), float(m[2]), float(m[3]))


def articulate_video(detections: Sequence[Sequence[FrameDetection]], camera: Camera,
                     config: ArticulationConfig | None = None, *,
                     occluders: Sequence[NDArray[np.bool_] | None] | None = None,
                     timestamps_s: Sequence[float] | None = None,
                     flow: PairSource | None = None, axes_at: AxesAt | None = None,
                     hands_at: HandsAt | None = None,
                     candidates_for: CandidatesFor | None = None) -> ArticulationOutput:
    """Track the detections and explain each track by one 3D plane, axis and per-frame value.

    Args:
        detections: one sequence per analysed frame (positions, not frame indices), masks at the camera's
            image size.
        camera: intrinsics of the frames.
        config: settings; defaults to ``ArticulationConfig()``.
        occluders: optional per-frame bool (H, W) masks (or None) whose pixels are ignored in the IoU.
        timestamps_s: optional per-frame times in seconds (slopes are then per second, else per frame).
        flow: the optical flow between the analysed frames (``arti3d.flow.VideoFlow``), used when
            ``config.method`` is ``"flow"``; without it tracks are explained by their masks.
        axes_at: the room's axes (camera frame: its up direction and horizontal axes) at an analysed frame, or None
            where unknown (``arti3d.upright.SceneAxes``); the flow fit snaps axes to them
            (``FlowTrackConfig.upright_snap_deg``).
        hands_at: the (N, 2) hand centres in the camera's pixels at an analysed frame, or None where no one
            looked (``arti3d.occluders.HandsOnFrames``); the flow fit reports hinges far from the hands that move
            a part (``FlowTrackConfig.hand_lever_min``).
        candidates_for: with the flow method, called once with the moving regions of every analysed frame
            (``motion_tracks.motion_detections``) for more detections per analysed frame (the pipeline's: the
            detector's on the frames mirrored, where a region lies outside every detection,
            ``RunConfig.flip_rescue``); those that hold a region (``motion_tracks.motion_confirmed``) are tracked
            with ``detections`` and returned among them, after each frame's own.

    Returns:
        Tracks of detections, accepted articulations (detector tracks in track order, then motion tracks; their
        tracks are not in ``tracks``) and the re-scored detections (with the confirmed ones).

    Raises:
        InputError: occluders/timestamps of the wrong length or shape, masks of the wrong size,
            frame indices that do not increase.
    """
    cfg = config or ArticulationConfig()
    _check_inputs(detections, camera, occluders, timestamps_s)
    known = detection_frame_indices(detections)
    span_frames = position_frame_indices(known)
    frame_positions = {int(f): p for p, f in enumerate(known) if f is not None}
    use_flow = cfg.method == "flow" and flow is not None
    records: list[list[FrameDetection]] = [[] for _ in detections]
    if use_flow and flow is not None and cfg.motion_tracks.enabled:
        records = motion_detections(flow, len(detections), camera.width, camera.height, detections, occluders,
                                    [int(f) for f in span_frames], cfg.motion_tracks)
        if candidates_for is not None:
            offered = candidates_for(records)
            if len(offered) != len(detections):
                raise InputError(f"candidates_for gave {len(offered)} frames for {len(detections)} analysed frames")
            confirmed = motion_confirmed(offered, detections, records, cfg.motion_tracks)
            if any(confirmed):
                _LOG.debug("motion confirms %d of %d candidate detections on %d frames", sum(map(len, confirmed)),
                           sum(map(len, offered)), sum(1 for c in confirmed if c))
                detections = [list(frame) + extra for frame, extra in zip(detections, confirmed, strict=True)]
                # a frame without a detection of its own has its index now, where it was interpolated before
                known = detection_frame_indices(detections)
                now = position_frame_indices(known)
                frame_positions = {int(f): p for p, f in enumerate(known) if f is not None}
                if not np.array_equal(now, span_frames):
                    span_frames = now
                    records = [[dataclasses.replace(r, frame_index=int(span_frames[p])) for r in frame]
                               for p, frame in enumerate(records)]
    tracks = build_tracks(detections, cfg.tracker)
    method: ArticulationMethod = "flow" if use_flow else "masks"
    articulations: list[Articulation] = []
    for track in tracks:
        art = _explain(track, detections, frame_positions, span_frames, camera, cfg, occluders, timestamps_s,
                       flow if use_flow else None, method, axes_at=axes_at, hands_at=hands_at)
        if art is not None:
            articulations.append(art)
    if use_flow and flow is not None and cfg.hide_stronger_parts and len(articulations) > 1:
        articulations = _apart_from_stronger(articulations, tracks, detections, frame_positions, span_frames,
                                             camera, cfg, occluders, timestamps_s, flow, axes_at, hands_at)
    if use_flow and flow is not None and cfg.motion_tracks.enabled:
        by_id = {t.track_id: t for t in tracks}
        boxes: dict[int, tuple[float, float, float, float] | None] = {
            a.track_id: _part_box(a, by_id[a.track_id], detections, frame_positions) for a in articulations}
        first_id = max((t.track_id for t in tracks), default=-1) + 1
        found = list(articulations)
        for art, box in _motion_articulations(records, span_frames, camera, cfg, occluders, timestamps_s, flow,
                                              first_id, axes_at, hands_at):
            against, weak = _judged(art, box, found, boxes, cfg.motion_tracks.contradiction_overlap,
                                    cfg.motion_tracks.contradiction_iou_min)
            if against:
                _LOG.debug("motion track %d: %s (%.3f) contradicts track %s's articulation; dropped", art.track_id,
                           art.kind, art.confidence, ", ".join(f"{a.track_id} ({a.kind} {a.confidence:.3f})"
                                                               for a in against))
                continue
            if weak:
                _LOG.debug("motion track %d: its %s (%.3f) replaces track %s's articulation", art.track_id, art.kind,
                           art.confidence, ", ".join(f"{a.track_id} ({a.kind} {a.confidence:.3f})" for a in weak))
                gone = {a.track_id for a in weak}
                articulations = [a for a in articulations if a.track_id not in gone]
                found = [a for a in found if a.track_id not in gone]
            articulations.append(art)
            boxes[art.track_id] = box
        times = None if timestamps_s is None else {int(f): float(timestamps_s[p]) for p, f in enumerate(span_frames)}
        rule = FragmentRule(cfg.fragment_gap_s, cfg.fragment_axis_deg, cfg.fragment_inside_min, times)
        articulations = one_per_part(articulations, boxes, cfg.duplicate_iou_min, rule, cfg.duplicate_inside_min)
    rescored = _rescore(detections, tracks, articulations, frame_positions, cfg)
    return ArticulationOutput(tracks=tuple(tracks), articulations=tuple(articulations), detections=rescored,
                              tracked=tuple(tuple(frame) for frame in detections))


def optimize(detections: Sequence[Sequence[FrameDetection]], camera: Camera,
             config: ArticulationConfig | None = None, *,
             occluders: Sequence[NDArray[np.bool_] | None] | None = None,
             timestamps_s: Sequence[float] | None = None) -> list[Articulation]:
    """Deprecated (removed in the next release): ``articulate_video(...).articulations`` as a list."""
    warnings.warn("arti3d.articulate.optimize is deprecated; use articulate_video(...).articulations",
                  DeprecationWarning, stacklevel=2)
    return list(articulate_video(detections, camera, config, occluders=occluders,
                                 timestamps_s=timestamps_s).articulations)
