"""Temporal optimisation speed: span rasteriser vs a naive per-angle full-frame rasteriser.

Builds a 90-frame 640x480 rotation track (door opening 70 degrees) and a translation track (drawer
pulled 0.35 m) from known 3D motion, with the issue's corruptions (10 % mask noise, 20 % missing
frames, 10 degree normal noise, a person over 25 % of the part in half of the frames), and times:

* fast: ``arti3d.articulate.articulate_video`` end to end (tracking, mask decoding, hypotheses, search,
  assembly), milliseconds per track;
* the search alone (``solve_track``) with the library's span evaluator and with the naive evaluator
  below, which rasterises every candidate polygon on the full frame (``polygon_to_mask``) and counts
  the IoU against every full-frame mask, one candidate and one frame at a time. Both run the same
  algorithm, so their per-frame values and IoUs must be identical; the ratio is naive / fast.

With ``--accuracy-seeds N`` it also prints the errors of the door, lid and drawer tracks over N noise
seeds (the tests check seed 0): axis direction error and RMSE of the per-frame values.

Run: ``.venv/bin/python benchmarks/bench_temporal.py [--repeats N] [--accuracy-seeds N]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.articulate.scenes import Noise, Scene, angle_between_deg, door_scene, drawer_scene, lid_scene, render  # noqa: E402, I001

from arti3d.articulate import articulate_video  # noqa: E402
from arti3d.articulate.config import ArticulationConfig  # noqa: E402
from arti3d.articulate.observations import TrackObservations, observe_track, position_frame_indices  # noqa: E402
from arti3d.articulate.solve import solve_track  # noqa: E402
from arti3d.geometry.camera import Camera  # noqa: E402
from arti3d.geometry.masks import polygon_to_mask, rle_to_mask  # noqa: E402
from arti3d.track import build_tracks, detection_frame_indices  # noqa: E402

NOISY = Noise(mask_area_frac=0.1, missing_frac=0.2, normal_deg=10.0, occluded_frac=0.5, occluder_cover=0.25)


class NaiveFullFrameEvaluator:
    """The straightforward evaluator: one full-frame rasterisation per candidate, one IoU per frame."""

    def __init__(self, obs: TrackObservations, camera: Camera) -> None:
        self.num_frames = obs.masks.shape[0]
        self.height, self.width = camera.height, camera.width
        self.masks = [rle_to_mask(d.mask) for d in obs.detections]  # type: ignore[arg-type]
        # occluder pixels count only inside the track's crop, as in the library's evaluator
        crop = obs.crop
        self.valid = []
        for k in range(self.num_frames):
            valid = np.ones((self.height, self.width), dtype=bool)
            if obs.occluders is not None:
                valid[crop.row0:crop.row0 + crop.height, crop.col0:crop.col0 + crop.width] = ~obs.occluders[k]
            self.valid.append(valid)

    def _iou(self, polygon: NDArray[np.float64], k: int, rendered: NDArray[np.bool_] | None = None) -> float:
        p = polygon_to_mask(polygon, self.height, self.width) if rendered is None else rendered
        p = p & self.valid[k]
        m = self.masks[k] & self.valid[k]
        union = int((p | m).sum())
        return float(int((p & m).sum()) / union) if union else 0.0

    def shared(self, polygons_px: NDArray[np.float64], frames: NDArray[np.int64] | None = None
               ) -> NDArray[np.float64]:
        which = np.arange(self.num_frames) if frames is None else np.asarray(frames)
        out = np.zeros((which.size, polygons_px.shape[0]))
        for c, poly in enumerate(polygons_px):
            rendered = polygon_to_mask(poly, self.height, self.width)
            for i, k in enumerate(which):
                out[i, c] = self._iou(poly, int(k), rendered)
        return out

    def per_frame(self, polygons_px: NDArray[np.float64], frames: NDArray[np.int64] | None = None
                  ) -> NDArray[np.float64]:
        which = np.arange(self.num_frames) if frames is None else np.asarray(frames)
        out = np.zeros(polygons_px.shape[:2])
        for i, k in enumerate(which):
            for c, poly in enumerate(polygons_px[i]):
                out[i, c] = self._iou(poly, int(k))
        return out


def _observations(dets, occluders, camera: Camera, cfg: ArticulationConfig) -> TrackObservations:
    known = detection_frame_indices(dets)
    positions = {int(f): p for p, f in enumerate(known) if f is not None}
    (track,) = build_tracks(dets, cfg.tracker)
    obs = observe_track(track, dets, positions, position_frame_indices(known), camera, cfg, occluders, None)
    assert obs is not None
    return obs


def _best_ms(fn, repeats: int) -> tuple[float, float, object]:
    """(best wall ms, best process CPU ms, result) over ``repeats`` calls."""
    best, best_cpu, result = float("inf"), float("inf"), None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        result = fn()
        best = min(best, (time.perf_counter() - t0) * 1000.0)
        best_cpu = min(best_cpu, (time.process_time() - c0) * 1000.0)
    return best, best_cpu, result


def _bench_track(name: str, scene: Scene, camera: Camera, cfg: ArticulationConfig, repeats: int) -> None:
    dets, occluders = render(scene, camera, NOISY, seed=0)
    end_ms, end_cpu, out = _best_ms(lambda: articulate_video(dets, camera, cfg, occluders=occluders), repeats)
    assert len(out.articulations) == 1  # type: ignore[union-attr]
    obs = _observations(dets, occluders, camera, cfg)
    fast_ms, fast_cpu, fast = _best_ms(lambda: solve_track(obs, camera, cfg), repeats)
    naive_eval = NaiveFullFrameEvaluator(obs, camera)
    naive_ms, naive_cpu, naive = _best_ms(lambda: solve_track(obs, camera, cfg, evaluator=naive_eval), 1)
    same = (np.array_equal(fast.fit.values, naive.fit.values)  # type: ignore[union-attr]
            and np.array_equal(fast.fit.iou, naive.fit.iou))  # type: ignore[union-attr]
    print(f"{name:<22}{len(scene.values):>7}{end_ms:>14.1f}{end_cpu:>7.0f}{fast_ms:>10.1f}{fast_cpu:>7.0f}"
          f"{naive_ms:>10.0f}{naive_cpu:>8.0f}{naive_ms / fast_ms:>7.0f}{naive_cpu / fast_cpu:>10.0f}  {same}")


def _accuracy(camera: Camera, cfg: ArticulationConfig, seeds: int) -> None:
    print(f"\naccuracy over {seeds} seeds (axis error deg; RMSE deg or cm): min / median / max")
    for name, scene in (("door", door_scene()), ("lid", lid_scene()), ("drawer", drawer_scene())):
        for label, noise in (("clean", None), ("noisy", NOISY)):
            axis, rmse = [], []
            for seed in range(seeds):
                dets, occluders = render(scene, camera, noise, seed=seed)
                arts = articulate_video(dets, camera, cfg, occluders=occluders).articulations
                if not arts:
                    axis.append(np.inf)
                    rmse.append(np.inf)
                    continue
                art = arts[0]
                frames = np.asarray(art.frames)
                truth = scene.values[frames] - scene.values[frames[0]]
                scale = 1.0 if scene.kind == "rotation" else 100.0
                truth = np.degrees(truth) if scene.kind == "rotation" else truth
                rmse.append(scale * float(np.sqrt(np.mean((np.asarray(art.values_deg_or_m) - truth) ** 2))))
                axis.append(angle_between_deg(np.asarray(art.axis.direction), scene.axis_direction))
            print(f"  {name:<7}{label:<7} axis {min(axis):5.2f} / {np.median(axis):5.2f} / {max(axis):5.2f}"
                  f"   rmse {min(rmse):5.2f} / {np.median(rmse):5.2f} / {max(rmse):5.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats of the fast path (best is kept)")
    parser.add_argument("--accuracy-seeds", type=int, default=0, help="also print errors over this many seeds")
    args = parser.parse_args()
    camera = Camera.default(640, 480)
    cfg = ArticulationConfig()
    print(f"cpus available: {len(os.sched_getaffinity(0))}")
    print(f"load average (1 min): {os.getloadavg()[0]:.1f}   (ms: best wall time; cpu: best process CPU time)")
    print(f"{'track':<22}{'frames':>7}{'end-to-end ms':>14}{'cpu':>7}{'search ms':>10}{'cpu':>7}"
          f"{'naive ms':>10}{'cpu':>8}{'ratio':>7}{'cpu ratio':>10}  same")
    for name, scene in (("rotation (door)", door_scene()), ("translation (drawer)", drawer_scene())):
        _bench_track(name, scene, camera, cfg, args.repeats)
    if args.accuracy_seeds:
        _accuracy(camera, cfg, args.accuracy_seeds)

if __name__ == "__main__":
    main()
