"""Analytic renderer of textured planar polygons. Frame: OpenCV camera frame, metres; pixel centres.

Every scene element is a planar polygon with a texture frame (origin, u and v axes in its plane). A
polygon is clipped against the near plane, rasterised by pixel centres (``polygon_to_mask``), and its
depth at every pixel is the exact ray/plane intersection z = d / (n . K^-1 [u, v, 1]); a per-pixel
z-buffer keeps the nearest polygon. Its texture is mapped through the plane's homography
(``cv2.warpPerspective``) from a mip level chosen by the polygon's texel footprint. So depth, visible
and amodal masks and planes are exact; shading is applied afterwards from the per-pixel normal and
depth (:func:`shade`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import polygon_to_mask
from arti3d.synth.textures import Texture

__all__ = ["Light", "MipTexture", "RenderBuffers", "Surface", "clip_near", "render_surfaces", "shade", "transform"]

Z_NEAR_M = 0.02


@dataclass(frozen=True, slots=True)
class Surface:
    """A textured planar polygon.

    Attributes:
        vertices: (K, 3) polygon corners in metres, in order, all in one plane.
        origin: (3,) texture origin on the plane.
        u_axis: (3,) unit texture u direction (image columns), in the plane.
        v_axis: (3,) unit texture v direction (image rows), in the plane.
        texture: index into the texture list.
        tint: (3,) RGB multiplier of the texture (255 = unchanged).
        label: what the polygon belongs to (see ``arti3d.synth.shapes`` LABEL_*).
        gloss: specular strength in [0, 1].
    """

    vertices: NDArray[np.float64]
    origin: NDArray[np.float64]
    u_axis: NDArray[np.float64]
    v_axis: NDArray[np.float64]
    texture: int
    tint: NDArray[np.float64]
    label: int
    gloss: float = 0.0

    @property
    def normal(self) -> NDArray[np.float64]:
        """Unit normal u x v (right-handed with the texture axes)."""
        return _unit_cross(self.u_axis, self.v_axis)


def _unit_cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    return n / math.sqrt(float(n @ n))


def transform(surface: Surface, rot: NDArray[np.float64], trans: NDArray[np.float64]) -> Surface:
    """The surface moved by X' = R X + t."""
    return Surface(surface.vertices @ rot.T + trans, rot @ surface.origin + trans, rot @ surface.u_axis,
                   rot @ surface.v_axis, surface.texture, surface.tint, surface.label, surface.gloss)


