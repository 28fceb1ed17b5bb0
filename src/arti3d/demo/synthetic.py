"""The demo on a generated clip: the shipped model against exact 3D ground truth, with a pass/fail verdict.

Generates one synthetic clip (the synthetic-data generator, 90 frames at 640x480, every category the model was
trained on, no negatives) into ``OUTDIR/input/``, runs the full pipeline on its ``clip.mp4``, describes what
the clip really shows (read from its ground truth, :func:`describe_clip`), and grades the result
(:func:`arti3d.demo.checks.synthetic_checks`).

The pipeline is given the clip's own camera (its ground truth's intrinsics, as ``arti3d run --intrinsics``
passes a calibrated camera): the generator draws each clip's focal length from 0.8 to 1.25 times the default
camera's, and a depth recovered under the wrong focal length is off by that ratio, so graded in metres against
the exact 3D truth the hinge position would measure the guess of the focal length rather than the method
(clip 2 of the held-out seed 90210: 688 px against the default 572 px). A video of unknown camera runs with the default.

How the clip is chosen: :data:`DEMO_SEED` is the first seed, counting from 0, whose ground truth meets
:func:`demo_clip_criterion` (a motion a viewer sees at once: one opening or closing stroke of at least 30 deg or
15 cm, moving for at least a third of the clip, over which the part's pixels move a median of at least 5 % of the
image's longer side: a lid seen from behind that turns mostly in depth, seed 0, moves 2 %). The criterion reads
the ground truth only, never a model's output, so whether the shipped model passes is not chosen;
:func:`find_demo_seed` redoes the search.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from arti3d.articulate.stroke_check import stroke_pixels
from arti3d.demo.checks import Check, synthetic_checks
from arti3d.eval.metrics3d import ArticulationErrors, articulation_errors
from arti3d.export.descriptions import describe_axis
from arti3d.io.output_folder import add_outputs
from arti3d.pipeline import RunConfig, StageTimes, analyze, load_detector, prepare_outdir
from arti3d.results import Articulation, VideoResult
from arti3d.synth import SynthConfig, generate_clip

if TYPE_CHECKING:
    from arti3d.detect import Detector

__all__ = ["DEMO_MIN_AMPLITUDE_DEG", "DEMO_MIN_AMPLITUDE_M", "DEMO_MIN_IMAGE_MOTION", "DEMO_MIN_MOVING_FRACTION",
           "DEMO_SEED", "DemoReport", "demo_clip_criterion", "demo_synth_config", "describe_clip", "find_demo_seed",
           "run_demo"]

_LOG = logging.getLogger(__name__)

#: The first seed from 0 whose clip meets :func:`demo_clip_criterion` (found by :func:`find_demo_seed`; seeds
#: 0 to DEMO_SEED - 1 fail it, as README.md lists).
DEMO_SEED = 2
#: The criterion: the smallest motion amplitude (degrees or metres), and the smallest share of moving frames.
DEMO_MIN_AMPLITUDE_DEG = 30.0
DEMO_MIN_AMPLITUDE_M = 0.15
DEMO_MIN_MOVING_FRACTION = 1 / 3
#: ... and the least median displacement of the part's pixels between its extreme states, as a share of the image's
#: longer side (``articulate.stroke_check.stroke_pixels`` on the true motion).
DEMO_MIN_IMAGE_MOTION = 0.05
#: A single stroke: the first-to-last change is at least this share of the full range.
_SINGLE_STROKE = 0.9


@dataclass(frozen=True, slots=True)
class DemoReport:
    """What the demo produced: the clip and its description, the result, its ground truth, errors and verdict."""

    clip_path: Path
    description: str
    result: VideoResult
    ground_truth: VideoResult
    errors: tuple[ArticulationErrors, ...]
    false_articulations: int
    checks: tuple[Check, ...]
    times: StageTimes

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return bool(self.checks) and all(c.passed for c in self.checks)


def demo_synth_config(num_frames: int = 90, size: tuple[int, int] = (640, 480)) -> SynthConfig:
    """The generator settings of the demo clip: the model's training distribution, no negative clips."""
    return SynthConfig(width=size[0], height=size[1], num_frames=num_frames, negative_fraction=0.0,
                       write_frames=False)


