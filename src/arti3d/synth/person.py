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
from arti3d.synth.textures import TextureBank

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
    return Surface(vertices=verts, origin=p, u_axis=s, v_axis=a, texture=texture, tint=tint, label=LABEL_PERSON)


def _ellipse(c: NDArray[np.float64], rx: float, ry: float, eye: NDArray[np.float64], texture: int,
             tint: NDArray[np.float64], segments: int = 14) -> Surface:
    view = _unit(eye - c)
    s = _unit(np.cross(UP, view))
    u = np.cross(view, s)
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    verts = c + np.cos(a)[:, None] * rx * s + np.sin(a)[:, None] * ry * u
    return Surface(vertices=verts, origin=c, u_axis=s, v_axis=-u, texture=texture, tint=tint, label=LABEL_PERSON)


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

    def surfaces(self, root: NDArray[np.float64], facing: NDArray[np.float64], hand_target: NDArray[np.float64],
                 reach: float, eye: NDArray[np.float64], phase: float) -> list[Surface]:
        """The body's polygons at one frame (world frame)."""
        h = self.height_m
        fw = _unit(np.array([facing[0], 0.0, facing[2]]))
        side = _unit(np.cross(UP, fw))  # the person's left
        tx, tn = self.textures, self.tints
        pelvis = root + UP * 0.52 * h
        neck = root + UP * 0.83 * h
        shoulders = [neck - UP * 0.02 * h + sgn * 0.125 * h * side for sgn in (1.0, -1.0)]
        hips = [pelvis + sgn * 0.055 * h * side for sgn in (1.0, -1.0)]
        out: list[Surface] = []
        stride = 0.12 * h * math.sin(phase) if self.walk is not None else 0.0
        for k, hip in enumerate(hips):
            foot = root + (0.06 * h * (1 if k == 0 else -1)) * side + fw * (stride if k == 0 else -stride)
            knee = (hip + foot) / 2 + fw * 0.02 * h
            out.append(_capsule(hip, knee, 0.055 * h, eye, tx["pants"], tn["pants"]))
            out.append(_capsule(knee, foot + UP * 0.04 * h, 0.045 * h, eye, tx["pants"], tn["pants"]))
            out.append(_capsule(foot + UP * 0.02 * h, foot + UP * 0.02 * h + fw * 0.12 * h, 0.025 * h, eye,
                                tx["shoes"], tn["shoes"]))
        out.append(_capsule(pelvis + UP * 0.03 * h, neck - UP * 0.07 * h, 0.12 * h, eye, tx["shirt"], tn["shirt"]))
        out.append(_capsule(neck - UP * 0.03 * h, neck + UP * 0.05 * h, 0.03 * h, eye, tx["skin"], tn["skin"]))
        head = neck + UP * 0.1 * h
        out.append(_ellipse(head, 0.045 * h, 0.065 * h, eye, tx["skin"], tn["skin"]))
        towards_eye = _unit(eye - head)
        away = float(fw @ towards_eye) < 0.0
        hair_c = head + UP * 0.012 * h + towards_eye * (0.01 if away else -0.01)
        out.append(_ellipse(hair_c, 0.047 * h, 0.058 * h if away else 0.045 * h, eye, tx["hair"], tn["hair"]))
        l1, l2 = 0.17 * h, 0.15 * h
        reaching = 1 if self.right_handed else 0
        for k, shoulder in enumerate(shoulders):
            swing = 0.05 * h * math.sin(phase + math.pi * k) if self.walk is not None else 0.0
            rest = shoulder - UP * 0.3 * h + fw * (0.04 * h + swing) + side * (0.03 * h if k == 0 else -0.03 * h)
            target = rest + (hand_target - rest) * reach if k == reaching else rest
            pole = -UP * 0.6 + (side if k == 0 else -side) * 0.6 - fw * 0.2
            elbow, hand = _two_bone(shoulder, target, l1, l2, pole)
            out.append(_capsule(shoulder, elbow, 0.04 * h, eye, tx["shirt"], tn["shirt"]))
            out.append(_capsule(elbow, hand, 0.03 * h, eye, tx["skin"], tn["skin"]))
            out.append(_ellipse(hand + _unit(hand - elbow) * 0.03 * h, 0.03 * h, 0.04 * h, eye, tx["skin"],
                                tn["skin"] * 0.97))
        return out


def sample_person(sampler: Sampler, bank: TextureBank, walk: tuple[NDArray[np.float64], NDArray[np.float64]] | None
                  ) -> Person:
    """A random person (height 1.5-1.95 m, random clothes and skin tone)."""
    textures = {"shirt": bank.material("fabric"), "pants": bank.material("fabric"), "skin": bank.material("skin"),
                "hair": bank.material("fabric"), "shoes": bank.material("laminate")}
    hair = sampler.uniform("hair_shade", 0.1, 0.9)
    tints = {"shirt": np.full(3, 255.0), "pants": np.full(3, 255.0 * sampler.uniform("pants_shade", 0.3, 1.0)),
             "skin": np.full(3, 255.0), "hair": np.array([110, 80, 50]) * hair + 15, "shoes": np.full(3, 90.0)}
    offset = np.array([sampler.choice("person_side", (-1.0, 1.0)) * sampler.uniform("person_lateral_m", 0.2, 0.45),
                       0.0, sampler.uniform("person_forward_m", 0.25, 0.5)])
    return Person(height_m=sampler.uniform("person_height_m", 1.5, 1.95), textures=textures, tints=tints,
                  offset=offset, right_handed=sampler.chance("reach_right_hand", 0.5), walk=walk)
