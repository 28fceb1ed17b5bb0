"""``articulation.glb``: a glTF 2.0 binary of the articulated part(s), a backdrop and the observed motion.

Frame: glTF's (metres, radians, +Y up). The scene's one root node, ``room``, stands the scene on the room's
vertical: its rotation is the level camera frame's (``arti3d.conventions.camera_to_level`` of the most confident
articulation's ``up_direction``, ``arti3d.export.part_geometry.world_up``, written in glTF axes), so a door filmed
by a camera pitched down onto it stands upright in a viewer, and the camera node shows the pitch; without an up
direction it is the identity (the camera taken as held level, as the URDF). Below it, every node is in the camera's
glTF frame (the camera at the origin looking along -Z), reached from the OpenCV camera frame with
:func:`arti3d.conventions.camera_to_gltf` (x, -y, -z). ``viewer.html`` draws the camera's view itself (its own
three.js scene from the result's camera-frame points), so it is not levelled. Below ``room``:

* ``camera``: a perspective camera at the origin with the video's vertical field of view and aspect, so a
  viewer that offers the file's camera shows the scene as the video did;
* ``background``: the whole texture frame as a camera-facing quad ("depth-less backdrop") at 1.25 x the
  largest depth the part reaches (at least 1 m), i.e. behind the part in every observed state, with the
  part painted out of its texture (inpainted) so that it does not show twice;
* per articulation, ``part_<track_id>``: the part's outline in its reference state lifted onto
  ``Articulation.plane`` (see ``arti3d.export.part_geometry``) and triangulated, textured with the frame it
  was outlined in (UV = its pixel positions). Its node is a pivot placed on the axis (node translation = the
  pivot, vertices relative to it), so the animation is the node's rotation about the axis (quaternions) or,
  for a prismatic part, the node's translation (pivot + displacement x direction);
* ``axis_<track_id>``: the axis as a line primitive, blue (rotation) or pink (translation);
* one animation ``articulation`` with one channel per part, keyed at every articulation frame at its real
  timestamp relative to the first analysed frame (``video.timestamps_s[i] - video.timestamps_s[0]``, the
  clock of ``overlay.mp4``; see ``arti3d.export.frames.export_times_s``), LINEAR interpolation. The
  nodes' static pose is the first keyed state.

Materials are unlit (``KHR_materials_unlit``; viewers without it fall back to plain PBR) and double-sided;
frames are embedded as JPEG. A result without an articulation that can be built gives no file: the writer
logs why and returns ``[]``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import pygltflib as gl
from numpy.typing import NDArray

from arti3d.conventions import camera_to_gltf, camera_to_level
from arti3d.export.frames import FrameProvider, export_times_s
from arti3d.export.overlay_video import KIND_RGB
from arti3d.export.part_geometry import PartModel, backdrop_image, backdrop_quad, build_part_model, world_up
from arti3d.io.atomic import atomic_write
from arti3d.results import VideoResult

__all__ = ["GLB_NAME", "animation_times_s", "level_rotation_xyzw", "write_glb"]

_LOG = logging.getLogger(__name__)

GLB_NAME = "articulation.glb"
JPEG_QUALITY = 90
_UNLIT = "KHR_materials_unlit"
_MIN_KEY_STEP_S = 1e-6


class _BinaryBuilder:
    """Accumulates the GLB's binary chunk, its buffer views and accessors (4-byte aligned)."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[gl.BufferView] = []
        self.accessors: list[gl.Accessor] = []

    def _view(self, payload: bytes, target: int | None) -> int:
        self.data.extend(b"\x00" * (-len(self.data) % 4))
        self.views.append(gl.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(payload), target=target))
        self.data.extend(payload)
        return len(self.views) - 1

    def accessor(self, array: NDArray[np.generic], kind: str, target: int | None = gl.ARRAY_BUFFER) -> int:
        """Add ``array`` (N,) or (N, C) as float32 (or uint32 indices) and return its accessor index."""
        if array.dtype.kind in "iu":
            arr = np.ascontiguousarray(array, dtype=np.uint32)
            component = gl.UNSIGNED_INT
        else:
            arr = np.ascontiguousarray(array, dtype=np.float32)
            component = gl.FLOAT
        flat = arr.reshape(arr.shape[0], -1)
        cast = (lambda v: int(v)) if component == gl.UNSIGNED_INT else (lambda v: float(v))
        view = self._view(arr.tobytes(), target)
        self.accessors.append(gl.Accessor(bufferView=view, componentType=component, count=int(arr.shape[0]),
                                          type=kind, min=[cast(v) for v in flat.min(axis=0)],
                                          max=[cast(v) for v in flat.max(axis=0)]))
        return len(self.accessors) - 1

    def image(self, payload: bytes) -> int:
        """Add an encoded image and return its buffer view index."""
        return self._view(payload, None)


