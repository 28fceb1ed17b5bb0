"""Shared fixtures: a seeded rng, the default camera, and the optional real data beside the checkout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arti3d.geometry.camera import Camera

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test is deterministic."""
    return np.random.default_rng(20220)


@pytest.fixture
def camera() -> Camera:
    """The default camera at 640x480 (the official ScanNet K)."""
    return Camera.default(640, 480)


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data`` (real videos and frames); skips the test when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"{SHARED_DATA} is absent (real data is only beside the developers' checkout)")
    return SHARED_DATA
