"""The articulated part of a clip and its housing, per category. Frame: the part's local frame, metres.

Local frame of a part (closed state): the panel covers x in [0, w], y in [0, h], its outer face lies in
z = 0 with the outward normal +z, its inner face in z = -t. The hinge is one of the panel's edges
("x0", "x1", "y0", "y1"); the rotation axis runs along the back (z = -t) side of that edge and is directed
so that a positive angle moves the free edge outwards (+z). A translation moves the panel along a unit
direction (+z for drawers, +-x for sliding doors). ``rot_wl, t_wl`` place the local frame in the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.motion import rotation_rt
from arti3d.results import MotionType
from arti3d.synth.housing import build_housing
from arti3d.synth.render import Surface
from arti3d.synth.shapes import LABEL_BACK, LABEL_FRONT, LABEL_PART, Sampler, box, disc, rect
from arti3d.synth.textures import Texture, TextureBank

__all__ = ["CATEGORY_SPECS", "CategorySpec", "Part", "build_part", "panel_texture"]

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, slots=True)
class CategorySpec:
    """Sizes (metres) and motion limits of one category."""

    kind: MotionType
    width_m: tuple[float, float]
    height_m: tuple[float, float]
    thickness_m: tuple[float, float]
    depth_m: tuple[float, float]
    hinges: tuple[str, ...]
    max_open: tuple[float, float]  # degrees (rotation) or fraction of the travel (translation)
    materials: tuple[str, ...]
    interior: str
    style: tuple[str, ...]
    handle: tuple[str, ...]


CATEGORY_SPECS: dict[str, CategorySpec] = {
    "door": CategorySpec("rotation", (0.75, 0.92), (1.95, 2.1), (0.035, 0.045), (1.2, 2.5), ("x0", "x1"),
                         (45, 100), ("wood", "paint", "laminate"), "paint", ("flat", "shaker"), ("lever", "knob")),
    "refrigerator": CategorySpec("rotation", (0.55, 0.85), (0.9, 1.75), (0.05, 0.07), (0.5, 0.6), ("x0", "x1"),
                                 (50, 115), ("metal", "plastic"), "plastic", ("flat",), ("bar",)),
    "cabinet": CategorySpec("rotation", (0.3, 0.6), (0.4, 0.75), (0.017, 0.022), (0.3, 0.55), ("x0", "x1"),
                            (50, 110), ("wood", "laminate", "paint"), "laminate", ("flat", "shaker"),
                            ("bar", "knob")),
    "oven": CategorySpec("rotation", (0.55, 0.6), (0.4, 0.5), (0.04, 0.06), (0.45, 0.55), ("y0",), (45, 88),
                         ("metal",), "dark", ("window",), ("bar",)),
    "dishwasher": CategorySpec("rotation", (0.55, 0.6), (0.65, 0.75), (0.03, 0.05), (0.5, 0.58), ("y0",),
                               (40, 88), ("metal", "plastic", "laminate"), "metal", ("flat",), ("bar",)),
    "microwave": CategorySpec("rotation", (0.3, 0.38), (0.22, 0.28), (0.03, 0.04), (0.3, 0.36), ("x0",),
                              (50, 110), ("plastic", "metal"), "plastic", ("window",), ("recess",)),
    "washing_machine": CategorySpec("rotation", (0.3, 0.4), (0.3, 0.4), (0.05, 0.07), (0.45, 0.55), ("x0",),
                                    (45, 100), ("plastic",), "dark", ("porthole",), ("recess",)),
    "laptop": CategorySpec("rotation", (0.28, 0.38), (0.19, 0.25), (0.005, 0.009), (0.012, 0.02), ("y1",),
                           (95, 130), ("metal", "plastic"), "dark", ("screen",), ("none",)),
    "box": CategorySpec("rotation", (0.25, 0.5), (0.2, 0.4), (0.004, 0.008), (0.15, 0.35), ("y1",), (70, 150),
                        ("cardboard",), "cardboard", ("cardboard",), ("none",)),
    "drawer": CategorySpec("translation", (0.35, 0.7), (0.12, 0.28), (0.017, 0.022), (0.35, 0.5), ("z",),
                           (0.45, 0.9), ("wood", "laminate", "paint"), "laminate", ("flat", "shaker"),
                           ("bar", "knob")),
    "sliding_door": CategorySpec("translation", (0.5, 0.9), (1.2, 2.0), (0.018, 0.03), (0.4, 0.6), ("x",),
                                 (0.3, 0.85), ("wood", "laminate", "glass"), "laminate", ("flat", "mirror"),
                                 ("recess",)),
}


@dataclass
class Part:
    """The articulated part of a clip.

    Attributes:
        category: one of ``CATEGORY_SPECS``.
        kind: "rotation" or "translation".
        width_m, height_m, thickness_m: panel size.
        rot_wl, t_wl: local-to-world transform of the closed state.
        axis_point_l, axis_dir_l: rotation axis (point, unit direction) or translation direction, local frame.
        max_value: largest opening, radians or metres.
        grip_l: where a hand holds the part (local frame, outer side).
        moving: surfaces of the moving body (local frame).
        housing: static surfaces around the part (local frame).
        faces: local outline of the outer (``LABEL_FRONT``) and inner (``LABEL_BACK``) faces.
        extent: the housing's outline (x0, y0, x1, y1) in the plane z = -t of the local frame.
    """

    category: str
    kind: MotionType
    width_m: float
    height_m: float
    thickness_m: float
    rot_wl: NDArray[np.float64]
    t_wl: NDArray[np.float64]
    axis_point_l: NDArray[np.float64]
    axis_dir_l: NDArray[np.float64]
    max_value: float
    grip_l: NDArray[np.float64]
    moving: list[Surface] = field(default_factory=list)
    housing: list[Surface] = field(default_factory=list)
    faces: dict[int, NDArray[np.float64]] = field(default_factory=dict)
    extent: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def local_motion(self, value: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(R, t) of the panel in the local frame at opening ``value`` (radians or metres)."""
        if self.kind == "rotation":
            rot, t = rotation_rt(self.axis_point_l, self.axis_dir_l, [value])
            return rot[0], t[0]
        return np.eye(3), self.axis_dir_l * value

    def world_pose(self, value: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(R, t) mapping the panel's local coordinates to the world at opening ``value``."""
        rot, t = self.local_motion(value)
        return self.rot_wl @ rot, self.rot_wl @ t + self.t_wl

    def world_axis(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(point, direction) of the axis in the world (translation: point = panel centre)."""
        if self.kind == "rotation":
            return self.rot_wl @ self.axis_point_l + self.t_wl, self.rot_wl @ self.axis_dir_l
        centre = np.array([self.width_m / 2, self.height_m / 2, 0.0])
        return self.rot_wl @ centre + self.t_wl, self.rot_wl @ self.axis_dir_l


def panel_texture(bank: TextureBank, sampler: Sampler, material: str, style: str, w_m: float, h_m: float) -> int:
    """A texture covering the whole panel face once, with the category's style drawn on the material."""
    px = 256
    wpx, hpx = (px, max(16, round(px * h_m / w_m))) if w_m >= h_m else (max(16, round(px * w_m / h_m)), px)
    if material == "cardboard":
        base = np.empty((hpx, wpx, 3), np.float64)
        base[:] = np.array([sampler.uniform("cardboard_r", 150, 200), 120.0, 80.0]) * np.array([1, 1, 1])
        base[..., 1] = base[..., 0] * 0.72
        base[..., 2] = base[..., 0] * 0.48
        img = np.clip(base * (1 + 0.05 * bank.rng.standard_normal((hpx, wpx, 1))), 0, 255).astype(np.uint8)
    else:
        src = bank.texture(bank.material(material)).image
        img = cast("NDArray[np.uint8]", cv2.resize(np.tile(src, (2, 2, 1)), (wpx, hpx), interpolation=cv2.INTER_AREA))
    img = img.copy()
    m = max(3, int(0.12 * min(wpx, hpx)))
    if style == "shaker":
        cv2.rectangle(img, (m, m), (wpx - m, hpx - m), (0, 0, 0), 1)
        dark = (img.astype(np.float32) * 0.8).astype(np.uint8)
        img[m:m + 3, m:wpx - m] = dark[m:m + 3, m:wpx - m]
        img[m:hpx - m, m:m + 3] = dark[m:hpx - m, m:m + 3]
    elif style in ("window", "screen", "mirror"):
        top = m if style != "window" else int(0.25 * hpx)
        x1 = wpx - m if style != "window" or wpx < hpx * 1.2 else int(0.72 * wpx)
        if style == "screen":
            img[:] = (img.astype(np.float32) * 0.25).astype(np.uint8)
            _, photo = bank.photo_image("picture")
            inner = cv2.resize(photo, (wpx - 2 * m, hpx - top - m), interpolation=cv2.INTER_AREA)
            img[top:hpx - m, m:wpx - m] = (inner.astype(np.float32) * sampler.uniform("screen_gain", 0.5, 1.0)
                                           ).astype(np.uint8)
        else:
            glass = bank.texture(bank.material("glass")).image
            inner = cv2.resize(glass, (x1 - m, hpx - top - m))
            if style == "mirror":
                inner = np.clip(inner.astype(np.int32) + 120, 0, 255).astype(np.uint8)
            img[top:hpx - m, m:x1] = inner
    elif style == "porthole":
        cv2.circle(img, (wpx // 2, hpx // 2), int(0.36 * min(wpx, hpx)), (40, 44, 50), -1, lineType=cv2.LINE_AA)
        cv2.circle(img, (wpx // 2, hpx // 2), int(0.36 * min(wpx, hpx)), (170, 170, 170), 3, lineType=cv2.LINE_AA)
    elif style == "cardboard" and sampler.chance("tape", 0.6):
        c = wpx // 2
        img[:, c - wpx // 14:c + wpx // 14] = (200, 170, 120)
    return bank.add(Texture(image=img, tile_m=w_m, wrap=False, name=f"{material}/{style}"))


def _handle(kind: str, anchor: NDArray[np.float64], along: NDArray[np.float64], length_m: float, tex: int,
            tint: NDArray[np.float64]) -> list[Surface]:
    """Handle surfaces in front of the panel's outer face (z > 0), centred on ``anchor`` (z = 0)."""
    across = np.cross(Z, along)
    kw: dict[str, Any] = {"texture": tex, "tint": tint, "label": LABEL_PART, "gloss": 0.8}
    if kind == "knob":
        s = 0.035
        return box(anchor - s / 2 * along - s / 2 * across, along, across, (s, s, 0.035), **kw, faces="flrtd")
    if kind == "recess":
        return [rect(anchor - 0.5 * length_m * along - 0.012 * across + 0.0015 * Z, along, across, length_m, 0.024,
                     texture=tex, tint=tint * 0.5, label=LABEL_PART)]
    thick = 0.022 if kind == "bar" else 0.02
    out = box(anchor - 0.5 * length_m * along - thick / 2 * across + 0.028 * Z, along, across,
              (length_m, thick, thick), **kw, faces="flrtd")
    for end in (-0.5, 0.5):
        post = anchor + (end * length_m - np.sign(end) * 0.02) * along
        out += box(post - 0.006 * along - 0.006 * across, along, across, (0.012, 0.012, 0.028), **kw, faces="lr")
    return out


def _axis(hinge: str, w: float, h: float, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    point = {"x0": np.array([0.0, 0.0, -t]), "x1": np.array([w, 0.0, -t]),
             "y0": np.array([0.0, 0.0, -t]), "y1": np.array([0.0, h, -t])}[hinge]
    direction = Y if hinge in ("x0", "x1") else X
    centre = np.array([w / 2, h / 2, 0.0])
    if np.cross(direction, centre - point) @ Z < 0:
        direction = -direction
    return point, direction


def _grip(hinge: str, handle: str, w: float, h: float, margin: float, grip_height: float) -> NDArray[np.float64]:
    standoff = 0.0 if handle in ("recess", "none") else 0.04
    match hinge:
        case "x0":
            return np.array([w - margin, grip_height, standoff])
        case "x1":
            return np.array([margin, grip_height, standoff])
        case "y0":
            return np.array([w / 2, h - margin, standoff])
        case "y1":
            return np.array([w / 2, 0.01, standoff])
        case "x":
            return np.array([w - margin, grip_height, standoff])
    return np.array([w / 2, h / 2, standoff])


def build_part(sampler: Sampler, bank: TextureBank, category: str, rot_wl: NDArray[np.float64],
               t_wl: NDArray[np.float64], size: tuple[float, float, float, float], grip_height_m: float) -> Part:
    """The panel, its handle and its housing for ``category``, sized ``size`` = (w, h, t, depth) metres."""
    spec = CATEGORY_SPECS[category]
    w, h, t, depth = size
    hinge = sampler.choice("hinge", spec.hinges)
    material = sampler.choice("panel_material", spec.materials)
    style = sampler.choice("panel_style", spec.style)
    handle = sampler.choice("handle", spec.handle)
    face_tex = panel_texture(bank, sampler, material, style, w, h)
    edge_tex = bank.material("laminate" if material in ("cardboard", "glass") else material)
    inner_tex = bank.material("plastic" if material != "cardboard" else "laminate")
    metal = bank.material("metal")
    tint = np.full(3, 255.0)
    circle = category == "washing_machine"
    moving: list[Surface] = []
    if circle:
        r = w / 2
        front = disc([r, r, 0.0], X, Y, r, r, texture=face_tex, label=LABEL_FRONT, gloss=0.3, segments=28)
        back = disc([r, r, -t], X, Y, r, r, texture=inner_tex, label=LABEL_BACK, segments=28)
        ring = front.vertices
        for i in range(len(ring)):
            a, b = ring[i], ring[(i + 1) % len(ring)]
            e = (b - a) / np.linalg.norm(b - a)
            moving.append(rect(a - t * Z, e, Z, float(np.linalg.norm(b - a)), t, texture=edge_tex, label=LABEL_PART))
    else:
        gloss = 0.5 if material in ("metal", "glass", "plastic") else 0.15
        front = rect([0.0, 0.0, 0.0], X, Y, w, h, texture=face_tex, label=LABEL_FRONT, gloss=gloss)
        back = rect([w, 0.0, -t], -X, Y, w, h, texture=inner_tex, label=LABEL_BACK)
        moving += box([0.0, 0.0, -t], X, Y, (w, h, t), texture=edge_tex, label=LABEL_PART, faces="lrtd")
    moving += [front, back]
    margin = min(0.07, 0.18 * min(w, h))
    grip_height = float(np.clip(grip_height_m, 0.15 * h, 0.85 * h))
    grip = _grip(hinge, handle, w, h, margin, grip_height)
    if handle not in ("none",):
        along = Y if hinge in ("x0", "x1", "x") else X
        length = min(0.5 * (h if hinge in ("x0", "x1", "x") else w), sampler.uniform("handle_length_m", 0.1, 0.35))
        if handle == "recess":
            length = min(length, 0.12)
        if category == "refrigerator":
            length = 0.5 * h
        moving += _handle(handle, np.array([grip[0], grip[1], 0.0]), along, length, metal, tint)
    if spec.kind == "rotation":
        point, direction = _axis(hinge, w, h, t)
        max_value = math.radians(sampler.uniform("max_open_deg", *spec.max_open))
    else:
        point = np.array([w / 2, h / 2, 0.0])
        direction = Z if hinge == "z" else X * sampler.choice("slide_sign", (-1.0, 1.0))
        travel = depth if hinge == "z" else w
        max_value = travel * sampler.uniform("max_open_fraction", *spec.max_open)
    housing, extra, extent = build_housing(sampler, bank, category, (w, h, t, depth), direction, max_value,
                                           material)
    return Part(extent=extent, category=category, kind=spec.kind, width_m=w, height_m=h, thickness_m=t,
                rot_wl=rot_wl, t_wl=t_wl,
                axis_point_l=point, axis_dir_l=direction, max_value=max_value, grip_l=grip, moving=moving + extra,
                housing=housing, faces={LABEL_FRONT: front.vertices, LABEL_BACK: back.vertices})