def animation_times_s(result: VideoResult, frames: tuple[int, ...]) -> NDArray[np.float64]:
    """Key times (s) of ``frames`` on the exports' clock (:func:`export_times_s`), strictly increasing."""
    clock = export_times_s(result.video)
    # np.interp is exact on analysed frames and also places a frame between two analysed ones
    out = np.maximum(np.interp(np.asarray(frames, dtype=np.float64), result.video.frame_indices, clock), 0.0)
    for k in range(1, out.size):
        out[k] = max(out[k], out[k - 1] + _MIN_KEY_STEP_S)
    return out


def _quaternions_xyzw(direction_gltf: NDArray[np.float64], angles_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """(A, 4) unit quaternions (x, y, z, w) about ``direction_gltf``, sign-continuous from key to key."""
    half = 0.5 * angles_rad
    q = np.concatenate([np.sin(half)[:, None] * direction_gltf[None], np.cos(half)[:, None]], axis=1)
    for k in range(1, len(q)):
        if float(np.dot(q[k], q[k - 1])) < 0:
            q[k] = -q[k]
    return q


def _jpeg(rgb: NDArray[np.uint8]) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("JPEG encoding of a texture frame failed")
    return buf.tobytes()


class _SceneBuilder:
    """The glTF document being assembled (nodes, meshes, materials, textures, animation)."""

    def __init__(self) -> None:
        self.bin = _BinaryBuilder()
        self.doc = gl.GLTF2(asset=gl.Asset(generator="arti3d", version="2.0"), scene=0, extensionsUsed=[_UNLIT])
        self.doc.samplers = [gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR, wrapS=gl.CLAMP_TO_EDGE,
                                        wrapT=gl.CLAMP_TO_EDGE)]
        self.textures: dict[int, int] = {}
        self.anim = gl.Animation(name="articulation", samplers=[], channels=[])

    def material(self, name: str, rgb: tuple[int, int, int] = (255, 255, 255), texture: int | None = None) -> int:
        pbr = gl.PbrMetallicRoughness(baseColorFactor=[c / 255.0 for c in rgb] + [1.0], metallicFactor=0.0,
                                      roughnessFactor=1.0,
                                      baseColorTexture=None if texture is None else gl.TextureInfo(index=texture))
        self.doc.materials.append(gl.Material(name=name, pbrMetallicRoughness=pbr, doubleSided=True,
                                              extensions={_UNLIT: {}}))
        return len(self.doc.materials) - 1

    def image_texture(self, name: str, rgb: NDArray[np.uint8]) -> int:
        """Embed ``rgb`` as a JPEG image and return the index of a texture showing it."""
        view = self.bin.image(_jpeg(rgb))
        self.doc.images.append(gl.Image(bufferView=view, mimeType=gl.IMAGEJPEG, name=name))
        self.doc.textures.append(gl.Texture(source=len(self.doc.images) - 1, sampler=0))
        return len(self.doc.textures) - 1

    def texture(self, position: int, frames: FrameProvider) -> int:
        """Texture index of the frame at ``position`` (embedded once)."""
        if position not in self.textures:
            self.textures[position] = self.image_texture(f"frame_{position}", frames(position))
        return self.textures[position]

    def mesh(self, name: str, positions: NDArray[np.float64], material: int, *, uv: NDArray[np.float64] | None = None,
             triangles: NDArray[np.int64] | None = None) -> int:
        """A one-primitive mesh: triangles when ``triangles`` is given, else a line strip of ``positions``."""
        attrs = gl.Attributes(POSITION=self.bin.accessor(positions, gl.VEC3))
        if uv is not None:
            attrs.TEXCOORD_0 = self.bin.accessor(uv, gl.VEC2)
        if triangles is not None:
            prim = gl.Primitive(attributes=attrs, material=material, mode=gl.TRIANGLES,
                                indices=self.bin.accessor(triangles.reshape(-1), gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER))
        else:
            prim = gl.Primitive(attributes=attrs, material=material, mode=gl.LINE_STRIP)
        self.doc.meshes.append(gl.Mesh(name=name, primitives=[prim]))
        return len(self.doc.meshes) - 1

    def node(self, node: gl.Node) -> int:
        self.doc.nodes.append(node)
        return len(self.doc.nodes) - 1

    def channel(self, node: int, path: str, times_s: NDArray[np.float64], values: NDArray[np.float64]) -> None:
        kind = gl.VEC4 if values.shape[1] == 4 else gl.VEC3
        sampler = gl.AnimationSampler(input=self.bin.accessor(times_s, gl.SCALAR, None),
                                      output=self.bin.accessor(values, kind, None), interpolation=gl.ANIM_LINEAR)
        self.anim.samplers.append(sampler)
        self.anim.channels.append(gl.AnimationChannel(sampler=len(self.anim.samplers) - 1,
                                                      target=gl.AnimationChannelTarget(node=node, path=path)))

    def finish(self, root_nodes: list[int]) -> gl.GLTF2:
        self.doc.scenes = [gl.Scene(name="arti3d", nodes=root_nodes)]
        if self.anim.channels:
            self.doc.animations = [self.anim]
        self.doc.bufferViews = self.bin.views
        self.doc.accessors = self.bin.accessors
        blob = bytes(self.bin.data) + b"\x00" * (-len(self.bin.data) % 4)
        self.doc.buffers = [gl.Buffer(byteLength=len(blob))]
        self.doc.set_binary_blob(blob)
        return self.doc


