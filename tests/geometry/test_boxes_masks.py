"""Boxes and masks: IoU against slow loops, RLE round trips, polygons."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis.extra.numpy import arrays

from arti3d.geometry.boxes import box_area, box_center, box_iou, fill_boxes, inside_share, mask_to_box
from arti3d.geometry.masks import (
    Rle,
    mask_iou,
    mask_to_polygons,
    mask_to_rle,
    polygon_to_mask,
    rle_to_mask,
    simplified_outline,
)


def _slow_box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros((len(a), len(b)))
    for i, p in enumerate(a):
        for j, q in enumerate(b):
            iw = max(0.0, min(p[2], q[2]) - max(p[0], q[0]))
            ih = max(0.0, min(p[3], q[3]) - max(p[1], q[1]))
            inter = iw * ih
            union = (p[2] - p[0]) * (p[3] - p[1]) + (q[2] - q[0]) * (q[3] - q[1]) - inter
            out[i, j] = inter / union if union > 0 else 0.0
    return out


def _random_boxes(rng: np.random.Generator, n: int) -> np.ndarray:
    xy = rng.uniform(0, 500, (n, 2))
    wh = rng.uniform(1, 200, (n, 2))
    return np.concatenate([xy, xy + wh], axis=1)


def test_box_iou_matches_loop(rng: np.random.Generator) -> None:
    a, b = _random_boxes(rng, 17), _random_boxes(rng, 9)
    np.testing.assert_allclose(box_iou(a, b), _slow_box_iou(a, b), atol=1e-12)


def test_box_iou_hand_computed() -> None:
    assert box_iou([0, 0, 2, 2], [1, 1, 3, 3])[0, 0] == pytest.approx(1 / 7)
    assert box_iou([0, 0, 1, 1], [5, 5, 6, 6])[0, 0] == 0.0
    assert box_iou([0, 0, 0, 0], [0, 0, 0, 0])[0, 0] == 0.0
    np.testing.assert_allclose(box_center([[0, 0, 4, 2]]), [[2, 1]])
    np.testing.assert_allclose(box_area([[0, 0, 4, 2], [3, 3, 1, 1]]), [8, 0])
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        box_iou(np.zeros((2, 3)), np.zeros((2, 4)))


def test_mask_to_box_covers_pixel_edges() -> None:
    m = np.zeros((10, 12), bool)
    m[2:5, 3:9] = True
    assert mask_to_box(m) == (3.0, 2.0, 9.0, 5.0)
    assert mask_to_box(np.zeros((4, 4), bool)) is None


@given(arrays(np.bool_, (13, 17)))
def test_rle_round_trip(m: np.ndarray) -> None:
    rle = mask_to_rle(m)
    np.testing.assert_array_equal(rle_to_mask(rle), m)
    assert rle.area == int(m.sum())
    assert Rle.from_dict(rle.to_dict()) == rle


def test_rle_from_bad_dict() -> None:
    with pytest.raises(ValueError, match="RLE"):
        Rle.from_dict({"size": [3], "counts": "x"})


@given(arrays(np.bool_, (3, 8, 9)), arrays(np.bool_, (2, 8, 9)))
def test_mask_iou_matches_loop(a: np.ndarray, b: np.ndarray) -> None:
    fast = mask_iou(a, b)
    for i in range(3):
        for j in range(2):
            union = np.logical_or(a[i], b[j]).sum()
            expect = np.logical_and(a[i], b[j]).sum() / union if union else 0.0
            assert fast[i, j] == pytest.approx(expect)


def test_polygon_round_trip() -> None:
    m = np.zeros((50, 60), bool)
    m[10:30, 5:40] = True
    polys = mask_to_polygons(m)
    assert len(polys) == 1
    back = polygon_to_mask(polys[0], 50, 60)
    # the boundary polygon runs through the boundary pixel centres, so those pixels are kept or lost by
    # the fill rule; the interior is exact
    assert mask_iou(back, m)[0, 0] > 0.9
    np.testing.assert_array_equal(back[12:28, 7:38], True)


def test_polygon_to_mask_pixel_centres() -> None:
    # a square whose edges lie half-way between pixel centres covers exactly the pixels inside it
    m = polygon_to_mask([[1.5, 1.5], [4.5, 1.5], [4.5, 3.5], [1.5, 3.5]], 6, 6)
    expect = np.zeros((6, 6), bool)
    expect[2:4, 2:5] = True
    np.testing.assert_array_equal(m, expect)


def test_simplified_outline_keeps_a_square_and_caps_a_disc() -> None:
    square = np.zeros((40, 40), dtype=bool)
    square[10:30, 5:25] = True
    corners = simplified_outline(square, 0.75)
    assert corners is not None and len(corners) == 4
    assert {tuple(p) for p in corners.astype(int).tolist()} == {(5, 10), (24, 10), (24, 29), (5, 29)}
    yy, xx = np.mgrid[:200, :200]
    disc = (xx - 100) ** 2 + (yy - 100) ** 2 < 90**2
    fine = simplified_outline(disc, 0.1)
    capped = simplified_outline(disc, 0.1, max_vertices=12)
    assert fine is not None and capped is not None and len(fine) > 12 >= len(capped) >= 3
    assert simplified_outline(np.zeros((8, 8), dtype=bool), 0.75) is None


def test_fill_boxes_sets_every_pixel_a_box_touches_clipped_to_the_image() -> None:
    mask = np.zeros((6, 8), dtype=bool)
    out = fill_boxes(mask, [(1.5, 0.2, 3.0, 2.0), (-2.0, 4.5, 0.5, 9.0)])
    assert out is mask  # in place
    expected = np.zeros((6, 8), dtype=bool)
    expected[0:2, 1:3] = True  # columns 1-2, rows 0-1
    expected[4:6, 0:1] = True  # cut by the left and bottom edges
    assert np.array_equal(mask, expected)
    assert mask_to_box(fill_boxes(np.zeros((6, 8), dtype=bool), [(2.0, 1.0, 5.0, 4.0)])) == (2.0, 1.0, 5.0, 4.0)


def test_inside_share_is_the_share_of_the_first_box_inside_the_second() -> None:
    region = (10.0, 10.0, 30.0, 30.0)
    assert inside_share(region, (0.0, 0.0, 40.0, 40.0)) == 1.0
    assert inside_share(region, (0.0, 0.0, 18.0, 40.0)) == pytest.approx(0.4)
    assert inside_share((0.0, 0.0, 18.0, 40.0), region) == pytest.approx(160.0 / 720.0)  # not symmetric
    assert inside_share(region, (40.0, 40.0, 60.0, 60.0)) == 0.0
