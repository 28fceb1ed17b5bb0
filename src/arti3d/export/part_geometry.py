"""3D geometry shared by the 3D exporters (glTF, URDF, HTML viewer). Frame: OpenCV camera frame, metres.

See ``arti3d.conventions``. An :class:`Articulation` describes the part in its *reference state* (the part's
plane equals ``Articulation.plane``); frame ``frames[j]`` shows it moved by the rigid transform
:func:`state_transforms` ``[j]`` (rotation by ``angle_deg[j]`` about the axis, or translation by
``displacement_m[j]`` along it).

:func:`build_part_model` turns one articulation into a textured polygon: the outline of the part's mask in one
*texture frame* (the reference frame when it has a detection), lifted onto the part's plane *in that frame's
state* and moved back to the reference state. The texture coordinates are the outline's pixel positions in the
texture frame, so the mesh shows the part as the video saw it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from arti3d.export.frames import FrameProvider
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import polygon_to_mask, simplified_outline
from arti3d.geometry.motion import rotation_4x4, translation_4x4
from arti3d.geometry.plane import Plane, lift_pixels_to_plane
from arti3d.results import Articulation, FrameDetection, VideoResult

__all__ = [
    "PartModel",
    "backdrop_image",
    "backdrop_quad",
    "build_part_model",
    "state_transforms",
    "world_up",
    "transform_points",
    "triangulate_polygon",
]

_LOG = logging.getLogger(__name__)

#: Most vertices kept in a part outline (ear clipping is quadratic; a door needs a handful).
MAX_OUTLINE_VERTICES = 64
#: The part's outline is grown by this much before it is painted out of the backdrop (JPEG/edge bleed).
BACKDROP_CUT_MARGIN_PX = 3


@dataclass(frozen=True, slots=True, kw_only=True)
class PartModel:
    """The articulated part of one articulation as a textured polygon in its reference state.

    Attributes:
        articulation: the articulation it belongs to.
        texture_position: position (in ``video.frame_indices``) of the frame the texture comes from.
        outline_px: (K, 2) outline in the texture frame's pixels (u, v).
        vertices_m: (K, 3) the outline lifted to 3D, reference state, camera frame, metres.
        triangles: (T, 3) vertex indices of a triangulation of the outline.
        uv: (K, 2) texture coordinates in [0, 1] (glTF / OBJ-with-top-left origin: u right, v down).
        pivot_m: (3,) a point on the axis (closest to the part's centroid), camera frame, metres.
        transforms: (F, 4, 4) per articulation frame, reference state -> that frame's state.
    """

    articulation: Articulation
    texture_position: int
    outline_px: NDArray[np.float64]
    vertices_m: NDArray[np.float64]
    triangles: NDArray[np.int64]
    uv: NDArray[np.float64]
    pivot_m: NDArray[np.float64]
    transforms: NDArray[np.float64]

    def vertices_at(self, j: int) -> NDArray[np.float64]:
        """(K, 3) vertices in the state of articulation frame ``j`` (index into ``articulation.frames``)."""
        return transform_points(self.transforms[j], self.vertices_m)

    def axis_segment_m(self) -> NDArray[np.float64]:
        """(2, 3) a drawable piece of the axis, camera frame, metres.

        Rotation: the axis over the part's extent along it, 15 % longer at each end. Translation: from the
        part's centroid along the direction, as long as the observed travel (at least half the part's size).
        """
        art = self.articulation
        d = art.axis.d
        if art.kind == "rotation":
            s = (self.vertices_m - self.pivot_m) @ d
            lo, hi = float(s.min()), float(s.max())
            pad = 0.15 * max(hi - lo, 1e-3)
            return np.stack([self.pivot_m + (lo - pad) * d, self.pivot_m + (hi + pad) * d])
        c = self.vertices_m.mean(axis=0)
        size = float(np.max(np.linalg.norm(self.vertices_m - c, axis=1)))
        travel = float(np.ptp(np.asarray(art.values_deg_or_m, dtype=np.float64)))
        return np.stack([c, c + max(travel, 0.5 * size, 1e-3) * d])

    @property
    def max_depth_m(self) -> float:
        """Largest camera-frame depth z of any vertex over all observed states."""
        pts = np.einsum("fij,kj->fki", self.transforms[:, :3, :3], self.vertices_m) + self.transforms[:, None, :3, 3]
        return float(np.max(pts[..., 2]))


def state_transforms(art: Articulation) -> NDArray[np.float64]:
    """(F, 4, 4) rigid transforms mapping the reference state to the state at each of ``art.frames``."""
    if art.kind == "rotation":
        return rotation_4x4(art.axis.p, art.axis.d, art.angles_rad)
    return translation_4x4(art.axis.d, np.asarray(art.values_deg_or_m, dtype=np.float64))


def transform_points(T: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:  # noqa: N803 - a 4x4 transform
    """Apply a (4, 4) transform to points (N, 3)."""
    t = np.asarray(T, dtype=np.float64)
    return np.asarray(points, dtype=np.float64) @ t[:3, :3].T + t[:3, 3]


def _track_detections(result: VideoResult, art: Articulation) -> dict[int, FrameDetection]:
    """Frame index -> the articulation's track's detection in that frame."""
    pos_of = {f: i for i, f in enumerate(result.video.frame_indices)}
    out: dict[int, FrameDetection] = {}
    for track in result.tracks:
        if track.track_id != art.track_id:
            continue
        for frame, det_idx in zip(track.frames, track.detection_indices, strict=True):
            pos = pos_of.get(frame)
            if pos is not None and det_idx < len(result.detections[pos]):
                out[frame] = result.detections[pos][det_idx]
    return out


def _outline_px(det: FrameDetection, camera: Camera) -> NDArray[np.float64]:
    """The detection's outer mask outline (simplified), or its box when it has no mask of the camera's size."""
    if det.mask is not None and (det.mask.height, det.mask.width) != (camera.height, camera.width):
        _LOG.warning("frame %d: mask size %dx%d is not the camera's %dx%d; using the box as the part's outline",
                     det.frame_index, det.mask.width, det.mask.height, camera.width, camera.height)
    elif det.mask is not None:
        simple = simplified_outline(det.mask.decode(), 0.75, MAX_OUTLINE_VERTICES)
        if simple is not None:
            return simple
    x1, y1, x2, y2 = det.box_xyxy_px
    return np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2]], dtype=np.float64)


def _pick_texture_frame(art: Articulation, dets: dict[int, FrameDetection]) -> int | None:
    """The reference frame if it has a detection, else the frame whose detection scores highest."""
    if art.reference_frame in dets and art.reference_frame in art.frames:
        return art.reference_frame
    candidates = [f for f in art.frames if f in dets]
    if not candidates:
        return None
    return max(candidates, key=lambda f: (dets[f].score, -f))


def build_part_model(result: VideoResult, art: Articulation) -> PartModel | None:
    """The part of ``art`` as a textured polygon, or None (logged) when it cannot be built.

    The outline is the track's detection's (at the reference frame if it has one, else at its best-scoring
    frame), or the articulation's own ``part_outline_px`` for a track without detections (motion tracks).
    It cannot be built when there is neither, or when
    fewer than three outline points lift onto the part's plane in front of the camera.
    """
    dets = _track_detections(result, art)
    frame = _pick_texture_frame(art, dets)
    outline = None if frame is None else _outline_px(dets[frame], result.camera)
    if frame is None and art.part_outline_px is not None and art.reference_frame in art.frames \
            and art.reference_frame in result.video.frame_indices:  # a motion track: its recorded outline
        frame, outline = art.reference_frame, np.asarray(art.part_outline_px, dtype=np.float64)
    if frame is None or outline is None:
        _LOG.warning("articulation of track %d: no detection of its track on its frames; no 3D part", art.track_id)
        return None
    transforms = state_transforms(art)
    j = art.frames.index(frame)
    T_f = transforms[j]  # noqa: N806 - transform name
    ref = art.plane
    plane_f = Plane.from_point_normal(transform_points(T_f, ref.n[None] * ref.offset_m)[0], T_f[:3, :3] @ ref.n)
    pts_f = lift_pixels_to_plane(outline, plane_f, result.camera)
    ok = np.all(np.isfinite(pts_f), axis=1)
    if int(ok.sum()) < 3:
        _LOG.warning("articulation of track %d: the part's outline does not lift onto its plane; no 3D part",
                     art.track_id)
        return None
    outline, pts_f = outline[ok], pts_f[ok]
    vertices = transform_points(np.linalg.inv(T_f), pts_f)
    pivot = art.axis.closest_point_to(vertices.mean(axis=0))
    w, h = result.camera.width, result.camera.height
    uv = np.stack([(outline[:, 0] + 0.5) / w, (outline[:, 1] + 0.5) / h], axis=1)
    return PartModel(articulation=art, texture_position=result.video.frame_indices.index(frame),
                     outline_px=outline, vertices_m=vertices, triangles=triangulate_polygon(outline),
                     uv=np.clip(uv, 0.0, 1.0), pivot_m=pivot, transforms=transforms)


def backdrop_quad(camera: Camera, depth_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The whole image as a camera-facing quad at depth ``depth_m``: vertices (4, 3) and uv (4, 2).

    Corners in the order top-left, top-right, bottom-right, bottom-left of the image (pixel edges
    (-0.5, -0.5) to (W - 0.5, H - 0.5)); triangles ``[[0, 1, 2], [0, 2, 3]]``.
    """
    w, h = camera.width, camera.height
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    verts = camera.unproject(corners, np.full(4, float(depth_m)))
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return verts, uv


