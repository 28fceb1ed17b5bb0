"""Batch throughput of ``arti3d run``: videos per hour with 1 and 2 worker processes on this machine.

Generates N synthetic 640x480 clips (fixed seeds, the demo's generator settings), then runs the batch runner
(:func:`arti3d.batch.run_batch`, all outputs, person masks on) into a new folder once per worker count, each
with the automatic torch threads (``auto_threads(workers)``).

    .venv/bin/python benchmarks/bench_batch.py [--videos 4] [--frames 60] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from arti3d.batch import expand_inputs, run_batch
from arti3d.demo.synthetic import demo_synth_config
from arti3d.pipeline import RunConfig, auto_threads
from arti3d.synth import generate_clip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=int, default=4)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        videos = []
        for seed in range(args.videos):
            clip = generate_clip(demo_synth_config(args.frames), seed=100 + seed, outdir=root / "synth")
            videos.append(clip.path / "clip.mp4")
        items = expand_inputs(videos)
        print(f"batch of {args.videos} synthetic {args.frames}-frame 640x480 clips, {os.cpu_count()} cores")
        print(f"{'workers':>7} {'threads each':>12} {'wall s':>8} {'s/video':>8} {'videos/hour':>11} {'load':>5} "
              "status")
        for workers in args.workers:
            load = os.getloadavg()[0]
            t = time.perf_counter()
            summary = run_batch(items, root / f"out{workers}", RunConfig(), workers=workers)
            wall = time.perf_counter() - t
            statuses = sorted({r.status for r in summary.rows})
            print(f"{workers:>7} {auto_threads(workers):>12} {wall:>8.1f} {wall / len(items):>8.1f} "
                  f"{3600 * len(items) / wall:>11.0f} {load:>5.1f} {','.join(statuses)}")


if __name__ == "__main__":
    main()
