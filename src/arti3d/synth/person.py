"""A procedural person who opens the part or walks by. Frame: world (``arti3d.synth.scene``), metres.

The body is head, hair, neck, torso, two arms (upper arm, forearm, hand), two legs and shoes. Every
piece is a planar polygon (a capsule or an ellipse) in the plane through its bone that faces the
camera, so the renderer gives exact depth and occlusion. The reaching arm is solved with two-bone
inverse kinematics so the hand lies on the handle while it is held; the body follows the handle
(smoothly) when it moves away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.synth.render import Surface
from arti3d.synth.shapes import LABEL_PERSON, Sampler
from arti3d.synth.textures import Texture, TextureBank

__all__ = ["Person", "sample_person"]

UP = np.array([0.0, 1.0, 0.0])


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.array([1.0, 0.0, 0.0])


def _capsule(p: NDArray[np.float64], q: NDArray[np.float64], radius: float, eye: NDArray[np.float64],
             texture: int, tint: NDArray[np.float64], segments: int = 5) -> Surface:
    """A capsule polygon around the segment p-q in the plane through it that faces ``eye``."""
    a = _unit(q - p)
    s = _unit(np.cross(a, eye - (p + q) / 2))
    th1 = np.linspace(-math.pi / 2, math.pi / 2, segments)
    th2 = th1 + math.pi
    pts = [q + radius * (math.cos(t) * a + math.sin(t) * s) for t in th1]
    pts += [p + radius * (math.cos(t) * a + math.sin(t) * s) for t in th2]
    verts = np.asarray(pts)
    return Surface(vertices=verts, origin=p - radius * s, u_axis=s, v_axis=a, texture=texture, tint=tint,
                   label=LABEL_PERSON)


def _ellipse(c: NDArray[np.float64], rx: float, ry: float, eye: NDArray[np.float64], texture: int,
             tint: NDArray[np.float64], segments: int = 14) -> Surface:
    view = _unit(eye - c)
    s = _unit(np.cross(UP, view))
    u = np.cross(view, s)
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    verts = c + np.cos(a)[:, None] * rx * s + np.sin(a)[:, None] * ry * u
    return Surface(vertices=verts, origin=c - rx * s + ry * u, u_axis=s, v_axis=-u, texture=texture, tint=tint,
                   label=LABEL_PERSON)


def _two_bone(shoulder: NDArray[np.float64], target: NDArray[np.float64], l1: float, l2: float,
              pole: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(elbow, hand) reaching towards ``target`` with the elbow bent towards ``pole``."""
    d_vec = target - shoulder
    d = float(np.clip(np.linalg.norm(d_vec), 0.05, 0.999 * (l1 + l2)))
    u = _unit(d_vec)
    hand = shoulder + d * u
    v = pole - (pole @ u) * u
    v = _unit(v) if np.linalg.norm(v) > 1e-6 else _unit(np.cross(u, UP))
    cos_a = np.clip((l1 * l1 + d * d - l2 * l2) / (2 * l1 * d), -1.0, 1.0)
    elbow = shoulder + l1 * (cos_a * u + math.sqrt(1 - cos_a * cos_a) * v)
    return elbow, hand