def backdrop_image(parts: list[PartModel], frames: FrameProvider) -> tuple[int, NDArray[np.uint8]]:
    """The backdrop's texture: (position, RGB) of the first part's texture frame with the parts painted out.

    The parts outlined in that frame are removed (their outline grown by :data:`BACKDROP_CUT_MARGIN_PX` and
    filled by OpenCV's Telea inpainting), so the backdrop does not show a second, static copy of the part.
    """
    position = parts[0].texture_position
    rgb = np.ascontiguousarray(frames(position), dtype=np.uint8)
    h, w = rgb.shape[:2]
    cut = np.zeros((h, w), dtype=bool)
    for part in parts:
        if part.texture_position == position:
            cut |= polygon_to_mask(part.outline_px, h, w)
    if not cut.any():
        return position, rgb
    size = 2 * BACKDROP_CUT_MARGIN_PX + 1
    grown = cv2.dilate(cut.astype(np.uint8), np.ones((size, size), np.uint8))
    return position, cast("NDArray[np.uint8]", cv2.inpaint(rgb, grown, 5, cv2.INPAINT_TELEA))


def _signed_area(poly: NDArray[np.float64]) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _cross(o: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _is_ear(poly: NDArray[np.float64], idx: list[int], k: int) -> bool:
    n = len(idx)
    a, b, c = poly[idx[(k - 1) % n]], poly[idx[k]], poly[idx[(k + 1) % n]]
    if _cross(a, b, c) <= 1e-12:
        return False
    for m in range(n):
        if m in ((k - 1) % n, k, (k + 1) % n):
            continue
        p = poly[idx[m]]
        if _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0:
            return False
    return True


def triangulate_polygon(polygon: ArrayLike) -> NDArray[np.int64]:
    """Ear-clipping triangulation (K - 2, 3) of a simple 2D polygon (K, 2), triangles counter-clockwise.

    "Counter-clockwise" is in the polygon's own (x, y) axes (positive signed area). A degenerate remainder
    (collinear or self-touching points) is closed with a fan so that K - 2 triangles are always returned.
    """
    poly = np.asarray(polygon, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ValueError(f"polygon must have shape (K, 2) with K >= 3. Got {poly.shape}")
    idx = list(range(len(poly)))
    if _signed_area(poly) < 0:
        idx.reverse()
    tris: list[tuple[int, int, int]] = []
    while len(idx) > 3:
        ear = next((k for k in range(len(idx)) if _is_ear(poly, idx, k)), None)
        if ear is None:
            break
        n = len(idx)
        tris.append((idx[(ear - 1) % n], idx[ear], idx[(ear + 1) % n]))
        del idx[ear]
    tris.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def world_up(result: VideoResult) -> NDArray[np.float64] | None:
    """The room's up direction (camera frame) the exported worlds (URDF, glTF) stand on: the most confident
    articulation's ``up_direction`` where one has it, else None (the camera taken as held level)."""
    known = [a for a in result.articulations if a.up_direction is not None]
    if not known:
        return None
    return np.asarray(max(known, key=lambda a: a.confidence).up_direction, dtype=np.float64)
