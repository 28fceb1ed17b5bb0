"""The public API is exactly what is listed here (kornia's test_api_surface)."""

from __future__ import annotations

import arti3d

EXPECTED = {"Arti3dError", "Articulation", "Camera", "Detector", "FrameDetection", "RunConfig", "Track", "VideoResult",
            "__version__", "analyze"}


def test_public_api() -> None:
    assert set(arti3d.__all__) == EXPECTED
    for name in arti3d.__all__:
        assert hasattr(arti3d, name)
