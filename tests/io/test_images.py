"""read_image: pixel formats (16-bit grey, transparency, palette), natural sorting, sizes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arti3d.errors import InputError
from arti3d.io.images import fit_size, list_images, natural_key, read_image


def test_sixteen_bit_grey_is_scaled_not_clipped(tmp_path: Path) -> None:
    grey = np.array([[0, 32768, 65535]], np.uint16)
    Image.fromarray(grey).save(tmp_path / "depth16.png")
    rgb = read_image(tmp_path / "depth16.png")
    assert rgb.shape == (1, 3, 3) and rgb[0, :, 0].tolist() == [0, 128, 255]


def test_transparency_is_composited_on_black(tmp_path: Path) -> None:
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[0, 0] = (255, 0, 0, 255)
    rgba[0, 1] = (255, 255, 255, 0)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    rgb = read_image(tmp_path / "a.png")
    assert rgb[0, 0].tolist() == [255, 0, 0] and rgb[0, 1].tolist() == [0, 0, 0]


def test_palette_and_grey_become_rgb(tmp_path: Path) -> None:
    Image.fromarray(np.full((3, 4), 77, np.uint8), "L").save(tmp_path / "g.png")
    Image.fromarray(np.full((3, 4, 3), 200, np.uint8)).convert("P").save(tmp_path / "p.png")
    assert read_image(tmp_path / "g.png").tolist() == np.full((3, 4, 3), 77).tolist()
    assert read_image(tmp_path / "p.png").shape == (3, 4, 3)


def test_natural_order_and_sizes(tmp_path: Path) -> None:
    assert sorted(["f10.png", "f2.png", "F1.png"], key=natural_key) == ["F1.png", "f2.png", "f10.png"]
    for name in ("b.JPG", ".hidden.png", "a.txt"):
        (tmp_path / name).write_bytes(b"x")
    assert [p.name for p in list_images(tmp_path)] == ["b.JPG"]
    assert fit_size(8000, 6000, 400) == (400, 300) and fit_size(30, 20, 400) == (30, 20)
    assert fit_size(10000, 3, 100) == (100, 1)


def test_missing_and_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_image(tmp_path / "x.png")
    with pytest.raises(InputError, match="not a file"):
        read_image(tmp_path)
