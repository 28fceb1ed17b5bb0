"""Fast reprojection IoU of convex polygons against a track's masks. Frame: pixels (``arti3d.conventions``).

The part is a planar convex segment, so its projection is a convex polygon and each image row of the
polygon is one span of pixel centres. Rasterising a candidate therefore costs one (left, right) pair per
row, and its intersection with a mask is two look-ups in the mask's row-wise prefix sums: no image is
ever drawn. The spans follow :func:`arti3d.geometry.masks.polygon_to_mask` exactly (pixel centres,
half-open ``ceil(x_left) <= u < ceil(x_right)`` and ``y_min <= v < y_max``), so the IoU is the same
number a full-frame rasterisation gives.

Masks and occluders live in a crop of the frame (``CropBox``); pixels outside it are assumed empty
(detector masks lie inside their boxes; occluder pixels outside the crop are not ignored). Polygon
pixels are counted over the whole image, so a candidate leaving the crop is still penalised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["CropBox", "SpanIouEvaluator", "convex_spans"]

#: Candidates evaluated per vectorised chunk (bounds the temporaries to a few tens of MB).
_CHUNK_POLYGONS = 256


@dataclass(frozen=True, slots=True)
class CropBox:
    """Rows [row0, row0 + height) and columns [col0, col0 + width) of an image of ``image_size`` (H, W)."""

    row0: int
    col0: int
    height: int
    width: int
    image_height: int
    image_width: int


def _row_range(polygons_px: NDArray[np.float64], crop: CropBox) -> NDArray[np.float64]:
    """Image rows that the crop or any polygon can touch, as float pixel-centre rows."""
    ys = polygons_px[..., 1]
    finite = ys[np.isfinite(ys)]
    lo, hi = crop.row0, crop.row0 + crop.height - 1
    if finite.size:
        lo = min(lo, max(0, int(np.ceil(finite.min()))))
        hi = max(hi, min(crop.image_height - 1, int(np.ceil(finite.max())) - 1))
    return np.arange(lo, hi + 1, dtype=np.float64)


def convex_spans(polygons_px: NDArray[np.float64], rows: NDArray[np.float64],
                 width: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per-row pixel spans [left, right) of convex polygons (N, V, 2) on consecutive ``rows`` (R,): two (N, R).

    Columns are clipped to [0, ``width``]; an empty row has left == right. Polygons with a non-finite
    vertex (e.g. a vertex behind the camera) are empty everywhere.

    A convex polygon's boundary crosses each row once on an edge going down and once on an edge going
    up (half-open rows y_lo <= v < y_hi, as ``polygon_to_mask``), so each edge only visits its own rows
    and writes them directly: the work is proportional to the polygons' heights, not rows x edges.
    """
    n, v = polygons_px.shape[:2]
    r_count = rows.size
    row0 = int(rows[0]) if r_count else 0
    bad = ~np.all(np.isfinite(polygons_px), axis=(-1, -2))
    poly = np.where(bad[:, None, None], 0.0, polygons_px)
    x0, y0 = poly[..., 0].ravel(), poly[..., 1].ravel()
    x1 = np.roll(poly[..., 0], -1, axis=-1).ravel()
    y1 = np.roll(poly[..., 1], -1, axis=-1).ravel()
    first = np.clip(np.ceil(np.minimum(y0, y1)), row0, row0 + r_count).astype(np.int64)
    stop = np.clip(np.ceil(np.maximum(y0, y1)), row0, row0 + r_count).astype(np.int64)
    counts = np.where(np.repeat(bad, v), 0, np.maximum(stop - first, 0))
    edge = np.repeat(np.arange(n * v), counts)
    ends = np.cumsum(counts)
    row = first[edge] + (np.arange(edge.size) - (ends - counts)[edge])
    t = (row - y0[edge]) / (y1 - y0)[edge]
    xs = x0[edge] + t * (x1 - x0)[edge]
    down = (y1 > y0)[edge]
    slot = (edge // v) * r_count + (row - row0)
    x_down = np.full(n * r_count, np.nan)
    x_up = np.full(n * r_count, np.nan)
    x_down[slot[down]] = xs[down]
    x_up[slot[~down]] = xs[~down]
    with np.errstate(invalid="ignore"):
        x_left = np.fmin(x_down, x_up)
        x_right = np.fmax(x_down, x_up)
    both = np.isfinite(x_down) & np.isfinite(x_up)
    left = np.where(both, np.clip(np.ceil(np.where(both, x_left, 0.0)), 0, width), 0).astype(np.int64)
    right = np.where(both, np.clip(np.ceil(np.where(both, x_right, 0.0)), 0, width), 0).astype(np.int64)
    right = np.maximum(right, left)
    return left.reshape(n, r_count), right.reshape(n, r_count)


class SpanIouEvaluator:
    """IoU between candidate polygons and the T masks of one track, occluder pixels ignored.

    IoU = |M' ∩ P| / (|M'| + |P'| - |M' ∩ P|) with M' = mask minus occluder, P' = polygon minus
    occluder (both counted in pixels), 0 when the union is empty.

    Args:
        masks: (T, h, w) bool, the track's masks inside ``crop``.
        crop: where the crop lies in the image.
        occluders: optional (T, h, w) bool, pixels to ignore (e.g. a person), inside ``crop``.
    """

    def __init__(self, masks: NDArray[np.bool_], crop: CropBox, occluders: NDArray[np.bool_] | None = None) -> None:
        if masks.ndim != 3 or masks.shape[1:] != (crop.height, crop.width):
            raise ValueError(f"masks must be (T, {crop.height}, {crop.width}). Got {masks.shape}")
        self.crop = crop
        self.num_frames = int(masks.shape[0])
        visible = masks if occluders is None else masks & ~occluders
        self._row_len = crop.width + 1
        self._cum_mask = self._prefix(visible)
        self._mask_area = visible.reshape(self.num_frames, -1).sum(axis=1).astype(np.float64)
        self._cum_occ = None if occluders is None or not occluders.any() else self._prefix(occluders)

    def _prefix(self, stack: NDArray[np.bool_]) -> NDArray[np.int32]:
        out = np.zeros((stack.shape[0], stack.shape[1], self._row_len), dtype=np.int32)
        np.cumsum(stack, axis=2, dtype=np.int32, out=out[:, :, 1:])
        return out.reshape(stack.shape[0], -1)

    def _local(self, rows: NDArray[np.float64], left: NDArray[np.int64],
               right: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Flat prefix-sum indices (..., h) of the span ends on the crop's rows."""
        c = self.crop
        first = int(c.row0 - rows[0])
        sel = slice(first, first + c.height)
        base = (np.arange(c.height, dtype=np.int64) * self._row_len)
        lo = np.clip(left[..., sel] - c.col0, 0, c.width) + base
        hi = np.clip(right[..., sel] - c.col0, 0, c.width) + base
        return lo, hi

    def _iou(self, inter: NDArray[np.float64], area: NDArray[np.float64],
             occ: NDArray[np.float64] | None, mask_area: NDArray[np.float64]) -> NDArray[np.float64]:
        poly = area if occ is None else area - occ
        union = mask_area + poly - inter
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)

    def shared(self, polygons_px: NDArray[np.float64]) -> NDArray[np.float64]:
        """IoU (T, C) of every frame's mask with each of C polygons (C, V, 2)."""
        out = np.empty((self.num_frames, polygons_px.shape[0]))
        for start in range(0, polygons_px.shape[0], _CHUNK_POLYGONS):
            chunk = polygons_px[start:start + _CHUNK_POLYGONS]
            rows = _row_range(chunk, self.crop)
            left, right = convex_spans(chunk, rows, self.crop.image_width)
            area = (right - left).sum(axis=1).astype(np.float64)
            lo, hi = self._local(rows, left, right)
            shape = (self.num_frames, *lo.shape)
            inter = (np.take(self._cum_mask, hi.ravel(), axis=1) - np.take(self._cum_mask, lo.ravel(), axis=1))
            inter = inter.reshape(shape).sum(axis=2, dtype=np.float64)
            occ = None
            if self._cum_occ is not None:
                occ = (np.take(self._cum_occ, hi.ravel(), axis=1) - np.take(self._cum_occ, lo.ravel(), axis=1))
                occ = occ.reshape(shape).sum(axis=2, dtype=np.float64)
            out[:, start:start + chunk.shape[0]] = self._iou(inter, area[None], occ, self._mask_area[:, None])
        return out

    def per_frame(self, polygons_px: NDArray[np.float64],
                  frames: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """IoU (F, C) of frame ``frames[f]``'s mask with its own C candidate polygons (F, C, V, 2).

        ``frames`` defaults to all T frames in order.
        """
        which = np.arange(self.num_frames, dtype=np.int64) if frames is None else np.asarray(frames, dtype=np.int64)
        t_count, c_count = polygons_px.shape[:2]
        if t_count != which.size:
            raise ValueError(f"per_frame needs one candidate set per selected frame ({which.size}). Got {t_count}")
        flat = polygons_px.reshape(t_count * c_count, *polygons_px.shape[2:])
        frame_of = np.repeat(which, c_count)
        out = np.empty(t_count * c_count)
        stride = self._cum_mask.shape[1]
        cum = self._cum_mask.ravel()
        cum_o = None if self._cum_occ is None else self._cum_occ.ravel()
        for start in range(0, flat.shape[0], _CHUNK_POLYGONS):
            chunk = flat[start:start + _CHUNK_POLYGONS]
            rows = _row_range(chunk, self.crop)
            left, right = convex_spans(chunk, rows, self.crop.image_width)
            area = (right - left).sum(axis=1).astype(np.float64)
            lo, hi = self._local(rows, left, right)
            frames_here = frame_of[start:start + chunk.shape[0]]
            offs = (frames_here * stride)[:, None]
            inter = (cum[hi + offs] - cum[lo + offs]).sum(axis=1, dtype=np.float64)
            occ = None if cum_o is None else (cum_o[hi + offs] - cum_o[lo + offs]).sum(axis=1, dtype=np.float64)
            out[start:start + chunk.shape[0]] = self._iou(inter, area, occ, self._mask_area[frames_here])
        return out.reshape(t_count, c_count)
