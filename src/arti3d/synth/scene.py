"""Random indoor scenes around one articulated part. Frame: the world frame, metres.

World frame: x to the right along the back wall, y up, z out of the back wall (z = 0) into the room,
floor at y = 0. A scene is a room (walls, floor, ceiling, skirting), a run of lower cabinets with a
countertop and closed distractor fronts (doors and drawer stacks with handles), optional upper
cabinets, pictures and posters, and the articulated part (``arti3d.synth.parts``) in one of the
run's slots, on the countertop, on the floor or in the back wall. The camera (``arti3d.synth.camera``)
looks at it from inside the room.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.synth.housing import frame_around, items_on_shelf
from arti3d.synth.parts import CATEGORY_SPECS, Part, build_part
from arti3d.synth.render import Surface, transform
from arti3d.synth.shapes import LABEL_DISTRACTOR, Sampler, box, rect
from arti3d.synth.textures import TextureBank

__all__ = ["Scene", "build_scene"]

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])
_IN_RUN = ("cabinet", "drawer", "oven", "dishwasher", "washing_machine")
_ON_TOP = ("microwave", "laptop")
_FLAT_LOCAL = np.stack([X, -Z, Y], axis=1)  # local x -> world x, local y -> world -z, local z -> up


@dataclass
class Scene:
    """A built scene.

    Attributes:
        static: world-frame surfaces that never move.
        part: the articulated part (its moving surfaces are in its local frame).
        bounds: room box (x0, x1, z1, height) in metres: walls at x0, x1, z = 0 and z1.
        floor_y: 0.
        counter_height_m: height of the countertop (where people lean), metres.
    """

    static: list[Surface]
    part: Part
    bounds: tuple[float, float, float, float]
    counter_height_m: float


def _front(sampler: Sampler, bank: TextureBank, x0: float, y0: float, w: float, h: float, z: float, tex: int,
           handle_tex: int, horizontal: bool) -> list[Surface]:
    """A closed distractor front (a thin board with a handle) whose back lies in the plane z."""
    t = 0.019
    gap = 0.003
    out = box([x0 + gap, y0 + gap, z], X, Y, (w - 2 * gap, h - 2 * gap, t), texture=tex, label=LABEL_DISTRACTOR,
              gloss=0.15, faces="flrtd")
    kind = sampler.choice("distractor_handle", ("bar", "knob", "none"), p=(0.6, 0.3, 0.1))
    if kind == "none":
        return out
    if horizontal:
        c = np.array([x0 + w / 2, y0 + h - min(0.06, h / 4), z + t])
        along, length = X, min(0.3, 0.5 * w)
    else:
        right = sampler.chance("distractor_handle_right", 0.5)
        c = np.array([x0 + (w - 0.05 if right else 0.05), y0 + h - min(0.12, h / 3), z + t])
        along, length = Y, min(0.25, 0.4 * h)
    s = 0.02 if kind == "bar" else 0.03
    across = np.cross(Z, along)
    ln = length if kind == "bar" else s
    out += box(c - ln / 2 * along - s / 2 * across + 0.02 * Z, along, across, (ln, s, s), texture=handle_tex,
               label=LABEL_DISTRACTOR, gloss=0.8, faces="ftd" if horizontal else "flr")
    return out


def _run(sampler: Sampler, bank: TextureBank, x0: float, x1: float, skip: tuple[float, float] | None,
         height: float, depth: float, y0: float, front_tex: int, body_tex: int, handle_tex: int,
         upper: bool) -> list[Surface]:
    """A run of cabinets from x0 to x1 (fronts in z = depth), leaving the slot ``skip`` empty."""
    out: list[Surface] = []
    x = x0
    while x < x1 - 0.25:
        w = min(sampler.uniform("slot_width_m", 0.3, 0.65), x1 - x)
        if skip is not None and x < skip[1] and x + w > skip[0]:
            w = skip[0] - x
            if w < 0.12:
                x = skip[1]
                continue
        out.append(rect([x, y0, depth], X, Y, w, height, texture=body_tex, tint=(150, 150, 150)))
        if upper or not sampler.chance("drawer_stack", 0.35):
            out += _front(sampler, bank, x, y0, w, height, depth, front_tex, handle_tex, horizontal=False)
        else:
            n = sampler.integer("drawers_in_stack", 2, 4)
            for k in range(n):
                out += _front(sampler, bank, x, y0 + height * k / n, w, height / n, depth, front_tex, handle_tex,
                              horizontal=True)
        x += w
        if skip is not None and abs(x - skip[0]) < 1e-9:
            x = skip[1]
    carcass_x1 = x1
    bottom = [rect([x0, y0, 0.0], X, Z, carcass_x1 - x0, depth, texture=body_tex, tint=(120, 120, 120))]
    return out + (bottom if upper else [])


def _room(sampler: Sampler, bank: TextureBank, bounds: tuple[float, float, float, float],
          hole: tuple[float, float, float, float] | None) -> list[Surface]:
    x0, x1, z1, hgt = bounds
    wall_kind = sampler.choice("wall_material", ("paint", "paint", "tiles", "laminate", "photo"))
    wall = bank.photo_named("skimage:brick.png", sampler.uniform("wall_photo_m", 0.8, 2.0)) \
        if wall_kind == "photo" else bank.material(wall_kind)
    floor = bank.material(sampler.choice("floor_material", ("planks", "tiles", "laminate", "fabric")))
    ceiling = bank.material("paint")
    out: list[Surface] = []
    if hole is None:
        out.append(rect([x0, 0.0, 0.0], X, Y, x1 - x0, hgt, texture=wall))
    else:
        out += frame_around(hole, (x0, 0.0, x1, hgt), 0.0, wall)
    side = (255.0 * sampler.uniform("side_wall_shade", 0.75, 1.0),) * 3
    out.append(rect([x0, 0.0, z1], -Z, Y, z1, hgt, texture=wall, tint=side))
    out.append(rect([x1, 0.0, 0.0], Z, Y, z1, hgt, texture=wall, tint=side))
    out.append(rect([x0, 0.0, z1], X, -Z, x1 - x0, z1, texture=floor))
    out.append(rect([x0, hgt, 0.0], X, Z, x1 - x0, z1, texture=ceiling, tint=(235, 235, 235)))
    skirting = bank.material("paint")
    out.append(rect([x0, 0.0, 0.004], X, Y, x1 - x0, 0.08, texture=skirting, tint=(230, 230, 230)))
    return out


def _decor(sampler: Sampler, bank: TextureBank, bounds: tuple[float, float, float, float],
           busy: list[tuple[float, float, float, float]]) -> list[Surface]:
    """Pictures and posters on the back and side walls where they do not overlap ``busy`` rectangles."""
    x0, x1, z1, hgt = bounds
    out: list[Surface] = []
    frame_tex = bank.material("paint")
    for _ in range(sampler.integer("pictures", 0, 4)):
        w = sampler.uniform("picture_w_m", 0.3, 1.0)
        h = w * sampler.uniform("picture_aspect", 0.6, 1.4)
        x = sampler.uniform("picture_x_m", x0 + 0.1, max(x0 + 0.2, x1 - w - 0.1))
        y = sampler.uniform("picture_y_m", 0.9, max(1.0, hgt - h - 0.15))
        if any(x < b[2] and x + w > b[0] and y < b[3] and y + h > b[1] for b in busy):
            continue
        busy.append((x, y, x + w, y + h))
        pic = bank.photo("picture", w)
        f = 0.025
        out.append(rect([x - f, y - f, 0.008], X, Y, w + 2 * f, h + 2 * f, texture=frame_tex,
                        tint=(80, 70, 60) if sampler.chance("dark_frame", 0.5) else (240, 240, 240)))
        out.append(rect([x, y, 0.012], X, Y, w, h, texture=pic))
    if sampler.chance("side_picture", 0.5):
        w = sampler.uniform("side_picture_w_m", 0.4, 1.0)
        pic = bank.photo("picture", w)
        out.append(rect([x0 + 0.01, 1.1, sampler.uniform("side_picture_z", 0.5, max(0.6, z1 - w - 0.2))],
                        Z, Y, w, w * 0.75, texture=pic))
    return out


def _place(sampler: Sampler, category: str, size: tuple[float, float, float], counter: tuple[float, float],
           depth: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(rot_wl, t_wl) of the part's local frame for a part of ``size`` near x = 0."""
    w, h, t = size
    ch, cd = counter
    x = -w / 2
    if category in _IN_RUN:
        y = 0.1 + 0.02 if category not in ("drawer", "cabinet") else sampler.uniform("slot_y_m", 0.12, ch - h - 0.06)
        if category == "washing_machine":
            y = sampler.uniform("porthole_y_m", 0.25, ch - h - 0.2)
        return np.eye(3), np.array([x, y, cd + t])
    if category == "refrigerator":
        return np.eye(3), np.array([x, 0.1, 0.68 + t])
    if category == "microwave":
        return np.eye(3), np.array([x, ch + 0.06, 0.45 + t])
    if category == "laptop":
        return _FLAT_LOCAL, np.array([x, ch + depth + t, cd - sampler.uniform("laptop_inset_m", 0.08, 0.2)])
    if category == "box":
        on_counter = sampler.chance("box_on_counter", 0.5)
        base_y = ch if on_counter else 0.0
        z = cd - 0.05 if on_counter else cd + sampler.uniform("box_floor_z_m", 0.3, 0.9) + h
        return _FLAT_LOCAL, np.array([x, base_y + depth + t, z])
    if category == "sliding_door":
        return np.eye(3), np.array([x, 0.05, depth + 2 * t + 0.01])
    return np.eye(3), np.array([x, 0.0, t])  # door: in the back wall


