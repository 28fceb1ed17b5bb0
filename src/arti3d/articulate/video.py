"""Temporal optimisation of a video's detections (paper 4.2, spec 5). Frame: camera, metres; pixels.

``articulate_video`` = tracking (``arti3d.track``) + one 3D explanation per track (solve.py) +
re-scoring: detections of tracks without an accepted explanation, and detections in no track, keep
their data but have their score multiplied by ``unexplained_score_factor`` (spec 5.2, exactly once).
Detections of explained tracks optionally get the 2D axis re-projected from the 3D axis.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.articulation import build_articulation
from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.flow_fit import PairSource
from arti3d.articulate.flow_track import solve_track_by_flow
from arti3d.articulate.observations import observe_track, position_frame_indices
from arti3d.articulate.solve import solve_track
from arti3d.errors import InputError
from arti3d.geometry.axis2d import encode_translation_axis, line_params_from_points
from arti3d.geometry.camera import Camera
from arti3d.results import Articulation, FrameDetection, Track
from arti3d.track import build_tracks, detection_frame_indices

__all__ = ["ArticulationOutput", "articulate_video", "optimize"]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True)
class ArticulationOutput:
    """Result of :func:`articulate_video`.

    Attributes:
        tracks: every track built from the detections.
        articulations: the accepted explanations (one per explained track, by track id).
        detections: the input detections re-scored (and, for explained tracks, with re-projected axes).
    """

    tracks: tuple[Track, ...]
    articulations: tuple[Articulation, ...]
    detections: tuple[tuple[FrameDetection, ...], ...]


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


def articulate_video(detections: Sequence[Sequence[FrameDetection]], camera: Camera,
                     config: ArticulationConfig | None = None, *,
                     occluders: Sequence[NDArray[np.bool_] | None] | None = None,
                     timestamps_s: Sequence[float] | None = None,
                     flow: PairSource | None = None) -> ArticulationOutput:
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

    Returns:
        Tracks, accepted articulations (in track order) and the re-scored detections.

    Raises:
        InputError: occluders/timestamps of the wrong length or shape, masks of the wrong size,
            frame indices that do not increase.
    """
    cfg = config or ArticulationConfig()
    _check_inputs(detections, camera, occluders, timestamps_s)
    known = detection_frame_indices(detections)
    span_frames = position_frame_indices(known)
    frame_positions = {int(f): p for p, f in enumerate(known) if f is not None}
    tracks = build_tracks(detections, cfg.tracker)
    articulations: list[Articulation] = []
    for track in tracks:
        obs = observe_track(track, detections, frame_positions, span_frames, camera, cfg, occluders, timestamps_s)
        if obs is None:
            continue
        if cfg.method == "flow" and flow is not None:
            fit = solve_track_by_flow(obs, flow, camera, occluders, cfg.flow)
            sol = fit.solution
            if sol is None:
                _LOG.debug("track %d: no articulation (%s)", track.track_id, fit.reason)
                continue
        else:
            sol = solve_track(obs, camera, cfg)
        if sol is None:
            continue
        articulations.append(build_articulation(
            obs, sol, camera, cfg, method="flow" if cfg.method == "flow" and flow is not None else "masks"))
        _LOG.debug("track %d explained as %s (score %.3f)", track.track_id, track.kind, sol.summary.score)
    rescored = _rescore(detections, tracks, articulations, frame_positions, cfg)
    return ArticulationOutput(tracks=tuple(tracks), articulations=tuple(articulations), detections=rescored)


def optimize(detections: Sequence[Sequence[FrameDetection]], camera: Camera,
             config: ArticulationConfig | None = None, *,
             occluders: Sequence[NDArray[np.bool_] | None] | None = None,
             timestamps_s: Sequence[float] | None = None) -> list[Articulation]:
    """Deprecated (removed in the next release): ``articulate_video(...).articulations`` as a list."""
    warnings.warn("arti3d.articulate.optimize is deprecated; use articulate_video(...).articulations",
                  DeprecationWarning, stacklevel=2)
    return list(articulate_video(detections, camera, config, occluders=occluders,
                                 timestamps_s=timestamps_s).articulations)