def _values(art: Articulation) -> np.ndarray:
    return np.asarray(art.angle_deg if art.kind == "rotation" else art.displacement_m, dtype=np.float64)


def demo_clip_criterion(gt: VideoResult) -> tuple[bool, str]:
    """(meets, reason): does the ground truth show one clear motion (see the module docstring)?"""
    if len(gt.articulations) != 1:
        return False, f"{len(gt.articulations)} articulations (one is wanted)"
    art = gt.articulations[0]
    v = _values(art)
    amplitude = float(v.max() - v.min())
    low, unit = (DEMO_MIN_AMPLITUDE_DEG, "deg") if art.kind == "rotation" else (DEMO_MIN_AMPLITUDE_M, "m")
    if amplitude < low:
        return False, f"moves {amplitude:.3g} {unit} (at least {low:g} {unit} wanted)"
    n = len(gt.video.frame_indices)
    moving = 0 if art.moving_frames is None else art.moving_frames[1] - art.moving_frames[0] + 1
    if moving < DEMO_MIN_MOVING_FRACTION * n:
        return False, f"moves during {moving} of {n} frames (at least a third wanted)"
    if abs(float(v[-1] - v[0])) < _SINGLE_STROKE * amplitude:
        return False, "opens and closes again (one stroke wanted)"
    seen = _image_motion(gt, art)
    if seen is None or seen < DEMO_MIN_IMAGE_MOTION:
        shown = "cannot be measured" if seen is None else f"{100 * seen:.1f} %"
        return False, (f"its pixels move {shown} of the image (at least {100 * DEMO_MIN_IMAGE_MOTION:g} % wanted: "
                       "the motion runs mostly in depth)")
    return True, (f"one stroke of {amplitude:.3g} {unit} over {moving} of {n} frames, its pixels moving "
                  f"{100 * seen:.1f} % of the image")


def _image_motion(gt: VideoResult, art: Articulation) -> float | None:
    """Median displacement of the part's pixels between its lowest and highest true state, as a share of the
    image's longer side; None where the ground truth has no mask of the part at its reference frame."""
    positions = {f: i for i, f in enumerate(gt.video.frame_indices)}
    track = next((t for t in gt.tracks if t.track_id == art.track_id), None)
    if track is None or art.reference_frame not in track.frames or art.reference_frame not in positions:
        return None
    j = track.detection_indices[track.frames.index(art.reference_frame)]
    det = gt.detections[positions[art.reference_frame]][j]
    if det.mask is None:
        return None
    v = _values(art)
    moved = stroke_pixels(art, det.mask.decode(), gt.camera, float(v.min()), float(v.max()))
    if moved is None:
        return None
    return float(np.median(np.linalg.norm(moved[1] - moved[0], axis=1))) / max(gt.camera.width, gt.camera.height)


def describe_clip(gt: VideoResult) -> str:
    """What the generated clip shows, from its ground truth: e.g. "a door (rotation, vertical hinge) closes from
    40.2 to 18.0 deg of opening, moving during frames 24-67 of 90"."""
    category = str(gt.config.get("category", "part")).replace("_", " ") if isinstance(gt.config, dict) else "part"
    video = gt.video
    head = (f"{len(video.frame_indices)} frames, {video.width}x{video.height}, {video.fps:g} fps, focal length "
            f"{gt.camera.fx:.0f} px")
    if not gt.articulations:
        return f"{head}: nothing articulates"
    parts = []
    for art in gt.articulations:
        v = _values(art)
        unit, what = ("deg", "of opening") if art.kind == "rotation" else ("m", "pulled out")
        digits = 1 if unit == "deg" else 3
        rise, fall = float(v.max() - v[0]), float(v.max() - v[-1])
        verb = ("opens" if v[-1] > v[0] else "closes") if min(rise, fall) < 0.1 * max(float(np.ptp(v)), 1e-9) \
            else "opens and closes"
        span = (f"from {v[0] + 0.0:.{digits}f} to {v[-1] + 0.0:.{digits}f} {unit} {what}" if verb != "opens and closes"
                else f"from {v[0] + 0.0:.{digits}f} to {v.max() + 0.0:.{digits}f} and back to {v[-1] + 0.0:.{digits}f} "
                     f"{unit} {what}")
        moving = ("" if art.moving_frames is None
                  else f", moving during frames {art.moving_frames[0]}-{art.moving_frames[1]}")
        words = describe_axis(art.kind, art.axis.direction, art.up_direction)
        article = "an" if category[:1].lower() in "aeiou" else "a"
        parts.append(f"{article} {category} ({art.kind}, {words}) {verb} {span}{moving}")
    return f"{head}: " + "; ".join(parts)


