"""motion.png and the axis words: the curve follows the values, the moving window is shaded, no ``-0.0``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from arti3d.export.descriptions import describe_axis, format_range, format_value
from arti3d.export.motion_plot import PANEL_HEIGHT_PX, WIDTH_PX, motion_series, render_motion_plot, write_motion_plot
from arti3d.export.overlay_video import KIND_RGB
from tests.export.scenes import door_scene, drawer_scene, negative_scene, two_part_scene


def test_motion_series_follows_the_articulation() -> None:
    scene = door_scene()
    art = scene.result.articulations[0]
    (series,) = motion_series(scene.result)
    assert series.values == art.angle_deg and series.unit == "deg" and series.kind == "rotation"
    ts = np.asarray(scene.result.video.timestamps_s)
    position = {f: i for i, f in enumerate(scene.result.video.frame_indices)}
    expected = [ts[position[f]] - ts[0] for f in art.frames]
    np.testing.assert_allclose(series.times_s, expected, atol=1e-9)
    assert series.title.startswith(f"#{art.track_id} rotation: ")


def test_motion_plot_shape_and_colours() -> None:
    scene = door_scene()
    img = render_motion_plot(scene.result)
    assert img is not None and img.shape == (PANEL_HEIGHT_PX, WIDTH_PX, 3) and img.dtype == np.uint8
    curve = np.all(img == np.asarray(KIND_RGB["rotation"], np.uint8), axis=-1)
    assert curve.sum() > 200  # the curve is drawn in the rotation colour


def test_moving_window_is_shaded_only_inside() -> None:
    scene = door_scene()
    art = scene.result.articulations[0]
    (series,) = motion_series(scene.result)
    assert series.moving_s is not None
    img = render_motion_plot(scene.result).astype(int)
    # compare a column inside the window with one before it, at the top of the plot area (no curve there)
    t_hi = max(series.times_s[-1], 1e-3)
    x_in = int(70 + ((series.moving_s[0] + 0.37 * (series.moving_s[1] - series.moving_s[0])) / t_hi) * (WIDTH_PX - 90))
    tinted = img[100, x_in]
    assert tinted[2] > tinted[0] + 20  # a blue shade inside the window (RGB: more blue than red)
    assert art.moving_frames[0] > art.frames[0]
    x_out = int(70 + (series.times_s[0] / t_hi) * (WIDTH_PX - 90)) + 3
    assert tuple(img[100, x_out]) == (255, 255, 255)  # and none before it


def test_two_parts_give_two_panels() -> None:
    _, _, result = two_part_scene()
    img = render_motion_plot(result)
    assert img is not None and img.shape[0] == 2 * PANEL_HEIGHT_PX


def test_write_motion_plot_is_a_png(tmp_path: Path) -> None:
    scene = drawer_scene()
    (path,) = write_motion_plot(scene.result, tmp_path, scene.provider)
    img = cv2.imread(str(path))
    assert path.name == "motion.png" and img.shape == (PANEL_HEIGHT_PX, WIDTH_PX, 3)
    assert write_motion_plot(negative_scene().result, tmp_path / "neg", scene.provider) == []


@pytest.mark.parametrize(("kind", "direction", "words"), [
    ("rotation", (0.0, -1.0, 0.0), "vertical hinge"),
    ("rotation", (0.1, 0.95, 0.2), "vertical hinge"),
    ("rotation", (-1.0, 0.05, 0.1), "horizontal hinge (left-right)"),
    ("rotation", (0.0, 0.1, 1.0), "horizontal hinge (along the view)"),
    ("rotation", (0.7, 0.0, 0.7), "horizontal hinge"),
    ("rotation", (0.6, 0.8, 0.0), "tilted hinge (37 deg from vertical)"),
    ("translation", (0.0, 0.1, -1.0), "slides toward the camera"),
    ("translation", (0.0, 0.0, 1.0), "slides away from the camera"),
    ("translation", (1.0, 0.1, 0.0), "slides left-right"),
    ("translation", (0.0, -1.0, 0.2), "slides up-down"),
    ("translation", (0.6, 0.0, -0.8), "slides mostly toward the camera"),
])
def test_describe_axis(kind: str, direction: tuple[float, float, float], words: str) -> None:
    assert describe_axis(kind, direction) == words  # type: ignore[arg-type]


@pytest.mark.parametrize(("value", "unit", "text"), [
    (-0.04, "deg", "0.0 deg"), (-0.0, "deg", "0.0 deg"), (-0.06, "deg", "-0.1 deg"), (12.345, "deg", "12.3 deg"),
    (-0.0004, "m", "0.000 m"), (0.1234, "m", "0.123 m"),
])
def test_format_value_never_prints_minus_zero(value: float, unit: str, text: str) -> None:
    assert format_value(value, unit) == text


def test_format_range() -> None:
    art = door_scene().result.articulations[0]
    values = list(art.angle_deg)
    values[0] = -0.01
    text = format_range(replace(art, angle_deg=tuple(values)))
    assert text.startswith("0.0 -> ") and text.endswith(" deg") and "-0.0" not in text
