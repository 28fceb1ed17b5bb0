"""The flow stage's camera-compensated residual: the whole-map version equals the point-wise one."""

from __future__ import annotations

import numpy as np

from arti3d.flow import PairFlow


def test_residual_magnitude_equals_the_pointwise_residual(rng: np.random.Generator) -> None:
    h, w, scale = 30, 40, 0.5
    hom = np.array([[1.01, 0.02, 3.0], [-0.01, 0.99, -2.0], [1e-4, -2e-4, 1.0]])
    pair = PairFlow(source=0, target=1, flow=rng.normal(size=(h, w, 2)).astype(np.float16), scale=scale,
                    homography=hom, background_inliers=50, texture=np.zeros((h, w), np.float16))
    rows, cols = np.mgrid[0:h, 0:w]
    pts = np.stack([cols.ravel(), rows.ravel()], axis=1) / scale  # the analysis pixel centres, working pixels
    # residual_px interpolates the flow bilinearly: at pixel centres that is the stored value
    expected = np.linalg.norm(pair.residual_px(pts), axis=1).reshape(h, w) * scale
    got = pair.residual_magnitude()
    assert got.shape == (h, w) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-5)  # float32 tolerance
