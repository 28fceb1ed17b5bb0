"""Exporters: ``VideoResult`` -> files in an output folder (contract 6). Frames and units: ``arti3d.conventions``.

:data:`WRITERS` is a plain dict from format name to writer; every writer has the signature
``write_x(result, outdir, frames) -> list[Path]`` (see :mod:`arti3d.export.frames`), writes each file
atomically and returns what it wrote (``[]``, with a logged reason, when the format does not apply, e.g.
``glb`` / ``urdf`` for a result without articulations).

========  ============================================  ==============================================
name      files                                         module
========  ============================================  ==============================================
json      ``result.json``                               :mod:`arti3d.export.result_json`
overlay   ``overlay.mp4``                               :mod:`arti3d.export.overlay_video`
glb       ``articulation.glb``                          :mod:`arti3d.export.gltf`
urdf      ``articulation.urdf``, ``meshes/*``           :mod:`arti3d.export.urdf`
html      ``viewer.html``                               :mod:`arti3d.export.viewer_html`
========  ============================================  ==============================================
"""

from __future__ import annotations

from arti3d.export.frames import FrameProvider, Writer
from arti3d.export.gltf import write_glb
from arti3d.export.overlay_video import draw_overlay, write_overlay
from arti3d.export.result_json import write_result_json
from arti3d.export.urdf import write_urdf
from arti3d.export.viewer_html import write_viewer

__all__ = [
    "WRITERS",
    "FrameProvider",
    "Writer",
    "draw_overlay",
    "write_glb",
    "write_overlay",
    "write_result_json",
    "write_urdf",
    "write_viewer",
]

WRITERS: dict[str, Writer] = {
    "json": write_result_json,
    "overlay": write_overlay,
    "glb": write_glb,
    "urdf": write_urdf,
    "html": write_viewer,
}
