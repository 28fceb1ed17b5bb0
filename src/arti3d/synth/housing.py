"""What surrounds an articulated panel: cabinet bodies, cavities, shelves, doorways, laptop bases, boxes.

Frame: the part's local frame (see ``arti3d.synth.parts``): the closed panel covers x in [0, w],
y in [0, h], z in [-t, 0]; the housing lies behind it (z < -t) and around it. Returns static surfaces
and, for drawers, the drawer box that moves with the front.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.synth.render import Surface
from arti3d.synth.shapes import LABEL_DISTRACTOR, LABEL_PART, LABEL_STATIC, Sampler, box, disc, rect
from arti3d.synth.textures import Texture, TextureBank

__all__ = ["build_housing", "frame_around", "items_on_shelf"]

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def _rect_xy(x0: float, y0: float, x1: float, y1: float, z: float, **kw: object) -> list[Surface]:
    if x1 - x0 < 1e-4 or y1 - y0 < 1e-4:
        return []
    return [rect([x0, y0, z], X, Y, x1 - x0, y1 - y0, **kw)]  # type: ignore[arg-type]


def _body(x0: float, y0: float, x1: float, y1: float, t: float, depth: float, rim: float, overlay: float,
          tex: int, inner_tex: int, inner_tint: NDArray[np.float64], shelves: int) -> list[Surface]:
    """Carcass with an opening [x0+o, x1-o] x [y0+o, y1-o] at z = -t, cavity ``depth`` deep."""
    o, r = overlay, rim
    zf, zb = -t, -t - depth
    kw: dict[str, Any] = {"texture": tex, "label": LABEL_STATIC}
    ox0, oy0, ox1, oy1 = x0 + o, y0 + o, x1 - o, y1 - o
    out: list[Surface] = []
    out += _rect_xy(x0 - r, y0 - r, x1 + r, oy0, zf, **kw)
    out += _rect_xy(x0 - r, oy1, x1 + r, y1 + r, zf, **kw)
    out += _rect_xy(x0 - r, oy0, ox0, oy1, zf, **kw)
    out += _rect_xy(ox1, oy0, x1 + r, oy1, zf, **kw)
    out += box([x0 - r, y0 - r, zb], X, Y, (x1 - x0 + 2 * r, y1 - y0 + 2 * r, depth), **kw, faces="lrtd")
    ikw: dict[str, Any] = {"texture": inner_tex, "tint": inner_tint, "label": LABEL_STATIC}
    out += box([ox0, oy0, zb], X, Y, (ox1 - ox0, oy1 - oy0, depth), **ikw, faces="blrtd")
    for k in range(shelves):
        y = oy0 + (oy1 - oy0) * (k + 1) / (shelves + 1)
        out.append(rect([ox0, y, zb], X, Z, ox1 - ox0, depth * 0.92, **ikw))
        out.append(rect([ox0, y - 0.018, zb + depth * 0.92], X, Y, ox1 - ox0, 0.018, **ikw))
    return out


def _keyboard(bank: TextureBank, w: float, h: float) -> int:
    wpx, hpx = 256, max(16, round(256 * h / w))
    shade = float(bank.rng.uniform(25, 190))
    img = np.full((hpx, wpx, 3), shade, np.uint8)
    key = (np.clip(shade * 0.35, 0, 255),) * 3
    rows, cols = 5, 14
    kx0, kx1, ky0, ky1 = int(0.07 * wpx), int(0.93 * wpx), int(0.08 * hpx), int(0.55 * hpx)
    for i in range(rows):
        for j in range(cols):
            a = (kx0 + (kx1 - kx0) * j // cols, ky0 + (ky1 - ky0) * i // rows)
            b = (kx0 + (kx1 - kx0) * (j + 1) // cols - 2, ky0 + (ky1 - ky0) * (i + 1) // rows - 2)
            cv2.rectangle(img, a, b, key, -1)
    cv2.rectangle(img, (int(0.35 * wpx), int(0.65 * hpx)), (int(0.65 * wpx), int(0.92 * hpx)),
                  (shade * 0.85,) * 3, -1)
    return bank.add(Texture(image=img, tile_m=w, wrap=False, name="keyboard"))


def build_housing(sampler: Sampler, bank: TextureBank, category: str, size: tuple[float, float, float, float],
                  direction: NDArray[np.float64], max_value: float,
                  material: str) -> tuple[list[Surface], list[Surface], tuple[float, float, float, float]]:
    """(static surfaces, extra moving surfaces, front extent (x0, y0, x1, y1)) around a ``category`` panel.

    ``size`` = (w, h, t, depth) metres; the extent is the housing's outline in the plane z = -t (local frame).
    """
    w, h, t, depth = size
    body_tex = bank.material("laminate" if material in ("cardboard", "glass") else material)
    inner_name = {"refrigerator": "plastic", "oven": "metal", "dishwasher": "metal", "microwave": "plastic",
                  "washing_machine": "plastic"}.get(category, "laminate")
    inner_tex = bank.material(inner_name)
    dark = sampler.uniform("interior_shade", 0.45, 0.8)
    inner_tint = np.full(3, 255.0 * (1.2 if category == "refrigerator" else dark))
    match category:
        case "door":
            out, casing = _doorway(sampler, bank, w, h, t)
            return out, [], (-casing, 0.0, w + casing, h + casing)
        case "laptop":
            base_t = depth
            kb = _keyboard(bank, w, h)
            out = box([0.0, 0.0, -t - base_t], X, Y, (w, h, base_t), texture=body_tex, faces="lrtd")
            out.append(rect([0.0, 0.0, -t - 1e-4], X, Y, w, h, texture=kb, label=LABEL_STATIC))
            return out, [], (0.0, 0.0, w, h)
        case "box":
            e = 0.005
            out = box([0.0, 0.0, -t - depth], X, Y, (w, h, depth), texture=body_tex,
                      faces="lrtd", tint=(205, 160, 110))
            out += box([e, e, -t - depth + e], X, Y, (w - 2 * e, h - 2 * e, depth - e), texture=inner_tex,
                       tint=(130, 100, 70), faces="blrtd")
            return out, [], (0.0, 0.0, w, h)
        case "drawer":
            return _drawer(sampler, bank, w, h, t, depth, body_tex, inner_tex, inner_tint)
        case "sliding_door":
            return _wardrobe(bank, w, h, t, depth, direction, body_tex, inner_tex, inner_tint, material, sampler)
    rim = sampler.uniform("rim_m", 0.005, 0.05)
    if category in ("microwave", "washing_machine", "refrigerator", "oven"):
        rim = sampler.uniform("body_rim_m", 0.02, 0.08)
    shelves = {"refrigerator": 3, "cabinet": 1, "oven": 2, "dishwasher": 2}.get(category, 0)
    out = _body(0.0, 0.0, w, h, t, depth, rim, 0.012, body_tex, inner_tex, inner_tint, shelves)
    if category == "refrigerator" and h < 1.45:
        out += _freezer(sampler, bank, w, h, t, depth, rim, body_tex)
    if category in ("refrigerator", "cabinet"):
        levels = [0.012 + (h - 0.024) * k / (shelves + 1) for k in range(shelves + 1)]
        for k, y in enumerate(levels):
            out += items_on_shelf(sampler, bank, (0.03, w - 0.03), y, (-t - depth + 0.02, -t - 0.03),
                                  min(0.25, (h - 0.024) / (shelves + 1) - 0.03), f"shelf{k}")
    if category == "microwave":
        panel = bank.material("plastic")
        out += _rect_xy(w + rim, -rim, w + rim + 0.1, h + rim, -t, texture=panel, tint=(120, 120, 120))
        out += box([w + rim, -rim, -t - depth], X, Y, (0.1, h + 2 * rim, depth), texture=body_tex, faces="rt")
        out.append(disc([w / 2, 0.02, -t - depth / 2], X, Z, w * 0.4, depth * 0.4, texture=inner_tex,
                        tint=(230, 230, 230)))
    if category == "washing_machine":
        out.append(disc([w / 2, h / 2, -t - depth + 0.01], X, Y, w * 0.45, h * 0.45, texture=bank.material("metal"),
                        tint=(90, 90, 90), gloss=0.6))
    extra = 0.1 if category == "microwave" else 0.0
    return out, [], (-rim, -rim, w + rim + extra, h + rim)


def _doorway(sampler: Sampler, bank: TextureBank, w: float, h: float, t: float) -> tuple[list[Surface], float]:
    depth = sampler.uniform("corridor_depth_m", 1.2, 3.0)
    wall = 0.1
    casing = sampler.uniform("casing_m", 0.04, 0.09)
    trim = bank.material(sampler.choice("casing_material", ("plastic", "plastic", "wood")))
    room = bank.material(sampler.choice("next_room_material", ("paint", "tiles", "planks")))
    floor = bank.material(sampler.choice("next_room_floor", ("planks", "tiles", "laminate")))
    zf = -t
    out = _rect_xy(-casing, 0.0, 0.0, h + casing, zf + 0.012, texture=trim)
    out += _rect_xy(w, 0.0, w + casing, h + casing, zf + 0.012, texture=trim)
    out += _rect_xy(0.0, h, w, h + casing, zf + 0.012, texture=trim)
    shade = sampler.uniform("next_room_shade", 0.35, 0.9)
    tint = np.full(3, 255.0 * shade)
    # Jambs through the wall thickness, then the next room.
    out.append(rect([0.0, 0.0, zf - wall], Z, Y, wall, h, texture=trim, tint=tint))
    out.append(rect([w, 0.0, zf], -Z, Y, wall, h, texture=trim, tint=tint))
    out.append(rect([0.0, h, zf], X, -Z, w, wall, texture=trim, tint=tint))
    zb = zf - wall - depth
    out.append(rect([-1.5, 0.0, zb], X, Y, w + 3.0, 2.6, texture=room, tint=tint))
    out.append(rect([-1.5, 0.0, zf - wall], X, -Z, w + 3.0, depth, texture=floor, tint=tint))
    out.append(rect([-1.5, 2.6, zb], X, Z, w + 3.0, depth, texture=room, tint=tint * 0.8))
    out.append(rect([-1.5, 0.0, zf - wall], -Z, Y, depth, 2.6, texture=room, tint=tint * 0.9))
    out.append(rect([w + 1.5, 0.0, zb], Z, Y, depth, 2.6, texture=room, tint=tint * 0.9))
    if sampler.chance("next_room_picture", 0.6):
        pic = bank.photo("picture", 0.6)
        out.append(rect([w / 2 - 0.3, 1.2, zb + 0.01], X, Y, 0.6, 0.45, texture=pic, tint=tint))
    return out, casing


def _drawer(sampler: Sampler, bank: TextureBank, w: float, h: float, t: float, depth: float, body_tex: int,
            inner_tex: int, inner_tint: NDArray[np.float64]
            ) -> tuple[list[Surface], list[Surface], tuple[float, float, float, float]]:
    rim = sampler.uniform("rim_m", 0.005, 0.04)
    static = _body(0.0, 0.0, w, h, t, depth + 0.03, rim, 0.012, body_tex, inner_tex, inner_tint * 0.8, 0)
    e = 0.025
    side_h = max(0.05, h - 2 * e - 0.02)
    kw: dict[str, Any] = {"texture": inner_tex, "tint": inner_tint, "label": LABEL_PART}
    moving = box([e, e, -t - depth], X, Y, (w - 2 * e, side_h, depth), **kw, faces="blrd")
    moving += box([e + 0.012, e + 0.012, -t - depth + 0.012], X, Y, (w - 2 * e - 0.024, side_h - 0.012, depth - 0.024),
                  **kw, faces="blrd")
    if sampler.chance("drawer_item", 0.5):
        item = bank.photo("picture", 0.2)
        s = min(0.18, w / 3)
        moving += box([w / 2 - s / 2, e + 0.012, -t - depth / 2], X, Y, (s, min(side_h * 0.7, 0.08), s * 0.8),
                      texture=item, label=LABEL_PART, faces="flrt")
    return static, moving, (-rim, -rim, w + rim, h + rim)


def _wardrobe(bank: TextureBank, w: float, h: float, t: float, depth: float, direction: NDArray[np.float64],
              body_tex: int, inner_tex: int, inner_tint: NDArray[np.float64], material: str, sampler: Sampler
              ) -> tuple[list[Surface], list[Surface], tuple[float, float, float, float]]:
    sign = float(np.sign(direction[0])) or 1.0
    x_fixed = w if sign > 0 else -w
    lo, hi = min(0.0, x_fixed), max(w, x_fixed + w)
    rim = sampler.uniform("rim_m", 0.02, 0.06)
    out = _body(lo, 0.0, hi, h, 2 * t + 0.01, depth, rim, 0.0, body_tex, inner_tex, inner_tint, 1)
    # Shift the carcass' front plane behind both sliding planes (it was built for thickness 2t + 1 cm).
    fixed_tex = bank.material(material if material != "glass" else "laminate")
    out += box([x_fixed, 0.0, -2 * t - 0.01], X, Y, (w, h, t), texture=fixed_tex, label=LABEL_DISTRACTOR)
    out.append(rect([x_fixed + (0.05 if sign < 0 else w - 0.07), h / 2 - 0.15, -t - 0.0085], X, Y, 0.02, 0.3,
                    texture=inner_tex, tint=(60, 60, 60), label=LABEL_DISTRACTOR))
    return out, [], (lo - rim, -rim, hi + rim, h + rim)


def frame_around(inner: tuple[float, float, float, float], outer: tuple[float, float, float, float], z: float,
                 texture: int, tint: tuple[float, float, float] = (255.0, 255.0, 255.0),
                 label: int = LABEL_STATIC) -> list[Surface]:
    """Four strips in the plane z covering ``outer`` minus ``inner`` (both (x0, y0, x1, y1), local frame)."""
    ix0, iy0, ix1, iy1 = inner
    ox0, oy0, ox1, oy1 = outer
    kw: dict[str, Any] = {"texture": texture, "tint": np.asarray(tint, dtype=np.float64), "label": label}
    out = _rect_xy(ox0, oy0, ox1, min(iy0, oy1), z, **kw)
    out += _rect_xy(ox0, max(iy1, oy0), ox1, oy1, z, **kw)
    out += _rect_xy(ox0, max(iy0, oy0), min(ix0, ox1), min(iy1, oy1), z, **kw)
    out += _rect_xy(max(ix1, ox0), max(iy0, oy0), ox1, min(iy1, oy1), z, **kw)
    return out


def items_on_shelf(sampler: Sampler, bank: TextureBank, x_range: tuple[float, float], y: float,
                   z_range: tuple[float, float], max_height_m: float, name: str) -> list[Surface]:
    """A few packages (boxes printed with photos) standing on the horizontal plane y, in the local frame."""
    out: list[Surface] = []
    x = x_range[0]
    for _ in range(sampler.integer(f"{name}_items", 0, 4)):
        w = sampler.uniform(f"{name}_item_w_m", 0.05, 0.2)
        gap = sampler.uniform(f"{name}_item_gap_m", 0.0, 0.15)
        if x + gap + w > x_range[1] or max_height_m < 0.04:
            break
        x += gap
        hgt = sampler.uniform(f"{name}_item_h_m", 0.04, max_height_m)
        d = min(sampler.uniform(f"{name}_item_d_m", 0.05, 0.2), z_range[1] - z_range[0])
        z0 = z_range[0] + sampler.uniform(f"{name}_item_z", 0.0, 1.0) * (z_range[1] - z_range[0] - d)
        label = bank.photo("picture", w * sampler.uniform(f"{name}_item_zoom", 1.0, 3.0))
        side = bank.material(sampler.choice(f"{name}_item_side", ("paint", "plastic", "metal")))
        out += box([x, y, z0], X, Y, (w, hgt, d), texture=label, faces="f", gloss=0.2)
        out += box([x, y, z0], X, Y, (w, hgt, d), texture=side, faces="lrt", gloss=0.2)
        x += w
    return out


def _freezer(sampler: Sampler, bank: TextureBank, w: float, h: float, t: float, depth: float, rim: float,
             body_tex: int) -> list[Surface]:
    """A closed freezer door (a distractor) and the fridge body above a short fridge door."""
    top = sampler.uniform("fridge_total_height_m", 1.6, 1.85) - 0.1
    y0 = h + rim
    if top - y0 < 0.2:
        return []
    out = box([-rim, y0, -t - depth], X, Y, (w + 2 * rim, top + rim - y0, depth), texture=body_tex, faces="lrt")
    out += _rect_xy(-rim, y0, w + rim, top + rim, -t - 0.001, texture=body_tex)
    out += box([0.0, y0 + 0.01, -t], X, Y, (w, top - y0 - 0.01, t), texture=body_tex, label=LABEL_DISTRACTOR,
               faces="flrtd", gloss=0.4)
    handle = bank.material("metal")
    out += box([w - 0.06, y0 + 0.06, 0.03], X, Y, (0.022, min(0.3, top - y0 - 0.12), 0.022), texture=handle,
               label=LABEL_DISTRACTOR, gloss=0.8, faces="flr")
    return out