@dataclass
class Person:
    """Body proportions, clothes, and the root trajectory offsets of one person."""

    height_m: float
    textures: dict[str, int]
    tints: dict[str, NDArray[np.float64]]
    offset: NDArray[np.float64]
    right_handed: bool
    walk: tuple[NDArray[np.float64], NDArray[np.float64]] | None

    def roots(self, grips: NDArray[np.float64], reach: NDArray[np.float64], rest_root: NDArray[np.float64]
              ) -> NDArray[np.float64]:
        """Feet centre (N, 3) per frame: beside the grip point while reaching, smoothed over time."""
        n = len(grips)
        if self.walk is not None:
            a, b = self.walk
            s = np.linspace(0.0, 1.0, n)[:, None]
            return a + (b - a) * s
        ideal = np.where(reach[:, None] > 0, grips + self.offset, rest_root)
        ideal[:, 1] = 0.0
        out = np.empty_like(ideal)
        out[0] = ideal[0]
        for i in range(1, n):
            out[i] = out[i - 1] + 0.25 * (ideal[i] - out[i - 1])
        out[:, 1] = 0.0
        return out

    def _posture(self, root: NDArray[np.float64], fw: NDArray[np.float64], target: NDArray[np.float64],
                 reaching: int) -> tuple[float, float, NDArray[np.float64]]:
        """(crouch_m, lean_rad, lean direction): the least bend that brings ``target`` within arm's reach."""
        h = self.height_m
        reach = 0.95 * 0.32 * h
        flat = np.array([target[0] - root[0], 0.0, target[2] - root[2]])
        lean_dir = _unit(flat) if np.linalg.norm(flat) > 1e-6 else fw
        side = _unit(np.cross(UP, fw))
        sign = -1.0 if reaching == 1 else 1.0
        # Bend the knees only for low targets (people lean first, and squat for ovens and low drawers).
        crouch_max = float(np.clip(0.81 * h - target[1] - 0.35, 0.0, 0.25 * h))
        for lean in np.linspace(0.0, math.radians(70.0), 36):
            crouch = crouch_max * lean / math.radians(70.0)
            pelvis = root + UP * (0.52 * h - crouch)
            neck = pelvis + 0.31 * h * (math.cos(lean) * UP + math.sin(lean) * lean_dir)
            shoulder = neck + sign * 0.125 * h * side
            if np.linalg.norm(target - shoulder) <= reach:
                return crouch, float(lean), lean_dir
        return crouch_max, math.radians(70.0), lean_dir

    def surfaces(self, root: NDArray[np.float64], facing: NDArray[np.float64], hand_target: NDArray[np.float64],
                 reach: float, eye: NDArray[np.float64], phase: float) -> list[Surface]:
        """The body's polygons at one frame (world frame); the body bends to reach low or far handles."""
        h = self.height_m
        fw = _unit(np.array([facing[0], 0.0, facing[2]]))
        side = _unit(np.cross(UP, fw))  # the person's left
        tx, tn = self.textures, self.tints
        reaching = 1 if self.right_handed else 0
        shoulder_now = root + UP * 0.81 * h + (-1.0 if reaching == 1 else 1.0) * 0.125 * h * side
        rest_hand = shoulder_now - UP * 0.3 * h + fw * 0.04 * h
        target = rest_hand + (hand_target - rest_hand) * reach
        crouch, lean, lean_dir = self._posture(root, fw, target, reaching)
        torso_up = math.cos(lean) * UP + math.sin(lean) * lean_dir
        pelvis = root + UP * (0.52 * h - crouch)
        neck = pelvis + 0.31 * h * torso_up
        shoulders = [neck - 0.02 * h * torso_up + sgn * 0.125 * h * side for sgn in (1.0, -1.0)]
        hips = [pelvis + sgn * 0.055 * h * side for sgn in (1.0, -1.0)]
        out: list[Surface] = []
        stride = 0.12 * h * math.sin(phase) if self.walk is not None else 0.0
        for k, hip in enumerate(hips):
            foot = root + (0.06 * h * (1 if k == 0 else -1)) * side + fw * (stride if k == 0 else -stride)
            knee, _ = _two_bone(hip, foot + UP * 0.04 * h, 0.242 * h, 0.242 * h, fw)
            out.append(_capsule(hip, knee, 0.055 * h, eye, tx["thigh"], tn["pants"]))
            out.append(_capsule(knee, foot + UP * 0.04 * h, 0.045 * h, eye, tx["shin"], tn["pants"]))
            out.append(_capsule(foot + UP * 0.02 * h, foot + UP * 0.02 * h + fw * 0.12 * h, 0.025 * h, eye,
                                tx["shoes"], tn["shoes"]))
        out.append(_capsule(pelvis + 0.03 * h * torso_up, neck - 0.07 * h * torso_up, 0.12 * h, eye, tx["torso"],
                            tn["shirt"]))
        out.append(_capsule(neck - 0.03 * h * torso_up, neck + 0.05 * h * torso_up, 0.03 * h, eye, tx["neck"],
                            tn["skin"]))
        head = neck + 0.1 * h * _unit(torso_up + UP)
        out.append(_ellipse(head, 0.045 * h, 0.065 * h, eye, tx["head"], tn["skin"]))
        towards_eye = _unit(eye - head)
        away = float(fw @ towards_eye) < 0.0
        hair_c = head + UP * 0.012 * h + towards_eye * (0.01 if away else -0.01)
        out.append(_ellipse(hair_c, 0.047 * h, 0.058 * h if away else 0.045 * h, eye, tx["hair"], tn["hair"]))
        l1, l2 = 0.17 * h, 0.15 * h
        for k, shoulder in enumerate(shoulders):
            swing = 0.05 * h * math.sin(phase + math.pi * k) if self.walk is not None else 0.0
            rest = shoulder - 0.3 * h * UP + fw * (0.04 * h + swing) + side * (0.03 * h if k == 0 else -0.03 * h)
            goal = rest + (hand_target - rest) * reach if k == reaching else rest
            pole = -UP * 0.6 + (side if k == 0 else -side) * 0.6 - fw * 0.2
            elbow, hand = _two_bone(shoulder, goal, l1, l2, pole)
            out.append(_capsule(shoulder, elbow, 0.04 * h, eye, tx["arm"], tn["shirt"]))
            out.append(_capsule(elbow, hand, 0.03 * h, eye, tx["forearm"], tn["skin"]))
            out.append(_ellipse(hand + _unit(hand - elbow) * 0.03 * h, 0.03 * h, 0.04 * h, eye, tx["hand"],
                                tn["skin"] * 0.97))
        return out


