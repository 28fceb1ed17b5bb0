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
    total = int(counts.sum())
    # per visited (edge, row): the row index, and the edge's values repeated (cheaper than gathers)
    starts = np.cumsum(counts) - counts
    row = np.arange(total, dtype=np.int64) + np.repeat(first - starts, counts)
    y0r = np.repeat(y0, counts)
    t = (row - y0r) / np.repeat(y1 - y0, counts)
    xs = np.repeat(x0, counts) + t * np.repeat(x1 - x0, counts)
    down = np.repeat(y1 > y0, counts)
    slot = np.repeat((np.arange(n * v) // v) * r_count - row0, counts) + row
    x_down = np.zeros(n * r_count)  # rows without crossings keep 0, 0: an empty span
    x_up = np.zeros(n * r_count)
    x_down[slot[down]] = xs[down]
    x_up[slot[~down]] = xs[~down]
    left = np.clip(np.ceil(np.minimum(x_down, x_up)), 0, width).astype(np.int64)
    right = np.clip(np.ceil(np.maximum(x_down, x_up)), 0, width).astype(np.int64)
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
        self._row_len = crop.width + 1
        occluded = (np.zeros(self.num_frames, dtype=bool) if occluders is None
                    else occluders.reshape(self.num_frames, -1).any(axis=1))
        visible = masks.copy()
        if occluded.any():
            visible[occluded] &= ~occluders[occluded]  # type: ignore[index]
        self._cum_mask = self._prefix(visible)
        self._mask_area = visible.reshape(self.num_frames, -1).sum(axis=1).astype(np.float64)
        #: frames with occluder pixels, and each frame's row in ``_cum_occ`` (the last row is all zeros)
        self._occluded = np.flatnonzero(occluded)
        self._occ_row = np.full(self.num_frames, self._occluded.size, dtype=np.int64)
        self._occ_row[self._occluded] = np.arange(self._occluded.size)
        self._cum_occ = None
        if self._occluded.size:
            stack = np.zeros((self._occluded.size + 1, crop.height, crop.width), dtype=bool)
            stack[:-1] = occluders[self._occluded]  # type: ignore[index]
            self._cum_occ = self._prefix(stack)

    def _prefix(self, stack: NDArray[np.bool_]) -> NDArray[np.int16] | NDArray[np.int32]:
        """Row-wise prefix sums, flattened to (N, h * (w + 1)); int16 while a row count fits."""
        dtype = np.int16 if self._row_len < np.iinfo(np.int16).max else np.int32
        out = np.zeros((stack.shape[0], stack.shape[1], self._row_len), dtype=dtype)
        np.cumsum(stack, axis=2, dtype=dtype, out=out[:, :, 1:])
        return out.reshape(stack.shape[0], -1)

    def _spans(self, polygons_px: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        """(polygon areas (N,) in px, flat prefix-sum indices (N, h) of the span ends on the crop's rows)."""
        c = self.crop
        rows = _row_range(polygons_px, c)
        left, right = convex_spans(polygons_px, rows, c.image_width)
        area = (right - left).sum(axis=1).astype(np.float64)
        first = int(c.row0 - rows[0])
        sel = slice(first, first + c.height)
        base = np.arange(c.height, dtype=np.int64) * self._row_len
        lo = np.clip(left[:, sel] - c.col0, 0, c.width) + base
        hi = np.clip(right[:, sel] - c.col0, 0, c.width) + base
        return area, lo, hi

    @staticmethod
    def _iou(inter: NDArray[np.float64], poly_area: NDArray[np.float64],
             mask_area: NDArray[np.float64]) -> NDArray[np.float64]:
        union = mask_area + poly_area - inter
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)

    def shared(self, polygons_px: NDArray[np.float64], frames: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """IoU (F, C) of the masks of ``frames`` (default: all T) with each of C polygons (C, V, 2)."""
        which = np.arange(self.num_frames) if frames is None else np.asarray(frames, dtype=np.int64)
        cum_mask = self._cum_mask if frames is None else self._cum_mask[which]
        occ_rows = self._occ_row[which]
        has_occ = occ_rows < self._occluded.size
        out = np.empty((which.size, polygons_px.shape[0]))
        for start in range(0, polygons_px.shape[0], _CHUNK_POLYGONS):
            chunk = polygons_px[start:start + _CHUNK_POLYGONS]
            area, lo, hi = self._spans(chunk)
            lo_f, hi_f = lo.ravel(), hi.ravel()
            inter = (np.take(cum_mask, hi_f, axis=1) - np.take(cum_mask, lo_f, axis=1))
            inter = inter.reshape(which.size, *lo.shape).sum(axis=2, dtype=np.float64)
            poly_area = np.broadcast_to(area[None], inter.shape).copy()
            if self._cum_occ is not None and has_occ.any():
                cum_o = self._cum_occ[occ_rows[has_occ]]
                occ = (np.take(cum_o, hi_f, axis=1) - np.take(cum_o, lo_f, axis=1))
                poly_area[has_occ] -= occ.reshape(int(has_occ.sum()), *lo.shape).sum(axis=2, dtype=np.float64)
            out[:, start:start + chunk.shape[0]] = self._iou(inter, poly_area, self._mask_area[which][:, None])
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
            area, lo, hi = self._spans(chunk)
            frames_here = frame_of[start:start + chunk.shape[0]]
            offs = (frames_here * stride)[:, None]
            inter = (cum[hi + offs] - cum[lo + offs]).sum(axis=1, dtype=np.float64)
            if cum_o is not None:
                offs_o = (self._occ_row[frames_here] * stride)[:, None]
                area = area - (cum_o[hi + offs_o] - cum_o[lo + offs_o]).sum(axis=1, dtype=np.float64)
            out[start:start + chunk.shape[0]] = self._iou(inter, area, self._mask_area[frames_here])
        return out.reshape(t_count, c_count)