def clip_near(vertices: NDArray[np.float64], z_near: float = Z_NEAR_M) -> NDArray[np.float64]:
    """Sutherland-Hodgman clip of a camera-frame polygon (K, 3) to z >= ``z_near``; (M, 3), maybe empty."""
    inside = vertices[:, 2] >= z_near
    if inside.all():
        return vertices
    if not inside.any():
        return vertices[:0]
    out: list[NDArray[np.float64]] = []
    k = len(vertices)
    for i in range(k):
        a, b = vertices[i], vertices[(i + 1) % k]
        ia, ib = a[2] >= z_near, b[2] >= z_near
        if ia:
            out.append(a)
        if ia != ib:
            t = (z_near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.asarray(out)


class MipTexture:
    """A texture with its mip pyramid (each level half the size of the previous)."""

    def __init__(self, texture: Texture) -> None:
        self.texture = texture
        levels = [np.ascontiguousarray(texture.image)]
        while min(levels[-1].shape[:2]) >= 16:
            levels.append(cast("NDArray[np.uint8]", cv2.pyrDown(
                levels[-1], borderType=cv2.BORDER_WRAP if texture.wrap else cv2.BORDER_REFLECT)))
        self.levels = levels
        self.border = cv2.BORDER_WRAP if texture.wrap else cv2.BORDER_REFLECT_101
        self.texel_m = texture.tile_m / texture.image.shape[1]
        self._tinted: dict[tuple[float, float, float], list[NDArray[np.uint8]]] = {}

    def tinted(self, tint: NDArray[np.float64]) -> list[NDArray[np.uint8]]:
        """The pyramid multiplied by ``tint`` / 255 (cached per tint)."""
        key = (float(tint[0]), float(tint[1]), float(tint[2]))
        if key == (255.0, 255.0, 255.0):
            return self.levels
        if key not in self._tinted:
            gain = np.asarray(key, np.float32) / 255.0
            self._tinted[key] = [np.clip(lv.astype(np.float32) * gain, 0, 255).astype(np.uint8) for lv in self.levels]
        return self._tinted[key]


@dataclass(slots=True)
class RenderBuffers:
    """Output of :func:`render_surfaces`.

    Attributes:
        albedo: (H, W, 3) uint8 tinted texture colour (before shading).
        depth_m: (H, W) float32 z-depth of the nearest surface (inf where there is none).
        index: (H, W) int32 index of the visible surface (-1 where there is none).
        normals: (S, 3) camera-frame unit normals of the surfaces, oriented towards the camera.
        gloss: (S,) specular strength of the surfaces.
        offsets: (S,) plane offsets d of the surfaces (n . X = d with n away from the camera), metres.
        glossy: (surface index, ROI (x0, y0, x1, y1)) of every drawn surface with gloss > 0.
    """

    albedo: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    index: NDArray[np.int32]
    normals: NDArray[np.float64]
    gloss: NDArray[np.float64]
    offsets: NDArray[np.float64]
    glossy: list[tuple[int, tuple[int, int, int, int]]]


def _roi(uv: NDArray[np.float64], width: int, height: int) -> tuple[int, int, int, int] | None:
    x0 = max(0, int(math.floor(uv[:, 0].min())))
    y0 = max(0, int(math.floor(uv[:, 1].min())))
    x1 = min(width, int(math.ceil(uv[:, 0].max())) + 1)
    y1 = min(height, int(math.ceil(uv[:, 1].max())) + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


def _warp(tex: MipTexture, surface: Surface, camera: Camera, roi: tuple[int, int, int, int],
          plane_d: float, normal: NDArray[np.float64]) -> NDArray[np.uint8]:
    x0, y0, x1, y1 = roi
    # Texel footprint in pixels at the ROI centre picks the mip level.
    cu, cv = (x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0
    ray = np.array([(cu - camera.cx) / camera.fx, (cv - camera.cy) / camera.fy, 1.0])
    denom = float(ray @ normal)
    z = plane_d / denom if denom > 1e-9 else 1e3
    footprint_px = camera.fx * tex.texel_m / max(z, 1e-3) * max(abs(denom) / np.linalg.norm(ray), 0.2)
    level = int(np.clip(math.floor(-math.log2(max(footprint_px, 1e-6))), 0, len(tex.levels) - 1))
    img = tex.tinted(surface.tint)[level]
    m = tex.texel_m * (2 ** level)
    cols = np.stack([surface.u_axis * m, surface.v_axis * m, surface.origin], axis=1)
    hom = camera.K @ cols
    shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    return cast("NDArray[np.uint8]", cv2.warpPerspective(img, shift @ hom, (x1 - x0, y1 - y0),
                                                         flags=cv2.INTER_LINEAR, borderMode=tex.border))


def _project(camera: Camera, pts: NDArray[np.float64]) -> NDArray[np.float64]:
    z = pts[:, 2]
    return np.stack([camera.fx * pts[:, 0] / z + camera.cx, camera.fy * pts[:, 1] / z + camera.cy], axis=1)


def _coverage(local_uv: NDArray[np.float64], height: int, width: int, exact: bool) -> NDArray[np.bool_]:
    """Pixels of a (height, width) box whose centres the polygon covers."""
    if exact:
        return polygon_to_mask(local_uv, height, width)
    # OpenCV's scanline fill (1/16 px vertices) is 3x faster and within half a pixel of exact.
    cover8 = np.zeros((height, width), np.uint8)
    cv2.fillPoly(cover8, [np.round(local_uv * 16.0).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
    return cover8.view(bool)


def _paint(albedo: NDArray[np.uint8], win: NDArray[np.bool_], roi: tuple[int, int, int, int], tex: MipTexture,
           surface: Surface, camera: Camera, d: float, n: NDArray[np.float64]) -> None:
    """Texture the pixels ``win`` of ``roi``, warping only the bounding box of those pixels."""
    x0, y0 = roi[0], roi[1]
    rows = np.flatnonzero(win.any(axis=1))
    cols = np.flatnonzero(win.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    sub = (x0 + c0, y0 + r0, x0 + c1, y0 + r1)
    warped = _warp(tex, surface, camera, sub, d, n)
    np.copyto(albedo[sub[1]:sub[3], sub[0]:sub[2]], warped, where=win[r0:r1, c0:c1, None])


def render_surfaces(surfaces: list[Surface], textures: list[MipTexture], camera: Camera,
                    exact_labels: frozenset[int] = frozenset(), textured: bool = True) -> RenderBuffers:
    """Z-buffer render of camera-frame surfaces with the pinhole ``camera``.

    Surfaces are drawn nearest first, and one whose nearest point lies behind everything already drawn
    in its bounding box is skipped, so hidden carcass parts cost little. Surfaces whose label is in
    ``exact_labels`` are rasterised exactly by pixel centres (``polygon_to_mask``), the others with
    OpenCV's fill (within half a pixel). ``textured=False`` skips the texture mapping (albedo stays 0).
    """
    w, h = camera.width, camera.height
    depth = np.full((h, w), np.inf, np.float32)
    index = np.full((h, w), -1, np.int32)
    albedo = np.zeros((h, w, 3), np.uint8)
    xs = ((np.arange(w) - camera.cx) / camera.fx).astype(np.float32)
    ys = ((np.arange(h) - camera.cy) / camera.fy).astype(np.float32)
    count = len(surfaces)
    normals = np.zeros((count, 3))
    gloss = np.zeros(count)
    offsets = np.zeros(count)
    glossy: list[tuple[int, tuple[int, int, int, int]]] = []
    clipped = [clip_near(s.vertices) for s in surfaces]
    zmin = [float(p[:, 2].min()) if len(p) >= 3 else math.inf for p in clipped]
    for i in sorted(range(count), key=zmin.__getitem__):
        s = surfaces[i]
        n = s.normal
        d = float(n @ s.origin)
        if d < 0:
            n, d = -n, -d
        normals[i] = -n  # towards the camera
        offsets[i] = d
        gloss[i] = s.gloss
        poly = clipped[i]
        if d < 1e-9 or len(poly) < 3:
            continue  # seen edge-on through the camera centre, or behind it
        uv = _project(camera, poly)
        roi = _roi(uv, w, h)
        if roi is None:
            continue
        x0, y0, x1, y1 = roi
        depth_roi = depth[y0:y1, x0:x1]
        if zmin[i] >= float(depth_roi.max()):
            continue
        cover = _coverage(uv - np.array([x0, y0]), y1 - y0, x1 - x0, s.label in exact_labels)
        denom = np.float32(n[0]) * xs[None, x0:x1] + np.float32(n[1]) * ys[y0:y1, None] + np.float32(n[2])
        z = np.float32(d) / np.maximum(denom, np.float32(1e-9))
        win = cover & (z < depth_roi)
        if not win.any():
            continue
        np.copyto(depth_roi, z, where=win)
        np.copyto(index[y0:y1, x0:x1], np.int32(i), where=win)
        if textured:
            _paint(albedo, win, roi, textures[s.texture], s, camera, d, n)
        if s.gloss > 0:
            glossy.append((i, roi))
    return RenderBuffers(albedo=albedo, depth_m=depth, index=index, normals=normals, gloss=gloss, offsets=offsets,
                 glossy=glossy)


@dataclass(frozen=True, slots=True)
class Light:
    """Scene lighting in the camera frame.

    Attributes:
        position_m: (3,) point light position.
        intensity: diffuse strength of the point light at 1 m.
        ambient: ambient level.
        color: (3,) RGB colour of the light (white balance).
        falloff_m: distance at which the point light has dropped to half.
        sun_dir: (3,) unit direction the window/sun light travels in (camera frame).
        sun_intensity: strength of that directional light (0 = none).
        occluders: soft shadows: (centre (3,), radius m, strength) blobs that darken nearby surfaces
            (a person's torso and feet), applied where ``receivers`` is True.
        room_ao: corner darkening of the room, (R_wc, t_wc, (x0, x1) side walls, radius m, strength):
            1 - s exp(-(height + distance to the nearest wall) / r), from each pixel's world point.
    """

    position_m: NDArray[np.float64]
    intensity: float
    ambient: float
    color: NDArray[np.float64]
    falloff_m: float
    sun_dir: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    sun_intensity: float = 0.0
    occluders: tuple[tuple[NDArray[np.float64], float, float], ...] = ()
    room_ao: tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float], float, float] | None = None


def _dist2(gx: NDArray[np.float32], gy: NDArray[np.float32], z: NDArray[np.float32],
           point: NDArray[np.float64]) -> NDArray[np.float32]:
    """Squared distance from each pixel's 3D point z (x, y, 1) to ``point``, computed in place."""
    tmp = gx * z
    tmp -= np.float32(point[0])
    out = tmp * tmp
    np.multiply(gy, z, out=tmp)
    tmp -= np.float32(point[1])
    tmp *= tmp
    out += tmp
    np.subtract(z, np.float32(point[2]), out=tmp)
    tmp *= tmp
    out += tmp
    return out


def _room_corner_factor(gx: NDArray[np.float32], gy: NDArray[np.float32], z: NDArray[np.float32],
                        room_ao: tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float], float, float]
                        ) -> NDArray[np.float32]:
    """1 - s exp(-(height + distance to the nearest wall) / r) from each pixel's world point."""
    rot, trans, (wx0, wx1), radius, strength = room_ao
    world = []
    for row in range(3):  # X_w = R_wc (z (x, y, 1)) + t_wc, one row of R_wc per coordinate
        coord = np.float32(rot[row, 0]) * gx + np.float32(rot[row, 1]) * gy + np.float32(rot[row, 2])
        coord = coord * z
        coord += np.float32(trans[row])
        world.append(coord)
    wall = np.minimum(np.minimum(world[0] - np.float32(wx0), np.float32(wx1) - world[0]), world[2])
    np.maximum(wall, 0.0, out=wall)
    wall += np.maximum(world[1], 0.0)
    wall *= np.float32(-1.0 / radius)
    np.exp(wall, out=wall)
    wall *= np.float32(-strength)
    wall += 1.0
    return wall


def _add_highlights(out: NDArray[np.float32], frame: RenderBuffers, light: Light, gx: NDArray[np.float32],
                    gy: NDArray[np.float32], atten: NDArray[np.float32]) -> None:
    """Add each glossy surface's mirror highlight (r . L')^24 inside its box, on its own pixels."""
    lpos = light.position_m
    for i, (x0, y0, x1, y1) in frame.glossy:
        n = frame.normals[i]
        mirror = lpos - 2.0 * (n @ lpos + frame.offsets[i]) * n
        mirror /= np.linalg.norm(mirror)
        rx, ry = gx[:, x0:x1], gy[y0:y1]
        c = np.clip((np.float32(mirror[0]) * rx + np.float32(mirror[1]) * ry + np.float32(mirror[2])) /
                    np.sqrt(rx * rx + ry * ry + 1.0), 0.0, 1.0)
        c3 = c * c * c
        c12 = (c3 * c3) ** 2
        spec = c12 * c12 * np.float32(frame.gloss[i] * light.intensity) * atten[y0:y1, x0:x1]
        spec *= frame.index[y0:y1, x0:x1] == i
        out[y0:y1, x0:x1] += spec[..., None]


def shade(frame: RenderBuffers, camera: Camera, light: Light,
          receivers: NDArray[np.bool_] | None = None) -> NDArray[np.float32]:
    """Lambert + mirror-highlight shading of a rendered frame: (H, W, 3) float32 linear RGB (about [0, 1]).

    For a planar surface with unit normal n towards the camera and offset d, n . (L - X) = n . L + d at
    every point X of it, so the Lambert numerator is one number per surface; only the distance to the
    light varies per pixel. The highlight of a glossy surface is (r . L')^24 along the pixel ray r, with
    L' the light mirrored in the surface's plane. Soft shadow blobs darken pixels where ``receivers``.
    """
    valid = frame.index >= 0
    idx = frame.index  # -1 selects the extra last row of the per-surface tables
    ns = frame.normals
    numer = np.zeros(len(ns) + 1, np.float32)
    numer[:-1] = (ns @ light.position_m + frame.offsets).astype(np.float32)
    z = frame.depth_m.copy()
    z[~valid] = 10.0
    gx = ((np.arange(camera.width, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx))[None, :]
    gy = ((np.arange(camera.height, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fy))[:, None]
    dist2 = _dist2(gx, gy, z, light.position_m)
    atten = dist2 * np.float32(1.0 / light.falloff_m ** 2)
    atten += 1.0
    np.reciprocal(atten, out=atten)
    lam = numer[idx]
    lam /= np.sqrt(dist2)
    np.clip(lam, 0.0, 1.0, out=lam)
    lam *= atten
    lam *= np.float32(light.intensity / 255.0)
    if light.sun_intensity > 0:
        sun = np.zeros(len(ns) + 1, np.float32)
        sun[:-1] = np.clip(ns @ -light.sun_dir, 0.0, None) * (light.sun_intensity / 255.0)
        lam += sun[idx]
    lam += np.float32(light.ambient / 255.0)
    for centre, radius, strength in light.occluders:
        # Soft shadow blob: 1 - s exp(-|X - c|^2 / r^2) with X the pixel's 3D point.
        blob = _dist2(gx, gy, z, centre)
        blob *= np.float32(-1.0 / radius ** 2)
        np.exp(blob, out=blob)
        blob *= np.float32(-strength)
        blob += 1.0
        if receivers is not None:
            blob[~receivers] = 1.0
        lam *= blob
    if light.room_ao is not None:
        lam *= _room_corner_factor(gx, gy, z, light.room_ao)
    lam[~valid] = 0.0
    out = frame.albedo.astype(np.float32)
    out *= lam[..., None]
    _add_highlights(out, frame, light, gx, gy, atten)
    out *= light.color.astype(np.float32)
    return out
