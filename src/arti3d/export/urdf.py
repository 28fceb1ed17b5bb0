"""``articulation.urdf`` + ``meshes/``: the articulated object as a robot description (metres, radians).

URDF frame (the ``base`` link's frame = the world): a z-up frame at the camera centre made from the level camera
frame (``arti3d.conventions.camera_to_level``: the camera frame turned so that its y axis points down the room's
vertical, from the most confident articulation's ``up_direction``) with
:func:`arti3d.conventions.camera_to_official`, i.e. x right, y forward (the viewing direction made horizontal), z
up: (X, Y, Z)_level -> (X, Z, -Y). A simulator's gravity then pulls along the room's vertical, and a door filmed
by a camera pitched down onto it stands upright. Without an up direction the level frame is the camera frame (the
camera taken as held level). It is right-handed, so a rotation keeps its angle and direction.

Links and joints:

* ``base``: the static background, ``meshes/base.obj``: the texture frame as a camera-facing quad behind the
  part, with the part painted out (the same backdrop as ``articulation.glb``). Its geometry is only a
  backdrop: no depth is known besides the part's plane.
* per articulation, ``part_<track_id>``: ``meshes/part_<track_id>.obj``, the part's outline in its
  reference state (see ``arti3d.export.part_geometry``), textured with the frame it was outlined in,
  written in the link's frame (vertices relative to the joint origin).
* ``joint_<track_id>`` (parent ``base``, child the part): ``revolute`` for a rotation, ``prismatic`` for a
  translation; ``origin`` = a point on the axis (the one closest to the part's centroid), no rotation;
  ``axis`` = the estimated unit direction (right-hand rule); joint position 0 is the reference state (the
  part in ``Articulation.plane``); ``limit`` lower/upper = the observed range of the angle in RADIANS or of
  the displacement in METRES, ``velocity`` = the fastest observed speed between analysed frames (rad/s or
  m/s) and ``effort`` = 1 as a placeholder (a video gives no force; URDF requires the attribute).

Links carry no ``inertial`` or ``collision`` (a video gives neither), so simulators treat the model as a
kinematic one. The meshes are OBJ with vertex UVs, one MTL each and JPEG textures; faces are written in
both windings so that the thin planes show from both sides. Each file is written atomically, the meshes
first and the URDF last, so a URDF never names a missing mesh. A result without an articulation that can
be built gives no files: the writer logs why and returns ``[]``.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.conventions import camera_to_level, camera_to_official
from arti3d.export.frames import FrameProvider
from arti3d.export.gltf import animation_times_s
from arti3d.export.part_geometry import PartModel, backdrop_image, backdrop_quad, build_part_model, world_up
from arti3d.io.atomic import atomic_write, write_bytes_atomic, write_text_atomic
from arti3d.results import VideoResult

__all__ = ["MESH_DIR", "URDF_NAME", "camera_to_urdf", "world_up", "write_urdf"]

_LOG = logging.getLogger(__name__)

URDF_NAME = "articulation.urdf"
MESH_DIR = "meshes"
JPEG_QUALITY = 90
#: URDF requires an effort limit; nothing in a video measures force, so this is a placeholder.
PLACEHOLDER_EFFORT = 1.0


def camera_to_urdf(vectors: NDArray[np.float64], up: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Camera frame (x right, y down, z forward) to the URDF world (x right, y forward, z up) of the room's up
    direction ``up`` (camera frame; None: a camera held level)."""
    return camera_to_official(camera_to_level(vectors, up))


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v: NDArray[np.float64]) -> str:
    return " ".join(_num(x) for x in v)


def _obj_text(name: str, vertices: NDArray[np.float64], uv: NDArray[np.float64], triangles: NDArray[np.int64]) -> str:
    lines = [f"# arti3d {name}: metres, URDF link frame (x right, y forward, z up)", f"mtllib {name}.mtl",
             f"o {name}"]
    lines += [f"v {_vec(v)}" for v in vertices]
    lines += [f"vt {_num(t[0])} {_num(1.0 - t[1])}" for t in uv]  # OBJ's v runs upwards
    lines.append(f"usemtl {name}")
    for a, b, c in triangles + 1:
        lines.append(f"f {a}/{a} {b}/{b} {c}/{c}")
        lines.append(f"f {a}/{a} {c}/{c} {b}/{b}")
    return "\n".join(lines) + "\n"


def _mtl_text(name: str, texture: str) -> str:
    return (f"newmtl {name}\nKa 1.0 1.0 1.0\nKd 1.0 1.0 1.0\nKs 0.0 0.0 0.0\nNs 10.0\nillum 1\n"
            f"map_Kd {texture}\n")


