"""Results come back in the video's own pixels when the frames were analysed at another size."""

from __future__ import annotations

from dataclasses import replace

from arti3d.pipeline import _scale_articulation
from tests.export.scenes import door_scene


def test_every_pixel_field_of_an_articulation_is_scaled() -> None:
    art = door_scene().result.articulations[0]
    n = len(art.frames)
    art = replace(art, part_boxes_px=(None,) + ((10.0, 20.0, 30.0, 40.0),) * (n - 1),
                  part_outline_px=((10.0, 20.0), (30.0, 20.0), (30.0, 40.0)))
    out = _scale_articulation(art, 2.0, 1.5)
    assert out.part_boxes_px is not None and out.part_boxes_px[0] is None
    assert out.part_boxes_px[1] == (20.0, 30.0, 60.0, 60.0)
    assert out.part_outline_px == ((20.0, 30.0), (60.0, 30.0), (60.0, 60.0))
    first = next(a for a in art.axis_lines_px if a is not None)
    scaled = out.axis_lines_px[art.axis_lines_px.index(first)]
    assert scaled == (first[0] * 2.0, first[1] * 1.5, first[2] * 2.0, first[3] * 1.5)
