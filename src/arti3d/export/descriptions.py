"""Words for numbers a reader would otherwise decode: what an axis direction means, signed values without ``-0.0``.

Frame: the level camera frame of ``arti3d.conventions`` (the camera frame turned so that y points down the room's
vertical, ``Articulation.up_direction``), so that "vertical" and "horizontal" are the room's: a door's hinge seen
by a camera pitched down onto it is still vertical. Where the up direction is unknown they are the image's (the
camera frame itself), which are the world's only when the camera is held upright; the numbers in result.json (in
the camera frame) are the reference.

Rotation: the hinge is *vertical* within 30 degrees of the image's vertical (a door, a fridge), *horizontal*
within 30 degrees of the image plane's horizontal or of the viewing direction (an oven door, a laptop lid,
a box flap), else *tilted* (its angle from the vertical is given). Translation: the part *slides* along its
axis: toward or away from the camera (a drawer seen from the front), left-right or up-down, whichever
component dominates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from arti3d.conventions import camera_to_level
from arti3d.results import Articulation, MotionType

__all__ = ["TILT_LIMIT_DEG", "describe_axis", "format_range", "format_value"]

#: An axis within this many degrees of an image direction is called by that direction's name.
TILT_LIMIT_DEG = 30.0


def describe_axis(kind: MotionType, direction: Sequence[float], up: Sequence[float] | None = None) -> str:
    """A few words for an axis direction in the camera frame, given the room's up direction there when known (see
    the module docstring).

    >>> describe_axis("rotation", (0.02, -0.99, 0.1))
    'vertical hinge'
    >>> describe_axis("rotation", (1.0, 0.0, 0.05))
    'horizontal hinge (left-right)'
    >>> describe_axis("translation", (0.1, 0.05, -0.99))
    'slides toward the camera'
    >>> describe_axis("rotation", (0.0, 0.6, 0.8), up=(0.0, -0.6, -0.8))  # a camera looking down 53 deg
    'vertical hinge'
    """
    d = camera_to_level(np.asarray(direction, dtype=np.float64), up)
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    x, y, z = (float(v) for v in d)
    limit = math.cos(math.radians(TILT_LIMIT_DEG))
    if kind == "rotation":
        if abs(y) >= limit:
            return "vertical hinge"
        if abs(x) >= limit:
            return "horizontal hinge (left-right)"
        if abs(z) >= limit:
            return "horizontal hinge (along the view)"
        if abs(y) <= math.sin(math.radians(TILT_LIMIT_DEG)):
            return "horizontal hinge"
        return f"tilted hinge ({math.degrees(math.acos(min(1.0, abs(y)))):.0f} deg from vertical)"
    big = int(np.argmax(np.abs(d)))
    mostly = "" if abs(d[big]) >= limit else "mostly "
    if big == 2:
        return f"slides {mostly}{'toward' if z < 0 else 'away from'} the camera"
    if big == 0:
        return f"slides {mostly}left-right"
    return f"slides {mostly}up-down"


def format_value(value: float, unit: str) -> str:
    """``value`` with its unit, 1 decimal for degrees and 3 for metres, never ``-0.0``.

    >>> format_value(-0.01, "deg")
    '0.0 deg'
    """
    digits = 1 if unit == "deg" else 3
    rounded = round(float(value), digits) + 0.0  # + 0.0 turns -0.0 into 0.0
    return f"{rounded:.{digits}f} {unit}"


def format_range(art: Articulation) -> str:
    """``first -> last (min..max) unit`` of an articulation's per-frame values, e.g. ``0.0 -> 58.3 deg``."""
    unit = "deg" if art.kind == "rotation" else "m"
    values = np.asarray(art.angle_deg if art.kind == "rotation" else art.displacement_m, dtype=np.float64)
    first, last = format_value(values[0], unit), format_value(values[-1], unit)
    lo, hi = format_value(values.min(), unit), format_value(values.max(), unit)
    text = f"{first.split()[0]} -> {last}"
    if lo not in (first, last) or hi not in (first, last):
        text += f" (range {lo.split()[0]}..{hi})"
    return text
