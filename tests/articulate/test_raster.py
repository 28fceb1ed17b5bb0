"""Span rasteriser and IoU evaluator against full-frame loops (``polygon_to_mask``, explicit IoU)."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.articulate.hypotheses import mask_outline_px
from arti3d.articulate.raster import CropBox, SpanIouEvaluator, convex_spans
from arti3d.geometry.masks import polygon_to_mask

H, W = 120, 160


def _convex(rng: np.random.Generator, spread: float = 60.0) -> np.ndarray:
    centre = rng.uniform([-20, -20], [W + 20, H + 20])
    pts = centre + rng.uniform(-spread, spread, (9, 2))
    return cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(np.float64)


def _ellipse_polygon(rng: np.random.Generator, vertices: int = 6) -> np.ndarray:
    """A convex polygon with a fixed vertex count: sorted angles on a random ellipse, partly off the image."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, vertices))
    centre = rng.uniform([0, 0], [W, H])
    radii = rng.uniform(10, 60, 2)
    return centre + np.stack([radii[0] * np.cos(angles), radii[1] * np.sin(angles)], axis=1)


def _spans_to_mask(left: np.ndarray, right: np.ndarray, rows: np.ndarray) -> np.ndarray:
    out = np.zeros((H, W), dtype=bool)
    for r, a, b in zip(rows.astype(int), left, right, strict=True):
        out[r, a:b] = True
    return out


def test_spans_reproduce_polygon_to_mask(rng: np.random.Generator) -> None:
    rows = np.arange(H, dtype=np.float64)
    polys = [_convex(rng) for _ in range(60)]
    polys += [np.array([[10.0, 10.0], [50.0, 10.0], [50.0, 40.0], [10.0, 40.0]])]  # integer vertices, half-open edges
    for poly in polys:
        left, right = convex_spans(poly[None], rows, W)
        np.testing.assert_array_equal(_spans_to_mask(left[0], right[0], rows), polygon_to_mask(poly, H, W))


def test_spans_of_non_finite_polygons_are_empty() -> None:
    poly = np.array([[[10.0, 10.0], [np.nan, 20.0], [30.0, 40.0]]])
    left, right = convex_spans(poly, np.arange(H, dtype=np.float64), W)
    assert np.all(left == right)


def _slow_iou(poly: np.ndarray, mask: np.ndarray, occ: np.ndarray) -> float:
    p = polygon_to_mask(poly, H, W) & ~occ
    m = mask & ~occ
    union = (p | m).sum()
    return float((p & m).sum() / union) if union else 0.0


def test_evaluator_matches_the_full_frame_loop(rng: np.random.Generator) -> None:
    crop = CropBox(row0=20, col0=30, height=70, width=90, image_height=H, image_width=W)
    masks_full = np.zeros((4, H, W), dtype=bool)
    occ_full = np.zeros((4, H, W), dtype=bool)
    for t in range(4):
        masks_full[t, 20:90, 30:120] = polygon_to_mask(_convex(rng, 30.0) * 0.4 + [50, 40], H, W)[20:90, 30:120]
        occ_full[t, 20:90, 30 + 10 * t:45 + 10 * t] = t % 2 == 1
    masks = masks_full[:, 20:90, 30:120]
    occ = occ_full[:, 20:90, 30:120]
    ev = SpanIouEvaluator(masks, crop, occ)
    polys = np.stack([_ellipse_polygon(rng) for _ in range(12)])
    shared = ev.shared(polys)
    slow = np.array([[_slow_iou(p, masks_full[t], occ_full[t]) for p in polys] for t in range(4)])
    np.testing.assert_allclose(shared, slow, atol=1e-12)
    per_frame = ev.per_frame(np.stack([polys[:5]] * 4))
    np.testing.assert_allclose(per_frame, slow[:, :5], atol=1e-12)
    subset = ev.per_frame(np.stack([polys[5:8]] * 2), frames=np.array([3, 1]))
    np.testing.assert_allclose(subset, slow[[3, 1], 5:8], atol=1e-12)


def test_outline_of_a_convex_mask_rasterises_back_to_it(rng: np.random.Generator) -> None:
    for _ in range(20):
        mask = polygon_to_mask(_convex(rng, 40.0) * 0.5 + [40, 30], H, W)
        if mask.sum() < 30:
            continue
        outline = mask_outline_px(mask)
        assert outline is not None
        again = polygon_to_mask(outline, H, W)
        # the outline sits half a pixel outside the boundary pixels: the mask comes back, give or take the
        # pixels of the 0.35 px simplification along slanted edges
        assert (again & mask).sum() / mask.sum() > 0.97
        assert (again ^ mask).sum() <= 0.06 * mask.sum() + 4


@settings(max_examples=60, deadline=None)
@given(cx=st.floats(-40, W + 40), cy=st.floats(-40, H + 40), rx=st.floats(0.5, 90), ry=st.floats(0.5, 90),
       phase=st.floats(0, 6.3), vertices=st.integers(3, 12))
def test_spans_equal_polygon_to_mask_property(cx: float, cy: float, rx: float, ry: float, phase: float,
                                              vertices: int) -> None:
    angles = phase + np.linspace(0, 2 * np.pi, vertices, endpoint=False)
    poly = np.stack([cx + rx * np.cos(angles), cy + ry * np.sin(angles)], axis=1)
    rows = np.arange(H, dtype=np.float64)
    left, right = convex_spans(poly[None], rows, W)
    np.testing.assert_array_equal(_spans_to_mask(left[0], right[0], rows), polygon_to_mask(poly, H, W))
