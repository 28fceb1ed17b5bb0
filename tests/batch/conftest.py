"""Tiny videos for batch runs, and the blind detector of the bad-input corpus (fast: it finds nothing)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.badinput.conftest import model_path, tiny_frames  # noqa: F401 - model_path is a fixture
from tests.io.media import write_video


@pytest.fixture
def videos(tmp_path: Path) -> list[Path]:
    """Two 2-frame clips and a file that is not a video, in ``tmp_path/in``."""
    folder = tmp_path / "in"
    folder.mkdir()
    good = [write_video(folder / f"{name}.mp4", tiny_frames(2), codec="libx264") for name in ("a", "b")]
    bad = folder / "c.mp4"
    bad.write_text("not a video")
    return [*good, bad]
