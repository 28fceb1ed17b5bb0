"""Axis-aligned boxes. Frame: pixels, xyxy with 0 <= x1 < x2 <= W (``arti3d.conventions``).

A box covers the pixel area [x1, x2) x [y1, y2); the box of a mask therefore spans from the left edge of
its leftmost pixel to the right edge of its rightmost one (torchvision's ``masks_to_boxes`` + 1).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["box_area", "box_center", "box_iou", "fill_boxes", "inside_share", "mask_to_box"]


def _boxes(b: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(b, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must have shape (N, 4) xyxy. Got {arr.shape}")
    return arr


def box_area(boxes: ArrayLike) -> NDArray[np.float64]:
    """Areas (N,) of xyxy boxes (N, 4) in px^2 (0 for empty boxes)."""
    b = _boxes(boxes, "boxes")
    return np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)


def box_center(boxes: ArrayLike) -> NDArray[np.float64]:
    """Centres (N, 2) of xyxy boxes, ((x1 + x2) / 2, (y1 + y2) / 2) as in the official code."""
    b = _boxes(boxes, "boxes")
    return np.stack([(b[:, 0] + b[:, 2]) / 2.0, (b[:, 1] + b[:, 3]) / 2.0], axis=-1)


def box_iou(boxes_a: ArrayLike, boxes_b: ArrayLike) -> NDArray[np.float64]:
    """Pairwise IoU (N, M) between xyxy boxes (N, 4) and (M, 4); 0 where the union is empty."""
    a = _boxes(boxes_a, "boxes_a")
    b = _boxes(boxes_b, "boxes_b")
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    wh = np.clip(rb - lt, 0, None)
    inter = wh[..., 0] * wh[..., 1]
    union = box_area(a)[:, None] + box_area(b)[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def inside_share(box: tuple[float, float, float, float], outer: tuple[float, float, float, float]) -> float:
    """The share of ``box``'s area inside ``outer`` (its area taken as at least 1e-9 px^2)."""
    w = max(0.0, min(box[2], outer[2]) - max(box[0], outer[0]))
    h = max(0.0, min(box[3], outer[3]) - max(box[1], outer[1]))
    area = max((box[2] - box[0]) * (box[3] - box[1]), 1e-9)
    return w * h / area


def mask_to_box(mask: ArrayLike) -> tuple[float, float, float, float] | None:
    """The xyxy box (pixel edges) enclosing a bool (H, W) mask, or None if the mask is empty."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must have shape (H, W). Got {m.shape}")
    cols = np.flatnonzero(m.any(axis=0))
    rows = np.flatnonzero(m.any(axis=1))
    if cols.size == 0:
        return None
    return (float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1))


def fill_boxes(mask: NDArray[np.bool_], boxes: Iterable[tuple[float, float, float, float]]) -> NDArray[np.bool_]:
    """``mask`` (H, W) with the pixels of each xyxy box set, in place: columns ``floor(x1) .. ceil(x2)`` and rows
    ``floor(y1) .. ceil(y2)`` (exclusive ends, every pixel the box touches), clipped to the image; returns it."""
    for x1, y1, x2, y2 in boxes:
        mask[max(0, math.floor(y1)):max(0, math.ceil(y2)), max(0, math.floor(x1)):max(0, math.ceil(x2))] = True
    return mask