def _rounded(bank: TextureBank, source: int, width_m: float) -> int:
    """``source`` with a baked cylinder shading across its width, mapped ``width_m`` wide (one limb)."""
    img = bank.texture(source).image.astype(np.float32)
    cols = (np.arange(img.shape[1]) + 0.5) / img.shape[1]
    gain = 0.5 + 0.5 * np.sin(math.pi * cols) ** 0.7
    out = np.clip(img * gain[None, :, None], 0, 255).astype(np.uint8)
    return bank.add(Texture(image=out, tile_m=width_m, wrap=True, name="limb"))


def sample_person(sampler: Sampler, bank: TextureBank, walk: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
                  side_hint: float | None = None, clear_m: float = 0.0) -> Person:
    """A random person (height 1.5-1.95 m, random clothes and skin tone).

    ``side_hint`` (+1 / -1 along world x) is the side the person stands on relative to the handle (for doors
    with a vertical hinge: the free-edge side, out of the door's sweep); random when None. ``clear_m`` is
    added to the sideways offset (half the width of a door that folds down, so the person stands beside it).
    """
    height = sampler.uniform("person_height_m", 1.5, 1.95)
    shirt, pants, skin = bank.material("fabric"), bank.material("fabric"), bank.material("skin")
    radii = {"torso": (shirt, 0.12), "arm": (shirt, 0.04), "forearm": (skin if sampler.chance("short_sleeves", 0.4)
                                                                       else shirt, 0.03),
             "thigh": (pants, 0.055), "shin": (pants, 0.045), "neck": (skin, 0.03), "head": (skin, 0.045),
             "hand": (skin, 0.03)}
    textures = {name: _rounded(bank, src, 2 * r * height) for name, (src, r) in radii.items()}
    textures["hair"] = bank.material("fabric")
    textures["shoes"] = bank.material("laminate")
    hair = sampler.uniform("hair_shade", 0.1, 0.9)
    tints = {"shirt": np.full(3, 255.0), "pants": np.full(3, 255.0 * sampler.uniform("pants_shade", 0.3, 1.0)),
             "skin": np.full(3, 255.0), "hair": np.array([110, 80, 50]) * hair + 15, "shoes": np.full(3, 90.0)}
    side = side_hint if side_hint is not None else sampler.choice("person_side", (-1.0, 1.0))
    offset = np.array([side * (clear_m + sampler.uniform("person_lateral_m", 0.15, 0.35)), 0.0,
                       sampler.uniform("person_forward_m", 0.2, 0.4)])
    return Person(height_m=height, textures=textures, tints=tints, offset=offset,
                  right_handed=sampler.chance("reach_right_hand", 0.5), walk=walk)