def _free_spans(run: tuple[float, float], taken: tuple[float, float]) -> list[tuple[float, float]]:
    """The parts of ``run`` (x0, x1) outside ``taken``."""
    out = [(run[0], min(run[1], taken[0])), (max(run[0], taken[1]), run[1])]
    return [(a, b) for a, b in out if b - a > 0.1]


def _kitchen(sampler: Sampler, bank: TextureBank, category: str, run: tuple[float, float],
             skip: tuple[float, float] | None, counter: tuple[float, float], part_span: tuple[float, float],
             busy: list[tuple[float, float, float, float]], textures: tuple[int, int, int]) -> list[Surface]:
    """Lower cabinets with plinth and countertop along ``run``, packages, upper cabinets, backsplash.

    ``textures`` = (cabinet fronts, carcass, handles).
    """
    ch, cd = counter
    part_lo, part_hi = part_span
    front_tex, body_tex, handle_tex = textures
    top_tex = bank.material(sampler.choice("countertop_material", ("laminate", "tiles", "wood")))
    out = _run(sampler, bank, run[0], run[1], skip, ch - 0.14, cd, 0.1, front_tex, body_tex, handle_tex, upper=False)
    out.append(rect([run[0], 0.0, cd - 0.05], X, Y, run[1] - run[0], 0.1, texture=body_tex, tint=(70, 70, 70)))
    tops = [run] if category != "refrigerator" else [(run[0], part_lo), (part_hi, run[1])]
    for a, b in tops:
        if b - a > 0.05:
            out += box([a - 0.01, ch - 0.04, 0.0], X, Y, (b - a + 0.02, 0.04, cd + 0.03), texture=top_tex,
                       gloss=0.3, faces="ftlr")
    busy.append((run[0], 0.0, run[1], ch))
    for k, (a, b) in enumerate(_free_spans(run, (part_lo - 0.15, part_hi + 0.15))):
        out += items_on_shelf(sampler, bank, (a, b), ch, (0.05, cd - 0.08), 0.35, f"counter{k}")
    if sampler.chance("upper_cabinets", 0.55):
        out += _run(sampler, bank, run[0], run[1], part_span if category == "refrigerator" else None,
                    0.7, 0.33, 1.45, front_tex, body_tex, handle_tex, upper=True)
        busy.append((run[0], 1.4, run[1], 2.2))
    if sampler.chance("backsplash", 0.6):
        out.append(rect([run[0], ch, 0.003], X, Y, run[1] - run[0], 0.5, texture=bank.material("tiles")))
        busy.append((run[0], ch, run[1], ch + 0.5))
    return out


