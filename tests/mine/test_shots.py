"""Shot splitting: a synthetic cut and pan, configuration checks, and plausible shots on real footage."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from arti3d.io import open_video
from arti3d.mine.shots import Shot, ShotConfig, ShotDetector, detect_shots
from tests.mine.scenes import write_cut_and_pan


@functools.cache
def _real_shots(path: Path) -> tuple[list[Shot], int]:
    """Shots of a real video with the default settings (cached: several tests look at the same files)."""
    config = ShotConfig()
    reader = open_video(path, stride=config.stride, max_side_px=config.max_side_px)
    return detect_shots(reader, config), reader.info.frame_count


def test_cut_and_pan_are_split(tmp_path: Path, rng: np.random.Generator) -> None:
    path = write_cut_and_pan(tmp_path / "cut_pan.mp4", rng)
    config = ShotConfig()
    shots = detect_shots(open_video(path, stride=config.stride), config)
    usable = [s for s in shots if s.usable]
    assert len(usable) == 3, shots
    first, second, third = usable
    # The cut lies between frames 59 and 60; analysed frames are 0, 3, ...: the shot ends at 57, the next starts at 60.
    assert (first.start_frame, first.end_frame, first.ended_by) == (0, 57, "cut")
    assert second.start_frame == 60
    # The pan starts at frame 120: the second shot ends there (too fast or too far), the pan itself is no shot.
    assert 117 <= second.end_frame <= 123 and second.ended_by in ("motion", "drift")
    assert 162 <= third.start_frame <= 168 and third.end_frame == 222 and third.ended_by == "end"
    assert all(s.duration_s < config.min_shot_s for s in shots if 123 < s.start_frame < 162)
    assert first.max_drift < 0.01 and second.max_drift < 0.03
    np.testing.assert_allclose([first.start_s, first.end_s, second.start_s], [0.0, 57 / 30, 2.0], atol=1e-3)


def test_static_textureless_video_is_one_shot(rng: np.random.Generator) -> None:
    detector = ShotDetector(ShotConfig())
    for i in range(20):
        detector.update(3 * i, 0.1 * i, np.full((120, 160, 3), 90 + int(rng.integers(0, 3)), np.uint8))
    shots = detector.finish()
    assert len(shots) == 1 and shots[0].usable and shots[0].end_frame == 57


def test_flash_to_black_is_a_cut(rng: np.random.Generator) -> None:
    from tests.mine.scenes import texture

    scene = texture(rng, 120, 160)
    detector = ShotDetector(ShotConfig())
    for i in range(20):
        rgb = scene if i < 10 else np.zeros_like(scene)
        detector.update(i, i / 10, rgb)
    shots = detector.finish()
    assert [(s.start_frame, s.end_frame, s.ended_by) for s in shots] == [(0, 9, "cut"), (10, 19, "end")]


@pytest.mark.parametrize("kwargs", [{"stride": 0}, {"min_matches": 3}, {"min_inlier_ratio": 1.5},
                                    {"max_drift": 0.0}, {"min_shot_s": -1.0}])
def test_config_rejects_bad_values(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="ShotConfig"):
        ShotConfig(**kwargs)


@pytest.mark.parametrize(("name", "fps"), [("rbo_laptop01.avi", 30.0), ("rbo_cabinet01.avi", 30.0),
                                          ("a3d_teaser_microwave.mp4", 10.0), ("itaco_room_storage.mp4", 25.0)])
def test_real_single_take_videos_give_one_long_shot(shared_data: Path, name: str, fps: float) -> None:
    # Each of these files is one continuous take (static camera, or a phone held fairly still): the bulk of the
    # video must come out as one usable shot, with at most a few short fragments (RBO's first frames have
    # exposure drift).
    config = ShotConfig()
    shots, frame_count = _real_shots(shared_data / "video" / name)
    duration_s = frame_count / fps
    longest = max(shots, key=lambda s: s.duration_s)
    assert longest.usable and longest.duration_s > 0.85 * duration_s
    assert sum(1 for s in shots if s.usable) == 1
    assert longest.max_drift < config.max_drift


def test_real_handheld_video_moves(shared_data: Path) -> None:
    # A phone that follows a hand opening a cabinet: it drifts more than a static camera ever does.
    shots, _ = _real_shots(shared_data / "video" / "itaco_cabinet_door2.mp4")
    static, _ = _real_shots(shared_data / "video" / "rbo_laptop01.avi")
    assert max(s.max_drift for s in shots) > 5 * max(s.max_drift for s in static)
