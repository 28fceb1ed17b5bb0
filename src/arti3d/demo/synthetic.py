"""The embedded default job behind ``make demo``: a generated clip, the shipped model, a report card.

Generates one synthetic clip with a fixed seed (the synthetic-data generator, exact 3D ground truth),
runs the full pipeline on its ``clip.mp4`` with the shipped model, and compares the result with the
clip's ground truth (type, 3D axis direction and position errors, angle or displacement RMSE) using
the evaluation toolkit's 3D metrics.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from arti3d.eval.metrics3d import ArticulationErrors, articulation_errors
from arti3d.io.output_folder import add_outputs
from arti3d.pipeline import RunConfig, StageTimes, analyze, load_detector, prepare_outdir
from arti3d.results import VideoResult
from arti3d.synth import SynthConfig, generate_clip

__all__ = ["DEMO_SEED", "DemoReport", "run_demo"]

#: Seed of the demo clip (a door-like part opening about 60 degrees over 3 s at 640x480).
DEMO_SEED = 1


@dataclass(frozen=True, slots=True)
class DemoReport:
    """What the demo produced: the clip, the result, its ground truth and the errors."""

    clip_path: Path
    result: VideoResult
    ground_truth: VideoResult
    errors: tuple[ArticulationErrors, ...]
    false_articulations: int
    times: StageTimes


def run_demo(outdir: str | Path, *, seed: int = DEMO_SEED, model: str | None = None, num_frames: int = 90,
             size: tuple[int, int] = (640, 480), overwrite: bool = True, progress: bool = True) -> DemoReport:
    """Generate the demo clip into ``outdir/input/``, analyse it into ``outdir/``, compare with its GT.

    ``outdir`` is replaced only when it is new, empty or holds nothing but arti3d's own outputs (a former
    demo or run): a folder of anything else is refused with :class:`arti3d.errors.InputError`.
    """
    out = prepare_outdir(outdir, overwrite)
    run_cfg = RunConfig() if model is None else RunConfig(model=model)
    detector = load_detector(run_cfg.model, run_cfg.device)  # a bad --model fails before the clip is made
    staging = Path(tempfile.mkdtemp(prefix="arti3d-demo-"))
    try:
        cfg = SynthConfig(width=size[0], height=size[1], num_frames=num_frames, negative_fraction=0.0,
                          write_frames=False)
        summary = generate_clip(cfg, seed=seed, outdir=staging / "synth")
        times = StageTimes()
        result = analyze(summary.path / "clip.mp4", out, run_cfg, overwrite=True, progress=progress, times=times,
                         detector=detector)
        add_outputs(out, {f"input/{name}": summary.path / name for name in ("clip.mp4", "gt.json")})
        inputs = out / "input"
        gt = VideoResult.load(inputs / "gt.json")
        errors, false_arts = articulation_errors(summary.clip_id, gt, result)
        return DemoReport(clip_path=inputs / "clip.mp4", result=result, ground_truth=gt, errors=tuple(errors),
                          false_articulations=false_arts, times=times)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
