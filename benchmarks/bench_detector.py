"""Detector speed per 640x480 frame on CPU, and weight-file sizes (targets: lite <= 0.35 s/frame, <= 25 MB).

Times ``Detector(frames)`` end to end (resize, network, mask pasting at frame size, plane offsets, records)
after one warm-up call, median of ``--repeats`` calls of one frame each. Rows: the lite preset in bf16
autocast where the CPU runs bf16 natively (the default; fp32 elsewhere), in fp32, and in bf16 forced (emulated
on a CPU without native bf16), at 1 and 2 torch threads, and the official ResNet-50 preset in fp32
as the baseline (same run). Weights are the shipped model when present (else random lite weights);
the official model uses random weights with its 0.7 threshold (few or no boxes, so its heads barely run:
its time is a lower bound). Frames are a real-looking synthetic key frame when a dataset is given.

Run: .venv/bin/python benchmarks/bench_detector.py [--repeats 5] [--frame PATH.jpg]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from arti3d.detect import DEFAULT_MODEL, MODELS_DIR, PRESETS, Detector, build_model, save_weights
from arti3d.detect import detector as detector_module
from arti3d.detect.precision import cpu_runs_bf16


def _time(det: Detector, frame: np.ndarray, repeats: int) -> tuple[float, int]:
    det([frame])
    times, n = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = det([frame])
        times.append(time.perf_counter() - t0)
        n = len(out[0])
    return statistics.median(times), n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--frame", default=None, help="an RGB image to run on (default: random noise)")
    parser.add_argument("--skip-official", action="store_true")
    args = parser.parse_args()
    if args.frame:
        frame = cv2.cvtColor(cv2.resize(cv2.imread(args.frame), (640, 480)), cv2.COLOR_BGR2RGB)
    else:
        frame = np.random.default_rng(0).integers(0, 255, size=(480, 640, 3), dtype=np.uint8)
    shipped = MODELS_DIR / f"{DEFAULT_MODEL}.pt"
    tmp = Path(tempfile.mkdtemp())
    if shipped.is_file():
        lite_path, label = shipped, DEFAULT_MODEL
    else:
        lite_path, label = save_weights(build_model(PRESETS["lite"]), tmp / "lite.pt", half=True), "lite (random)"
    rows = []
    native_bf16 = cpu_runs_bf16
    for threads in (1, 2):
        torch.set_num_threads(threads)
        for mode in ("default", "fp32", "bf16 forced"):
            det = Detector.load(lite_path)
            det.model.cfg = dataclasses.replace(det.model.cfg, autocast_cpu_bf16=mode != "fp32")
            detector_module.cpu_runs_bf16 = (lambda: True) if mode == "bf16 forced" else native_bf16
            s, n = _time(det, frame, args.repeats)
            used = "bf16" if mode == "bf16 forced" or (mode == "default" and native_bf16()) else "fp32"
            rows.append((f"{label}, {mode} ({used})", threads, s, n))
        detector_module.cpu_runs_bf16 = native_bf16
    if not args.skip_official:
        torch.set_num_threads(2)
        off = Detector(build_model(PRESETS["official"]))
        s, n = _time(off, frame, max(1, args.repeats // 2))
        rows.append(("official R50-FPN (random weights), fp32", 2, s, n))
    base = rows[-1][2] if not args.skip_official else rows[0][2]  # the official preset, else the default row
    ratio = "x official" if not args.skip_official else "x default"
    print(f"CPU runs bf16 natively (AVX-512 BF16 / AMX): {native_bf16()}")
    print(f"frame 640x480, lite network input {PRESETS['lite'].input_max_size_px}, median of {args.repeats}")
    print(f"{'model':<44} {'threads':>7} {'s/frame':>8} {ratio:>10} {'boxes':>5}")
    for name, threads, s, n in rows:
        print(f"{name:<44} {threads:>7} {s:>8.3f} {s / base:>10.3f} {n:>5}")
    print(f"weights file: {lite_path.name} {lite_path.stat().st_size / 1e6:.1f} MB")
    full = save_weights(build_model(PRESETS["official"]), tmp / "official.pt")
    print(f"official (converted) weights file: {full.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
