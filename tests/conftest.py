"""Shared fixtures: a seeded rng, the default camera, and the optional real data beside the checkout.

Property tests (hypothesis) draw the same examples on every run (profile ``deterministic``, no example database),
so that CI on a clean clone cannot fail by the luck of a draw; ``ARTI3D_HYPOTHESIS_PROFILE=explore`` draws new
ones for a search.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from arti3d.geometry.camera import Camera

settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("ARTI3D_HYPOTHESIS_PROFILE", "deterministic"))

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
