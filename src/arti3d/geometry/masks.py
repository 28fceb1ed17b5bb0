"""Binary masks: IoU, COCO run-length encoding, polygons. Frame: pixels (``arti3d.conventions``).

Masks are bool arrays (H, W). The RLE is COCO's compressed form (pycocotools), stored as
:class:`Rle` (size (H, W) and the ASCII ``counts`` string) so that records stay small and hashable.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pycocotools import mask as coco_mask

__all__ = ["Rle", "mask_iou", "resize_mask", "mask_to_polygons", "mask_to_rle", "polygon_to_mask", "rle_to_mask",
           "simplified_outline"]


@dataclass(frozen=True, slots=True)
class Rle:
    """COCO compressed run-length encoding of a bool mask.

    Attributes:
        height: mask height in pixels.
        width: mask width in pixels.
        counts: COCO's compressed counts string.
    """

    height: int
    width: int
    counts: str

    def to_dict(self) -> dict[str, object]:
        """COCO's JSON form: ``{"size": [H, W], "counts": str}``."""
        return {"size": [self.height, self.width], "counts": self.counts}

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Rle:
        """Inverse of :meth:`to_dict`."""
        size = data["size"]
        counts = data["counts"]
        if not (isinstance(size, list | tuple) and len(size) == 2 and isinstance(counts, str)):
            raise ValueError(f"RLE must be {{'size': [H, W], 'counts': str}}. Got keys {sorted(data)}")
        return cls(int(size[0]), int(size[1]), counts)

    def decode(self) -> NDArray[np.bool_]:
        """The bool (H, W) mask."""
        return rle_to_mask(self)

    @property
    def area(self) -> int:
        """Number of pixels in the mask."""
        return int(coco_mask.area({"size": [self.height, self.width], "counts": self.counts.encode("ascii")}))


