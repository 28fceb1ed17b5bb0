"""Planar building blocks (rectangles, boxes, discs) and the parameter recorder. Frame: any, metres.

The scene is made of :class:`~arti3d.synth.render.Surface` polygons built here. :class:`Sampler` wraps
the clip's random generator and records every value it draws under a name, so that a clip's ``gt.json``
lists all of its random parameters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from arti3d.synth.render import Surface

__all__ = ["LABEL_BACK", "LABEL_DISTRACTOR", "LABEL_FRONT", "LABEL_PART", "LABEL_PERSON", "LABEL_STATIC",
           "Sampler", "box", "disc", "rect"]

#: Surface labels (``Surface.label``).
LABEL_STATIC = 0
LABEL_FRONT = 1       # outer face of the articulated panel
LABEL_BACK = 2        # inner face of the articulated panel
LABEL_PART = 3        # any other surface of the moving body (edges, handle, drawer box)
LABEL_PERSON = 4
LABEL_DISTRACTOR = 5  # closed doors/drawers that do not move (never labelled)


class Sampler:
    """The clip's random generator, recording each named draw in :attr:`record` (JSON-ready)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.record: dict[str, Any] = {}

    def _keep(self, name: str, value: Any) -> Any:
        key = name
        k = 1
        while key in self.record:
            k += 1
            key = f"{name}#{k}"
        self.record[key] = value
        return value

    def uniform(self, name: str, lo: float, hi: float) -> float:
        """A uniform float in [lo, hi)."""
        return float(self._keep(name, float(self.rng.uniform(lo, hi))))

    def integer(self, name: str, lo: int, hi: int) -> int:
        """A uniform integer in [lo, hi] (inclusive)."""
        return int(self._keep(name, int(self.rng.integers(lo, hi + 1))))

    def choice(self, name: str, options: Sequence[Any], p: Sequence[float] | None = None) -> Any:
        """One of ``options``."""
        idx = int(self.rng.choice(len(options), p=None if p is None else np.asarray(p) / np.sum(p)))
        return self._keep(name, options[idx])

    def chance(self, name: str, prob: float) -> bool:
        """True with probability ``prob``."""
        return bool(self._keep(name, bool(self.rng.random() < prob)))


def _v(x: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64).reshape(3)


def rect(corner: ArrayLike, ex: ArrayLike, ey: ArrayLike, width_m: float, height_m: float, *, texture: int,
         tint: ArrayLike = (255, 255, 255), label: int = LABEL_STATIC, gloss: float = 0.0) -> Surface:
    """Rectangle with corners c, c + w ex, c + w ex + h ey, c + h ey (ex, ey orthonormal).

    The texture's rows run along -ey from the corner c + h ey, so with ey pointing up images stand upright.
    """
    c, x, y = _v(corner), _v(ex), _v(ey)
    verts = np.stack([c, c + width_m * x, c + width_m * x + height_m * y, c + height_m * y])
    return Surface(vertices=verts, origin=c + height_m * y, u_axis=x, v_axis=-y, texture=texture,
                   tint=np.asarray(tint, dtype=np.float64), label=label, gloss=gloss)


def disc(center: ArrayLike, ex: ArrayLike, ey: ArrayLike, radius_x_m: float, radius_y_m: float, *, texture: int,
         tint: ArrayLike = (255, 255, 255), label: int = LABEL_STATIC, gloss: float = 0.0,
         segments: int = 20) -> Surface:
    """Ellipse (as a ``segments``-gon) centred at ``center`` with radii along ex and ey."""
    c, x, y = _v(center), _v(ex), _v(ey)
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    verts = c + np.cos(a)[:, None] * radius_x_m * x + np.sin(a)[:, None] * radius_y_m * y
    return Surface(vertices=verts, origin=c - radius_x_m * x + radius_y_m * y, u_axis=x, v_axis=-y,
                   texture=texture, tint=np.asarray(tint, dtype=np.float64), label=label, gloss=gloss)


def box(corner: ArrayLike, ex: ArrayLike, ey: ArrayLike, size_m: tuple[float, float, float], *, texture: int,
        tint: ArrayLike = (255, 255, 255), label: int = LABEL_STATIC, gloss: float = 0.0,
        faces: str = "fblrtd") -> list[Surface]:
    """Faces of the box spanned from ``corner`` by w ex, h ey, d ez (ez = ex x ey, the front side).

    ``faces`` picks f(ront, +ez), b(ack), l(eft, -ex), r(ight), t(op, +ey), d(own).
    """
    c, x, y = _v(corner), _v(ex), _v(ey)
    z = np.cross(x, y)
    w, h, d = size_m
    kw: dict[str, Any] = {"texture": texture, "tint": tint, "label": label, "gloss": gloss}
    out: list[Surface] = []
    if "f" in faces:
        out.append(rect(c + d * z, x, y, w, h, **kw))
    if "b" in faces:
        out.append(rect(c + w * x, -x, y, w, h, **kw))
    if "l" in faces:
        out.append(rect(c, z, y, d, h, **kw))
    if "r" in faces:
        out.append(rect(c + w * x + d * z, -z, y, d, h, **kw))
    if "t" in faces:
        out.append(rect(c + h * y + d * z, x, -z, w, d, **kw))
    if "d" in faces:
        out.append(rect(c, x, z, w, d, **kw))
    return out