def _write_mesh(mesh_dir: Path, name: str, vertices: NDArray[np.float64], uv: NDArray[np.float64],
                triangles: NDArray[np.int64], texture: str) -> list[Path]:
    return [write_text_atomic(mesh_dir / f"{name}.mtl", _mtl_text(name, texture)),
            write_text_atomic(mesh_dir / f"{name}.obj", _obj_text(name, vertices, uv, triangles))]


def _write_texture(path: Path, rgb: NDArray[np.uint8]) -> Path:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("JPEG encoding of a texture frame failed")
    return write_bytes_atomic(path, buf.tobytes())


def _link(robot: ET.Element, name: str, mesh: str) -> None:
    link = ET.SubElement(robot, "link", name=name)
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz="0 0 0", rpy="0 0 0")
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, "mesh", filename=f"{MESH_DIR}/{mesh}.obj")


def _joint(robot: ET.Element, result: VideoResult, part: PartModel, child: str, up: NDArray[np.float64] | None
           ) -> None:
    art = part.articulation
    values = art.angles_rad if art.kind == "rotation" else np.asarray(art.values_deg_or_m, dtype=np.float64)
    times = animation_times_s(result, art.frames)
    speed = float(np.max(np.abs(np.diff(values)) / np.diff(times))) if len(values) > 1 else 0.0
    joint = ET.SubElement(robot, "joint", name=f"joint_{art.track_id}",
                          type="revolute" if art.kind == "rotation" else "prismatic")
    ET.SubElement(joint, "parent", link="base")
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=_vec(camera_to_urdf(part.pivot_m, up)), rpy="0 0 0")
    ET.SubElement(joint, "axis", xyz=_vec(camera_to_urdf(art.axis.d, up)))
    ET.SubElement(joint, "limit", lower=_num(values.min()), upper=_num(values.max()),
                  effort=_num(PLACEHOLDER_EFFORT), velocity=_num(max(speed, 1e-6)))


def build_urdf(result: VideoResult, parts: list[PartModel], outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write the meshes of ``parts`` under ``outdir/meshes`` and then the URDF; returns every path written."""
    mesh_dir = Path(outdir) / MESH_DIR
    written: list[Path] = []
    textures: dict[int, str] = {}
    for pos in dict.fromkeys(p.texture_position for p in parts):
        written.append(_write_texture(mesh_dir / f"frame_{pos}.jpg", frames(pos)))
        textures[pos] = written[-1].name
    bg_position, bg_rgb = backdrop_image(parts, frames)
    bg_texture = _write_texture(mesh_dir / f"background_{bg_position}.jpg", bg_rgb)
    written.append(bg_texture)
    robot = ET.Element("robot", name=Path(result.video.source).stem or "arti3d")
    up = world_up(result)
    robot.append(ET.Comment(" arti3d: world = base frame: x right, y forward, z up, at the camera centre"
                            f"{' (z along the room vertical)' if up is not None else ' (camera taken as level)'};"
                            " metres, radians "))
    depth = max(1.0, 1.25 * max(p.max_depth_m for p in parts))
    quad, quad_uv = backdrop_quad(result.camera, depth)
    written += _write_mesh(mesh_dir, "base", camera_to_urdf(quad, up), quad_uv, np.array([[0, 1, 2], [0, 2, 3]]),
                           bg_texture.name)
    _link(robot, "base", "base")
    for part in parts:
        name = f"part_{part.articulation.track_id}"
        local = camera_to_urdf(part.vertices_m, up) - camera_to_urdf(part.pivot_m, up)
        written += _write_mesh(mesh_dir, name, local, part.uv, part.triangles, textures[part.texture_position])
        _link(robot, name, name)
        _joint(robot, result, part, name, up)
    ET.indent(robot)
    path = Path(outdir) / URDF_NAME
    with atomic_write(path) as tmp:
        ET.ElementTree(robot).write(tmp, encoding="utf-8", xml_declaration=True)
    return [*written, path]


def write_urdf(result: VideoResult, outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write ``outdir/articulation.urdf`` and its meshes; ``[]`` (logged) when no articulation can be shown."""
    if not result.articulations:
        _LOG.info("%s: skipped, the result has no articulation", URDF_NAME)
        return []
    parts = [p for p in (build_part_model(result, a) for a in result.articulations) if p is not None]
    if not parts:
        _LOG.warning("%s: skipped, no articulation's part could be built in 3D", URDF_NAME)
        return []
    return build_urdf(result, parts, Path(outdir), frames)