def build_scene(sampler: Sampler, bank: TextureBank, category: str) -> Scene:
    """A random room around one articulated part of ``category``."""
    spec = CATEGORY_SPECS[category]
    w = sampler.uniform("part_width_m", *spec.width_m)
    h = w if category == "washing_machine" else sampler.uniform("part_height_m", *spec.height_m)
    t = sampler.uniform("part_thickness_m", *spec.thickness_m)
    ch = sampler.uniform("counter_height_m", 0.86, 0.92)
    cd = sampler.uniform("counter_depth_m", 0.55, 0.62)
    if category in ("cabinet", "drawer"):
        h = min(h, ch - 0.2)
    depth = sampler.uniform("part_depth_m", *spec.depth_m)
    rot_wl, t_wl = _place(sampler, category, (w, h, t), (ch, cd), depth)
    grip_world_y = sampler.uniform("grip_height_m", 0.9, 1.1)
    part = build_part(sampler, bank, category, rot_wl, t_wl, (w, h, t, depth), grip_world_y - t_wl[1])
    x0 = -sampler.uniform("room_left_m", 1.5, 3.5)
    x1 = sampler.uniform("room_right_m", 1.5, 3.5)
    bounds = (x0, x1, sampler.uniform("room_depth_m", 3.5, 6.0), sampler.uniform("room_height_m", 2.4, 2.9))
    ex0, ey0, ex1, ey1 = part.extent
    hole = (t_wl[0], 0.0, t_wl[0] + w, h) if category == "door" else None
    static = _room(sampler, bank, bounds, hole)
    body_tex = bank.material("laminate")
    front_tex = bank.material(sampler.choice("cabinet_material", ("wood", "laminate", "paint")))
    handle_tex = bank.material("metal")
    part_lo, part_hi = t_wl[0] + ex0 - 0.01, t_wl[0] + ex1 + 0.01
    if category in ("door", "sliding_door"):
        has_run = sampler.chance("has_counter_run", 0.6)
        left = sampler.chance("run_left", 0.5)
        run = (x0 + 0.02, part_lo - 0.3) if left else (part_hi + 0.3, x1 - 0.02)
        skip = None
    else:
        has_run = True
        run = (max(x0 + 0.02, part_lo - sampler.uniform("run_left_m", 0.3, 2.5)),
               min(x1 - 0.02, part_hi + sampler.uniform("run_right_m", 0.3, 2.5)))
        skip = (part_lo, part_hi) if category in _IN_RUN or category == "refrigerator" else None
    busy: list[tuple[float, float, float, float]] = [(part_lo, 0.0, part_hi, t_wl[1] + ey1 + 0.05)]
    if has_run and run[1] - run[0] > 0.3:
        static += _kitchen(sampler, bank, category, run, skip, (ch, cd), (part_lo, part_hi), busy,
                           (front_tex, body_tex, handle_tex))
    if category in ("drawer", "cabinet"):
        # The rest of the slot holds closed sibling fronts (more drawers, a door), not a blank panel.
        x_lo, x_hi = t_wl[0] + ex0, t_wl[0] + ex1
        for lo, hi in ((0.1, t_wl[1] + ey0), (t_wl[1] + ey1, ch - 0.04)):
            if hi - lo >= 0.1:
                static.append(rect([x_lo, lo, cd], X, Y, x_hi - x_lo, hi - lo, texture=body_tex, tint=(150,) * 3))
                static += _front(sampler, bank, x_lo, lo, x_hi - x_lo, hi - lo, cd, front_tex, handle_tex,
                                 horizontal=hi - lo < 0.35)
            elif hi - lo > 1e-4:
                static.append(rect([x_lo, lo, cd], X, Y, x_hi - x_lo, hi - lo, texture=body_tex, tint=(210,) * 3))
    elif category in _IN_RUN:
        outer = (ex0 - 0.0, ey0, ex1, ey1)
        slot = (ex0, 0.1 - t_wl[1], ex1, ch - 0.04 - t_wl[1])
        local = frame_around(outer, slot, -t, body_tex, tint=(210, 210, 210))
        static += [transform(s, rot_wl, t_wl) for s in local]
    static += _decor(sampler, bank, bounds, busy)
    static += [transform(s, rot_wl, t_wl) for s in part.housing]
    return Scene(static=static, part=part, bounds=bounds, counter_height_m=ch)