def mask_to_rle(mask: ArrayLike) -> Rle:
    """COCO compressed RLE of a bool (H, W) mask."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask must have shape (H, W). Got {m.shape}")
    # pycocotools wants a column-major uint8 array; a bool array is reinterpreted without a copy and a
    # transposed C array (``resize_mask``) is already column-major, so large masks encode fast.
    m8 = m.view(np.uint8) if m.dtype == np.bool_ else m.astype(np.uint8, copy=False)
    enc = coco_mask.encode(np.asfortranarray(m8))
    return Rle(int(m.shape[0]), int(m.shape[1]), enc["counts"].decode("ascii"))


def resize_mask(mask: ArrayLike, width: int, height: int) -> NDArray[np.bool_]:
    """Nearest-neighbour resize of a bool (H, W) mask to (height, width), returned column-major.

    Column-major output makes :func:`mask_to_rle` of large masks (e.g. 8000x8000) copy-free.
    """
    m = np.asarray(mask, dtype=np.uint8)
    if m.ndim != 2:
        raise ValueError(f"mask must have shape (H, W). Got {m.shape}")
    out = cv2.resize(np.ascontiguousarray(m.T), (height, width), interpolation=cv2.INTER_NEAREST)
    return (out.T != 0) if out.max(initial=0) > 1 else out.T.view(np.bool_)


def rle_to_mask(rle: Rle) -> NDArray[np.bool_]:
    """Decode an :class:`Rle` to a bool (H, W) mask."""
    out = coco_mask.decode({"size": [rle.height, rle.width], "counts": rle.counts.encode("ascii")})
    return out.astype(bool)


def mask_iou(masks_a: ArrayLike, masks_b: ArrayLike) -> NDArray[np.float64]:
    """Pairwise IoU (N, M) between bool masks (N, H, W) and (M, H, W); single (H, W) masks allowed.

    Two empty masks have IoU 0.
    """
    a = np.asarray(masks_a, dtype=bool)
    b = np.asarray(masks_b, dtype=bool)
    a = a[None] if a.ndim == 2 else a
    b = b[None] if b.ndim == 2 else b
    if a.ndim != 3 or b.ndim != 3 or a.shape[1:] != b.shape[1:]:
        raise ValueError(f"masks must be (N, H, W) and (M, H, W) of one size. Got {a.shape} and {b.shape}")
    fa = a.reshape(a.shape[0], -1).astype(np.float32)
    fb = b.reshape(b.shape[0], -1).astype(np.float32)
    inter = fa @ fb.T
    union = fa.sum(1)[:, None] + fb.sum(1)[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0).astype(np.float64)


def mask_to_polygons(mask: ArrayLike, min_area_px: float = 1.0) -> list[NDArray[np.float64]]:
    """Outer boundary polygons (K_i, 2) in (u, v) pixel centres of a bool (H, W) mask, largest first."""
    m = np.asarray(mask, dtype=np.uint8)
    if m.ndim != 2:
        raise ValueError(f"mask must have shape (H, W). Got {m.shape}")
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    scored = [(float(cv2.contourArea(c)), c.reshape(-1, 2).astype(np.float64)) for c in contours]
    scored = [(area, poly) for area, poly in scored if area >= min_area_px]
    scored.sort(key=lambda item: -item[0])
    return [poly for _, poly in scored]


def simplified_outline(mask: ArrayLike, epsilon_px: float, max_vertices: int | None = None
                       ) -> NDArray[np.float64] | None:
    """The largest outer polygon of ``mask`` simplified by Douglas-Peucker at ``epsilon_px`` (the tolerance grown
    1.5x at a time until at most ``max_vertices`` remain, when given), (K, 2) (u, v); None when no polygon of at
    least 3 vertices remains."""
    polygons = mask_to_polygons(mask)
    if not polygons:
        return None
    poly = polygons[0].astype(np.float32).reshape(-1, 1, 2)
    eps = epsilon_px
    simple = cv2.approxPolyDP(poly, eps, True).reshape(-1, 2)
    while max_vertices is not None and len(simple) > max_vertices:
        eps *= 1.5
        simple = cv2.approxPolyDP(poly, eps, True).reshape(-1, 2)
    return simple.astype(np.float64) if len(simple) >= 3 else None


def polygon_to_mask(polygon_px: ArrayLike, height: int, width: int) -> NDArray[np.bool_]:
    """Rasterise a polygon (K, 2) of (u, v) coordinates to a bool (H, W) mask, exactly by pixel centres.

    Pixel (u, v) is inside when its centre lies inside the polygon (even-odd rule), with the half-open
    convention x_left <= u < x_right on each row and y_min <= v < y_max, so two polygons sharing an
    edge never both claim a pixel. Scanline, vectorised over rows and edges.
    """
    poly = np.asarray(polygon_px, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2:
        raise ValueError(f"polygon must have shape (K, 2). Got {poly.shape}")
    out = np.zeros((height, width), dtype=bool)
    if len(poly) < 3 or not np.all(np.isfinite(poly)):
        return out
    v_lo = max(0, int(np.ceil(poly[:, 1].min())))
    v_hi = min(height - 1, int(np.ceil(poly[:, 1].max())) - 1)
    if v_hi < v_lo:
        return out
    rows = np.arange(v_lo, v_hi + 1, dtype=np.float64)
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    ylo, yhi = np.minimum(y0, y1), np.maximum(y0, y1)
    crosses = (rows[:, None] >= ylo[None]) & (rows[:, None] < yhi[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rows[:, None] - y0[None]) / (y1 - y0)[None]
    xs = np.where(crosses, x0[None] + t * (x1 - x0)[None], np.inf)
    xs.sort(axis=1)
    counts = crosses.sum(axis=1)
    diff = np.zeros((rows.size, width + 1), dtype=np.int32)
    r_idx = np.arange(rows.size)
    for k in range(0, int(counts.max()) - 1, 2):
        valid = counts > k + 1
        a = np.clip(np.ceil(xs[valid, k]), 0, width).astype(np.int64)
        b = np.clip(np.ceil(xs[valid, k + 1]), 0, width).astype(np.int64)
        np.add.at(diff, (r_idx[valid], a), 1)
        np.add.at(diff, (r_idx[valid], b), -1)
    out[v_lo:v_hi + 1] = np.cumsum(diff[:, :width], axis=1) > 0
    return out
