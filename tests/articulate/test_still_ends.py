"""``articulate.still_ends``: a moving window's ends moved in where one direct flow pair sees the part at rest
(rendered door clips of ``test_flow_video``, their real DIS flow)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from arti3d.articulate import ArticulationConfig, articulate_video
from arti3d.articulate.flow_fit import FlowTrackConfig
from arti3d.articulate.observations import observe_track
from arti3d.articulate.still_ends import direct_displacement_px, still_ends
from arti3d.geometry.camera import Camera
from arti3d.track import build_tracks
from tests.articulate.test_flow_video import H, W, _clip, _video_flow

FPS = 30.0
TURN, REST = 30, 45  # frames: the door turns by 40 deg over 1 s, then rests for 1.5 s
TIMES = [k / FPS for k in range(TURN + REST)]
ANGLES = np.concatenate([np.linspace(0.0, 40.0, TURN), np.full(REST, 40.0)])
STEP = 3  # the flow's pairs are 0.1 s apart


@pytest.fixture(scope="module")
def camera() -> Camera:
    return Camera.default(W, H)


class _BiasedPair:
    """A pair whose flow over the door's box is off by a turn-like field (``gain`` px per px from its hinge side,
    along u): a bias that every short pair shares and no direct look sees."""

    def __init__(self, pair, box, gain: float) -> None:
        self._pair, self._box, self._gain = pair, box, gain

    def _bias(self, points_px: np.ndarray) -> np.ndarray:
        x1, y1, x2, y2 = self._box
        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
        inside = (pts[:, 0] >= x1) & (pts[:, 0] <= x2) & (pts[:, 1] >= y1) & (pts[:, 1] <= y2)
        out = np.zeros_like(pts)
        out[inside, 0] = -self._gain * (pts[inside, 0] - x1)  # towards the hinge, as the turn moved it
        return out

    def displacement_px(self, points_px: np.ndarray) -> np.ndarray:
        return self._pair.displacement_px(points_px) + self._bias(points_px)

    def residual_px(self, points_px: np.ndarray) -> np.ndarray:
        return self._pair.residual_px(points_px) + self._bias(points_px)

    def texture_at(self, points_px: np.ndarray) -> np.ndarray:
        return self._pair.texture_at(points_px)

    def residual_magnitude(self) -> np.ndarray:
        return self._pair.residual_magnitude()


class _Biased:
    """The clip's flow with the rest's short pairs biased (:class:`_BiasedPair`, ``gain``, or ``gain(position)``);
    any other pair as it is."""

    def __init__(self, flow, detections, gain: float | Callable[[int], float]) -> None:
        self._flow, self._detections = flow, detections
        self._gain = gain if callable(gain) else (lambda i: gain)

    def partner(self, i: int) -> int | None:
        return self._flow.partner(i)

    def pair(self, i: int, j: int):
        pair = self._flow.pair(i, j)
        if i >= TURN and j == self._flow.partner(i):
            return _BiasedPair(pair, self._detections[i][0].box_xyxy_px, self._gain(i))
        return pair

    def grey(self, i: int):
        return self._flow.grey(i)

    def steady(self, i: int, j: int) -> bool:
        return bool(self._flow.steady(i, j))


def _window(camera: Camera, cfg: ArticulationConfig, gain: float | Callable[[int], float],
            angles_deg: np.ndarray = ANGLES) -> tuple[int, int]:
    times = [k / FPS for k in range(len(angles_deg))]
    frames, detections = _clip(camera, 0.0, angles_deg=angles_deg)
    flow = _Biased(_video_flow(frames, detections, times), detections, gain)
    # the stroke check is off: its one direct pair over the whole stroke loses this fine texture (1 px of 16) and,
    # the chain gone astray through the bias, would drop the door (test_stroke_check covers it)
    off = dataclasses.replace(cfg, motion_tracks=dataclasses.replace(cfg.motion_tracks, enabled=False),
                              flow=dataclasses.replace(cfg.flow, min_stroke_frac=0.0))
    (art,) = articulate_video(detections, camera, off, timestamps_s=times, flow=flow).articulations
    assert art.kind == "rotation" and art.moving_frames is not None
    return art.moving_frames


def test_a_part_whose_short_pairs_drift_after_its_stroke_ends_its_window_where_it_came_to_rest(
        camera: Camera) -> None:
    # each of the rest's short pairs moves the door's free edge (26 px wide by then) by 2.3 px towards its hinge, as
    # the turn did (parallax of a part at another depth than its room under a moving camera, a glossy panel's
    # reflections): its fitted angle keeps growing while no two frames see it apart
    cfg = ArticulationConfig()
    without = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, still_end_frac=0.0))
    assert _window(camera, without, 0.09)[1] >= TURN + FPS  # a second of drift in the window (measured: to 60)
    start, end = _window(camera, cfg, 0.09)
    assert start <= 3
    assert TURN - 3 <= end <= TURN + STEP  # where the turn ends, to a look
    # a rest shorter than still_end_min_s is not cut
    longer = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, still_end_min_s=2.0))
    assert _window(camera, longer, 0.09)[1] >= TURN + FPS


def test_a_part_whose_fitted_value_drifts_back_and_on_after_its_stroke_ends_its_window_with_the_stroke(
        camera: Camera) -> None:
    # the rest's short pairs move the door's free edge back towards open for half a second, then on towards its
    # hinge for a second: its fitted angle turns back and on while no two frames see it apart (a3d_teaser_microwave's
    # shut door under a hand-held camera). The window's ends do not move in over this rest (still_end_min_s 10 s):
    # what ends the window is that a direct look over each later stroke of the values sees nothing
    def gain(i: int) -> float:
        return -0.09 if i < TURN + 15 else 0.09

    cfg = ArticulationConfig()
    looks_off = dataclasses.replace(cfg, flow=dataclasses.replace(cfg.flow, still_end_min_s=10.0))
    strokes_off = dataclasses.replace(looks_off, flow=dataclasses.replace(looks_off.flow, stroke_reversal_frac=0.0))
    assert _window(camera, strokes_off, gain)[1] >= TURN + FPS  # the drift in the window
    start, end = _window(camera, looks_off, gain)
    assert start <= 3
    assert TURN - 3 <= end <= TURN + STEP
    # opened, held half a second and shut: the look over the shutting stroke sees it, and the window spans both
    there_and_back = np.concatenate([ANGLES[:TURN], np.full(15, 40.0), ANGLES[TURN - 1::-1], np.zeros(15)])
    start, end = _window(camera, looks_off, 0.0, there_and_back)
    assert start <= 3 and 2 * TURN + 15 - 4 <= end <= 2 * TURN + 15 + STEP


def test_still_ends_steps_in_from_a_rest_and_not_into_a_stroke(camera: Camera) -> None:
    frames, detections = _clip(camera, 0.0, angles_deg=ANGLES)  # turns, then rests without shaking
    flow = _video_flow(frames, detections, TIMES)
    cfg = ArticulationConfig()
    (track,) = build_tracks(detections, cfg.tracker)
    span = np.arange(len(TIMES))
    obs = observe_track(track, detections, {k: k for k in range(len(TIMES))}, span, camera, cfg, None, TIMES)
    assert obs is not None
    threshold_px = ArticulationConfig().flow.still_end_frac * W
    start, end = still_ends(obs, (0, len(TIMES) - 1), flow, camera, None, STEP, 30, threshold_px, 400)
    assert start == 0  # the door turns from the first frame on: the first look already sees it move
    assert TURN - 3 <= end <= TURN + STEP
    seen = direct_displacement_px(obs, flow, camera, None, len(TIMES) - 1, end - STEP, 400)
    assert seen is not None and seen[0] >= threshold_px  # the look that stopped it saw the door turn
    rest = direct_displacement_px(obs, flow, camera, None, len(TIMES) - 1, end, 400)
    assert rest is not None and rest[0] < threshold_px
    # a rest shorter than min_rest positions is not cut
    assert still_ends(obs, (0, len(TIMES) - 1), flow, camera, None, STEP, REST + 10, threshold_px, 400) == (
        0, len(TIMES) - 1)


def test_no_look_is_taken_across_an_exposure_jump(camera: Camera) -> None:
    # the door turns, then rests while the camera's exposure doubles for the last 10 frames: a look from the last
    # frame back across the jump would be tens of pixels of nothing, so none is taken, and an end that cannot be
    # seen at rest stays where it is
    frames, detections = _clip(camera, 0.0, angles_deg=ANGLES)
    last = len(TIMES) - 1
    bright = [f if k <= last - 10 else np.clip(f.astype(np.int32) * 2, 0, 255).astype(np.uint8)
              for k, f in enumerate(frames)]
    flow = _video_flow(bright, detections, TIMES)
    assert not flow.steady(last, last - 12) and flow.steady(last, last - 9)
    cfg = ArticulationConfig()
    (track,) = build_tracks(detections, cfg.tracker)
    obs = observe_track(track, detections, {k: k for k in range(len(TIMES))}, np.arange(len(TIMES)), camera, cfg,
                        None, TIMES)
    assert obs is not None
    assert direct_displacement_px(obs, flow, camera, None, last, last - 12, 400) is None
    within = direct_displacement_px(obs, flow, camera, None, last, last - 9, 400)
    assert within is not None and within[0] < 1.0  # the door rests: within the bright frames it is seen so
    threshold_px = cfg.flow.still_end_frac * W
    assert still_ends(obs, (0, last), flow, camera, None, STEP, 30, threshold_px, 400)[1] == last
    steady = _video_flow(frames, detections, TIMES)  # the same rest in one exposure is cut
    assert still_ends(obs, (0, last), steady, camera, None, STEP, 30, threshold_px, 400)[1] <= TURN + STEP


def test_flow_track_config_refuses_bad_still_end_settings() -> None:
    assert FlowTrackConfig(still_end_frac=0.0).still_end_frac == 0.0
    for bad in ({"still_end_frac": -0.1}, {"still_end_frac": 1.0}, {"still_end_min_s": -1.0},
                {"still_end_min_s": float("nan")}):
        with pytest.raises(ValueError, match="still_end"):
            FlowTrackConfig(**bad)


def test_flow_track_config_refuses_bad_stroke_settings() -> None:
    assert FlowTrackConfig(stroke_reversal_frac=0.0).stroke_reversal_frac == 0.0
    for bad in ({"stroke_reversal_frac": -0.1}, {"stroke_reversal_frac": 1.0}, {"stroke_seen_share": -0.5},
                {"stroke_seen_share": 1.5}, {"stroke_seen_frac": 0.0}, {"stroke_seen_frac": 2.0}):
        with pytest.raises(ValueError, match="stroke_"):
            FlowTrackConfig(**bad)
