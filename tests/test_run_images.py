"""``arti3d run`` on images: one clock (fps and timestamps agree), each image's own pixels, skipped formats named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arti3d.cli.main import main
from arti3d.pipeline import RunConfig, analyze
from tests.badinput.conftest import NoDetections, model_path  # noqa: F401 - model_path is a fixture


def _folder(path: Path, sizes: list[tuple[int, int]]) -> Path:
    path.mkdir()
    rng = np.random.default_rng(0)
    for i, (w, h) in enumerate(sizes):
        Image.fromarray(rng.integers(0, 255, (h, w, 3), dtype=np.uint8)).save(path / f"{i:03d}.png")
    return path


@pytest.mark.parametrize(("fps", "step_s"), [(None, 1 / 30), (10.0, 0.1)])
def test_image_folder_fps_matches_its_timestamps(tmp_path: Path, fps: float | None, step_s: float) -> None:
    folder = _folder(tmp_path / "frames", [(64, 48)] * 4)
    result = analyze(folder, None, RunConfig(person_mask=False, image_fps=fps), detector=NoDetections(),
                     progress=False)
    assert result.video.fps == pytest.approx(1 / step_s)
    np.testing.assert_allclose(result.video.timestamps_s, np.arange(4) * step_s)
    assert (result.video.width, result.video.height) == (64, 48)


def test_cli_fps_flag_and_skipped_formats(tmp_path: Path, model_path: Path,  # noqa: F811
                                          capsys: pytest.CaptureFixture[str]) -> None:
    folder = _folder(tmp_path / "frames", [(64, 48)] * 3)
    code = main(["run", str(folder), "-o", str(tmp_path / "out"), "--model", str(model_path), "--no-progress",
                 "--no-person-mask", "--fps", "12.5"])
    out = capsys.readouterr().out
    assert code == 0
    assert "skipped motion, glb, urdf: no articulation was found" in out
    assert "outputs in" in out and "result.json" in out and "articulation.glb" not in out
    assert '"fps": 12.5' in (tmp_path / "out" / "result.json").read_text()


def test_cli_refuses_a_folder_of_different_sizes(tmp_path: Path, model_path: Path,  # noqa: F811
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    folder = _folder(tmp_path / "photos", [(64, 48), (80, 60)])
    code = main(["run", str(folder), "-o", str(tmp_path / "out"), "--model", str(model_path), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "001.png: 80x60 pixels, but the first image 000.png is 64x48" in err
    assert not (tmp_path / "out").exists()
