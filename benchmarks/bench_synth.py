"""Throughput of the synthetic clip generator with all ground truth written.

Generates ``--clips`` clips of ``--frames`` frames at ``--size`` into a temporary folder (JPEG frames,
H.264 video, gt.json, extra.npz, key frames, cached_set files), once with 1 process and once with
``--workers`` processes, and prints frames per second of wall-clock time and per CPU-second of the
worker processes (a load-independent figure: on a busy shared machine the wall clock understates
the throughput). Also splits one clip's time into simulation (render + ground truth in memory) and
writing. Target: >= 15 frames/s at 640x480 on 2 cores.

    .venv/bin/python benchmarks/bench_synth.py --clips 4 --workers 2
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import cv2

from arti3d.synth import SynthConfig, generate_dataset, simulate_clip
from arti3d.synth.groundtruth import build_result


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _self_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _run(config: SynthConfig, clips: int, workers: int, seed: int) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        cpu0 = _children_cpu_s() + _self_cpu_s()
        t0 = time.perf_counter()
        generate_dataset(config, Path(tmp), clips, seed, workers=workers, progress=False)
        wall = time.perf_counter() - t0
        cpu = _children_cpu_s() + _self_cpu_s() - cpu0
    return wall, cpu


def main() -> None:
    """Print the throughput table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=4)
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    config = SynthConfig(width=width, height=height, num_frames=args.frames)
    cv2.setNumThreads(1)
    frames = args.clips * args.frames

    t0 = time.perf_counter()
    c0 = _self_cpu_s()
    clip = simulate_clip(config, 12345)
    sim_s = time.perf_counter() - t0
    build_result(clip, config.fps, {})
    gt_s = time.perf_counter() - t0 - sim_s
    sim_cpu = _self_cpu_s() - c0

    rows = []
    for workers in sorted({1, args.workers}):
        wall, cpu = _run(config, args.clips, workers, args.seed)
        rows.append((workers, wall, cpu))

    print(f"synthetic clips: {args.clips} x {args.frames} frames at {width}x{height}, all ground truth written")
    print(f"one clip in memory: simulate+render {sim_s:.2f} s ({args.frames / sim_s:.1f} frames/s, "
          f"{sim_cpu / args.frames * 1000:.0f} CPU-ms/frame), GT records {gt_s:.2f} s")
    print(f"{'processes':>9} {'wall s':>8} {'frames/s':>9} {'CPU s':>8} {'CPU-ms/frame':>13} "
          f"{'frames/s on 2 cores (CPU)':>26} {'vs 15 fps':>9}")
    for workers, wall, cpu in rows:
        per_frame_ms = cpu / frames * 1000
        two_core = 2000.0 / per_frame_ms
        print(f"{workers:>9} {wall:>8.1f} {frames / wall:>9.1f} {cpu:>8.1f} {per_frame_ms:>13.0f} "
              f"{two_core:>26.1f} {two_core / 15.0:>8.2f}x")
    if len(rows) == 2:
        print(f"parallel speed-up (wall, {rows[1][0]} vs 1 process): {rows[0][1] / rows[1][1]:.2f}x")


if __name__ == "__main__":
    main()
