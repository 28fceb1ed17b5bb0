"""Run ``arti3d run`` on every real video of ../shared/data/video and print what it found.

    .venv/bin/python benchmarks/run_shared_videos.py [--model NAME|PATH] [--stride 1] [--out DIR]

For each video: frames analysed, detections, articulations (type, frames, range, confidence) and seconds.
The videos and their annotations are not ours; no ground truth exists here, so the table is for a person
to compare with what each video shows (../shared/data/SOURCES.md).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from arti3d.detect import DEFAULT_MODEL, Detector
from arti3d.pipeline import RunConfig, analyze

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "video"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=DEFAULT_MODEL)
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--end", type=int, default=None)
    parser.add_argument("--out", default=None, help="keep the outputs here (default: a temporary folder)")
    parser.add_argument("--no-person-mask", action="store_true")
    args = parser.parse_args()
    if not SHARED.is_dir():
        print(f"{SHARED} is absent: nothing to run")
        return
    detector = Detector.load(args.model)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="arti3d-shared-"))
    print(f"{'video':<28} {'frames':>6} {'dets':>5} {'secs':>6}  articulations (type frames range conf)")
    for video in sorted(SHARED.iterdir()):
        t = time.perf_counter()
        cfg = RunConfig(model=args.model, stride=args.stride, end=args.end, person_mask=not args.no_person_mask)
        res = analyze(video, root / video.stem, cfg, overwrite=True, detector=detector, progress=False)
        secs = time.perf_counter() - t
        arts = []
        for a in res.articulations:
            v = np.asarray(a.values_deg_or_m)
            unit = "deg" if a.kind == "rotation" else "m"
            arts.append(f"{a.kind} {a.frames[0]}-{a.frames[-1]} {v.min():.2f}..{v.max():.2f} {unit} "
                        f"c={a.confidence:.2f}")
        ndet = sum(len(f) for f in res.detections)
        print(f"{video.name:<28} {len(res.video.frame_indices):>6} {ndet:>5} {secs:>6.1f}  {'; '.join(arts) or '-'}")
    print(f"outputs in {root}")


if __name__ == "__main__":
    main()
