"""Speed of shot detection on the real videos of ../shared/data/video (target: >= 60 source frames/s per core
at 480p with frame striding).

For each video: (a) baseline: decode + convert the strided frames at the analysis size, no ORB; (b) shot
detection at the default stride 3; (c) shot detection at stride 1. Speeds are source frames of the video per
second, wall clock and per CPU-second (process CPU time over all threads: the per-core figure). Best of
``--repeat`` runs. Skips (exit 0, a message) when the folder is absent.

Run: .venv/bin/python benchmarks/bench_mine.py [--repeat 3] [--analysis-size 480]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from arti3d.io.video import open_video
from arti3d.mine.shots import ShotConfig, detect_shots

VIDEOS = Path(__file__).resolve().parents[2] / "shared" / "data" / "video"


def timed(fn: object, repeat: int) -> tuple[float, float, object]:
    """(best wall s, CPU s of that run, result) of ``fn()``."""
    best = (float("inf"), 0.0, None)
    for _ in range(repeat):
        wall0, cpu0 = time.perf_counter(), time.process_time()
        result = fn()  # type: ignore[operator]
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        if wall < best[0]:
            best = (wall, cpu, result)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--analysis-size", type=int, default=480)
    args = parser.parse_args()
    if not VIDEOS.is_dir():
        print(f"skipped: {VIDEOS} is absent")
        return
    print(f"{'video':<26} {'size':>9} {'frames':>6} | {'decode s3':>10} | {'shots s3':>9} {'/CPU-s':>7} "
          f"{'x base':>6} | {'shots s1':>9} {'/CPU-s':>7} | shots (usable)")
    totals = {"frames": 0, "s3_cpu": 0.0, "s1_cpu": 0.0}
    for path in sorted(VIDEOS.iterdir()):
        info = open_video(path).info
        frames = info.frame_count

        def decode(stride: int = 3, p: Path = path) -> int:
            return sum(1 for _ in open_video(p, stride=stride, max_side_px=args.analysis_size))

        def shots(stride: int, p: Path = path) -> list:
            config = ShotConfig(stride=stride, max_side_px=args.analysis_size)
            return detect_shots(open_video(p, stride=stride, max_side_px=args.analysis_size), config)

        base_wall, _, _ = timed(decode, args.repeat)
        s3_wall, s3_cpu, found = timed(lambda: shots(3), args.repeat)
        s1_wall, s1_cpu, _ = timed(lambda: shots(1), args.repeat)
        totals["frames"] += frames
        totals["s3_cpu"] += s3_cpu
        totals["s1_cpu"] += s1_cpu
        usable = sum(1 for s in found if s.usable)  # type: ignore[union-attr]
        print(f"{path.name:<26} {info.width:>4}x{info.height:<4} {frames:>6} | {frames / base_wall:>8.0f}/s | "
              f"{frames / s3_wall:>7.0f}/s {frames / s3_cpu:>7.0f} {base_wall / s3_wall:>6.2f} | "
              f"{frames / s1_wall:>7.0f}/s {frames / s1_cpu:>7.0f} | {len(found)} ({usable})")  # type: ignore[arg-type]
    print(f"all videos: {totals['frames']} frames; shots at stride 3: {totals['frames'] / totals['s3_cpu']:.0f} "
          f"frames per CPU-second; stride 1: {totals['frames'] / totals['s1_cpu']:.0f}")


if __name__ == "__main__":
    main()
