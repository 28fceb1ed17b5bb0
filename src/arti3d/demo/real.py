"""The demo on real footage: the shipped model on 3 s of the RBO dataset's ``laptop01`` (CC-BY 4.0), graded
against our 2D annotation of it (:mod:`arti3d.demo.footage` says how the clip was chosen and made).

The clip, its annotation and its attribution are copied into ``OUTDIR/input/``; the result names its video
``OUTDIR/input/<clip>.mp4``. The verdict: :func:`arti3d.demo.checks.real_checks`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from arti3d.demo.checks import Check, real_checks
from arti3d.demo.footage import ANNOTATION_NAME, CLIP_NAME, MEDIA_DIR, NUM_FRAMES
from arti3d.eval.realvideo import RealVideoClip, read_realvideo_clips
from arti3d.io.output_folder import add_outputs
from arti3d.pipeline import RunConfig, StageTimes, analyze, load_detector, prepare_outdir
from arti3d.results import VideoResult

if TYPE_CHECKING:
    from arti3d.detect import Detector

__all__ = ["REAL_ATTRIBUTION", "RealDemoReport", "describe_real_clip", "run_real_demo"]

#: The credit line the clip's licence asks for (also in ``media/ATTRIBUTION.md`` and the README).
REAL_ATTRIBUTION = ("RBO dataset, R. Martín-Martín, C. Eppner, O. Brock, \"The RBO Dataset of Articulated Objects "
                    "and Interactions\", IJRR 2019; CC BY 4.0; trimmed and re-encoded")


@dataclass(frozen=True, slots=True)
class RealDemoReport:
    """What the real-clip demo produced."""

    clip_path: Path
    description: str
    result: VideoResult
    annotation: RealVideoClip
    checks: tuple[Check, ...]
    times: StageTimes

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return bool(self.checks) and all(c.passed for c in self.checks)


def describe_real_clip(clip: RealVideoClip) -> str:
    """What the annotation says the clip shows."""
    first, last = clip.motion_window
    return (f"{NUM_FRAMES} frames, {clip.width}x{clip.height}, 30 fps, real footage ({REAL_ATTRIBUTION}): a hand "
            f"shuts a laptop lid ({clip.kind}, horizontal hinge at the lid/base seam), moving during frames "
            f"{first}-{last}")


def run_real_demo(outdir: str | Path, *, model: str | None = None, device: str = "cpu", progress: bool = True,
                  detector: Detector | None = None) -> RealDemoReport:
    """Analyse the shipped real clip into ``outdir`` (same folder rules as :func:`arti3d.demo.run_demo`)."""
    out = prepare_outdir(outdir, True)
    run_cfg = RunConfig(model=model, device=device)
    det = detector if detector is not None else load_detector(run_cfg.model, run_cfg.device)
    (clip,) = read_realvideo_clips(MEDIA_DIR / ANNOTATION_NAME)
    times = StageTimes()
    result = analyze(clip.video_path, out, run_cfg, overwrite=True, progress=progress, times=times, detector=det,
                     source_name=str(Path(outdir) / "input" / CLIP_NAME))
    add_outputs(out, {f"input/{name}": MEDIA_DIR / name for name in (CLIP_NAME, ANNOTATION_NAME, "ATTRIBUTION.md")})
    return RealDemoReport(clip_path=out / "input" / CLIP_NAME, description=describe_real_clip(clip), result=result,
                          annotation=clip, checks=tuple(real_checks(clip, result)), times=times)