def find_demo_seed(start: int = 0, stop: int = 100, num_frames: int = 90) -> tuple[int, list[tuple[int, str]]]:
    """The first seed in ``[start, stop)`` whose clip meets :func:`demo_clip_criterion`, and each tried seed's
    reason. Renders every clip tried (about 12 CPU-s each at 640x480)."""
    tried: list[tuple[int, str]] = []
    with tempfile.TemporaryDirectory(prefix="arti3d-demo-seed-") as tmp:
        for seed in range(start, stop):
            summary = generate_clip(demo_synth_config(num_frames), seed=seed, outdir=Path(tmp) / str(seed))
            ok, reason = demo_clip_criterion(VideoResult.load(summary.path / "gt.json"))
            tried.append((seed, reason))
            _LOG.info("seed %d: %s", seed, reason)
            if ok:
                return seed, tried
    raise ValueError(f"find_demo_seed: no seed in [{start}, {stop}) meets the criterion")


def run_demo(outdir: str | Path, *, seed: int = DEMO_SEED, model: str | None = None, device: str = "cpu",
             num_frames: int = 90, size: tuple[int, int] = (640, 480), overwrite: bool = True,
             progress: bool = True, detector: Detector | None = None) -> DemoReport:
    """Generate the demo clip into ``outdir/input/``, analyse it into ``outdir/``, compare with its ground truth.

    ``outdir`` is replaced only when it is new, empty or holds nothing but arti3d's own outputs (a former
    demo or run): a folder of anything else is refused with :class:`arti3d.errors.InputError`. The result names
    its video ``outdir/input/clip.mp4`` (where the clip is kept), not the temporary file it was read from.
    """
    out = prepare_outdir(outdir, overwrite)
    if detector is None:
        detector = load_detector(model, device)  # a bad --model fails before the clip is made
    staging = Path(tempfile.mkdtemp(prefix="arti3d-demo-"))
    try:
        summary = generate_clip(demo_synth_config(num_frames, size), seed=seed, outdir=staging / "synth")
        gt = VideoResult.load(summary.path / "gt.json")
        cam = gt.camera  # the clip's own camera (module docstring)
        run_cfg = RunConfig(model=model, device=device, intrinsics=(cam.fx, cam.fy, cam.cx, cam.cy))
        times = StageTimes()
        shown = Path(outdir) / "input" / "clip.mp4"
        result = analyze(summary.path / "clip.mp4", out, run_cfg, overwrite=True, progress=progress, times=times,
                         detector=detector, source_name=str(shown))
        add_outputs(out, {f"input/{name}": summary.path / name for name in ("clip.mp4", "gt.json")})
        errors, false_arts = articulation_errors(summary.clip_id, gt, result)
        predicted = {a.track_id: a for a in result.articulations}
        checks: list[Check] = []
        for e, truth in zip(errors, gt.articulations, strict=True):
            pred = None if e.pred_track_id is None else predicted.get(e.pred_track_id)
            checks += synthetic_checks(e, truth, pred, false_arts)
        return DemoReport(clip_path=out / "input" / "clip.mp4", description=describe_clip(gt), result=result,
                          ground_truth=gt, errors=tuple(errors), false_articulations=false_arts,
                          checks=tuple(checks), times=times)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