def _add_part(sb: _SceneBuilder, result: VideoResult, part: PartModel, frames: FrameProvider) -> list[int]:
    """Nodes (part, axis) of one articulation, with its animation channel."""
    art = part.articulation
    tex = sb.texture(part.texture_position, frames)
    pivot = camera_to_gltf(part.pivot_m)
    local = camera_to_gltf(part.vertices_m) - pivot
    mesh = sb.mesh(f"part_{art.track_id}", local, sb.material(f"part_{art.track_id}", texture=tex),
                   uv=part.uv, triangles=part.triangles)
    times = animation_times_s(result, art.frames)
    direction = camera_to_gltf(art.axis.d)
    if art.kind == "rotation":
        values = _quaternions_xyzw(direction, art.angles_rad)
        node = gl.Node(name=f"part_{art.track_id}", mesh=mesh, translation=pivot.tolist(),
                       rotation=values[0].tolist())
        path = gl.ROTATION
    else:
        values = pivot[None] + np.asarray(art.values_deg_or_m, dtype=np.float64)[:, None] * direction[None]
        node = gl.Node(name=f"part_{art.track_id}", mesh=mesh, translation=values[0].tolist())
        path = gl.TRANSLATION
    part_node = sb.node(node)
    sb.channel(part_node, path, times, values)
    axis_mesh = sb.mesh(f"axis_{art.track_id}", camera_to_gltf(part.axis_segment_m()),
                        sb.material(f"axis_{art.track_id}", KIND_RGB[art.kind]))
    return [part_node, sb.node(gl.Node(name=f"axis_{art.track_id}", mesh=axis_mesh))]


def build_gltf(result: VideoResult, parts: list[PartModel], frames: FrameProvider) -> gl.GLTF2:
    """The glTF document for ``parts`` (at least one) of ``result``."""
    sb = _SceneBuilder()
    cam = result.camera
    sb.doc.cameras = [gl.Camera(type=gl.PERSPECTIVE, name="video_camera", perspective=gl.Perspective(
        yfov=float(2.0 * np.arctan(cam.height / (2.0 * cam.fy))), aspectRatio=cam.width / cam.height,
        znear=0.01, zfar=1000.0))]
    roots = [sb.node(gl.Node(name="camera", camera=0))]
    depth = max(1.0, 1.25 * max(p.max_depth_m for p in parts))
    quad, quad_uv = backdrop_quad(cam, depth)
    bg_position, bg_rgb = backdrop_image(parts, frames)
    bg_mat = sb.material("background", texture=sb.image_texture(f"background_{bg_position}", bg_rgb))
    bg = sb.mesh("background", camera_to_gltf(quad), bg_mat, uv=quad_uv,
                 triangles=np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64))
    roots.append(sb.node(gl.Node(name="background", mesh=bg)))
    for part in parts:
        roots.extend(_add_part(sb, result, part, frames))
    room = gl.Node(name="room", children=roots, rotation=level_rotation_xyzw(world_up(result)).tolist())
    return sb.finish([sb.node(room)])


def level_rotation_xyzw(up: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """The ``room`` node's rotation (unit quaternion x, y, z, w): from the camera's glTF frame to the level one of
    the room's up direction ``up`` (camera frame; None: the identity), i.e. ``camera_to_level`` in glTF axes. It
    takes the up direction to glTF's +Y."""
    if up is None:
        return np.array([0.0, 0.0, 0.0, 1.0])
    matrix = camera_to_gltf(camera_to_level(camera_to_gltf(np.eye(3)), up)).T  # columns: images of the axes
    rvec, _ = cv2.Rodrigues(matrix)
    angle = float(np.linalg.norm(rvec))
    if angle < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    return _quaternions_xyzw(np.asarray(rvec, dtype=np.float64).reshape(3) / angle, np.array([angle]))[0]


def write_glb(result: VideoResult, outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write ``outdir/articulation.glb`` atomically; ``[]`` (logged) when no articulation can be shown."""
    if not result.articulations:
        _LOG.info("%s: skipped, the result has no articulation", GLB_NAME)
        return []
    parts = [p for p in (build_part_model(result, a) for a in result.articulations) if p is not None]
    if not parts:
        _LOG.warning("%s: skipped, no articulation's part could be built in 3D", GLB_NAME)
        return []
    doc = build_gltf(result, parts, frames)
    path = Path(outdir) / GLB_NAME
    with atomic_write(path) as tmp:
        if not doc.save_binary(str(tmp)):
            raise OSError(f"{path}: pygltflib could not write the file")
    return [path]
