"""Benchmark of ``arti3d run``: seconds per frame of each stage and end to end on a 90-frame 640x480 clip.

The clip is generated with the synthetic-data generator (fixed seed, so every run sees the same video).
Target: the 90-frame clip end to end in <= 45 s with the lite model on 2 CPU cores.

    .venv/bin/python benchmarks/bench_run.py [--model NAME|PATH] [--frames 90] [--no-person-mask]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from arti3d.detect import DEFAULT_MODEL, Detector
from arti3d.pipeline import RunConfig, StageTimes, analyze, auto_threads, usable_cores
from arti3d.synth import SynthConfig, generate_clip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=DEFAULT_MODEL)
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-person-mask", action="store_true")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads while detecting (default: the automatic rule, pipeline.auto_threads)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        cfg = SynthConfig(width=640, height=480, num_frames=args.frames, negative_fraction=0.0, write_frames=False)
        clip = generate_clip(cfg, seed=args.seed, outdir=root / "synth").path / "clip.mp4"
        t = time.perf_counter()
        detector = Detector.load(args.model)
        load_s = time.perf_counter() - t
        times = StageTimes()
        t = time.perf_counter()
        result = analyze(clip, root / "out", RunConfig(model=args.model, person_mask=not args.no_person_mask,
                                                           threads=args.threads),
                         detector=detector, progress=False, times=times)
        total_s = time.perf_counter() - t
    n = len(result.video.frame_indices)
    print(f"arti3d run on a {n}-frame 640x480 synthetic clip (seed {args.seed}), model {args.model}, "
          f"threads {args.threads or f'automatic ({auto_threads()} of {usable_cores()} cores)'}, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'stage':<12} {'total s':>9} {'s/frame':>9}")
    print(f"{'load model':<12} {load_s:>9.2f} {'':>9}")
    for name, secs in times.as_dict().items():
        print(f"{name[:-2]:<12} {secs:>9.2f} {secs / n:>9.3f}")
    print(f"{'end to end':<12} {total_s:>9.2f} {total_s / n:>9.3f}   (target <= 45 s for 90 frames: "
          f"{'met' if total_s <= 45 and n == 90 else 'NOT met' if n == 90 else 'n/a'})")
    print(f"found {len(result.articulations)} articulation(s): "
          + ", ".join(f"{a.kind} over frames {a.frames[0]}-{a.frames[-1]}" for a in result.articulations))


if __name__ == "__main__":
    main()
