"""Exporters: ``VideoResult`` -> files in an output folder. Frames and units: ``arti3d.conventions``.

:data:`WRITERS` is a plain dict from format name to writer; every writer has the signature
``write_x(result, outdir, frames) -> list[Path]`` (see :mod:`arti3d.export.frames`), writes each file
atomically and returns what it wrote (``[]``, with a logged reason, when the format does not apply, e.g.
``glb`` / ``urdf`` for a result without articulations). :func:`skip_reasons` says beforehand which formats
will not apply to a result, and why, so that callers can tell the user.

========  ============================================  ==============================================
name      files                                         module
========  ============================================  ==============================================
json      ``result.json``                               :mod:`arti3d.export.result_json`
overlay   ``overlay.mp4``                               :mod:`arti3d.export.overlay_video`
motion    ``motion.png``                                :mod:`arti3d.export.motion_plot`
glb       ``articulation.glb``                          :mod:`arti3d.export.gltf`
urdf      ``articulation.urdf``, ``meshes/*``           :mod:`arti3d.export.urdf`
html      ``viewer.html``                               :mod:`arti3d.export.viewer_html`
========  ============================================  ==============================================
"""

from __future__ import annotations

from collections.abc import Sequence

from arti3d.export.frames import FrameProvider, Writer
from arti3d.export.gltf import write_glb
from arti3d.export.motion_plot import write_motion_plot
from arti3d.export.overlay_video import draw_overlay, write_overlay
from arti3d.export.part_geometry import build_part_model
from arti3d.export.result_json import write_result_json
from arti3d.export.urdf import write_urdf
from arti3d.export.viewer_html import write_viewer
from arti3d.results import VideoResult

__all__ = [
    "WRITERS",
    "FrameProvider",
    "Writer",
    "draw_overlay",
    "skip_reasons",
    "write_glb",
    "write_motion_plot",
    "write_overlay",
    "write_result_json",
    "write_urdf",
    "write_viewer",
]

WRITERS: dict[str, Writer] = {
    "json": write_result_json,
    "overlay": write_overlay,
    "motion": write_motion_plot,
    "glb": write_glb,
    "urdf": write_urdf,
    "html": write_viewer,
}


def skip_reasons(result: VideoResult, formats: Sequence[str]) -> dict[str, str]:
    """{format: why it writes nothing for ``result``} for the ``formats`` that do not apply (the others are
    absent): ``motion``, ``glb`` and ``urdf`` need an articulation (``glb``/``urdf`` one whose part can be
    placed in 3D), ``overlay`` and ``html`` an analysed frame."""
    reasons: dict[str, str] = {}
    wanted = set(formats)
    no_frames = not result.video.frame_indices
    for name in ("overlay", "html"):
        if name in wanted and no_frames:
            reasons[name] = "no frame was analysed"
    needs_part = [name for name in ("motion", "glb", "urdf") if name in wanted]
    if needs_part and not result.articulations:
        return reasons | {name: "no articulation was found" for name in needs_part}
    if {"glb", "urdf"} & wanted and all(build_part_model(result, a) is None for a in result.articulations):
        reasons |= {name: "no articulation's part could be placed in 3D" for name in ("glb", "urdf")
                    if name in wanted}
    return reasons
