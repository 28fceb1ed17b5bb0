"""Clips: 30 fps resampling by container timestamps, planning inside shots, keyframes, mosaic, written files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arti3d.io import open_video
from arti3d.mine.clips import ClipAssembler, ClipConfig, even_crop, make_mosaic, nearest_indices, plan_clips, write_clip
from arti3d.mine.shots import Shot
from tests.io.media import frame_number, numbered_frame, write_video


def _shot(start_frame: int, end_frame: int, start_s: float, end_s: float, shot_id: int = 0) -> Shot:
    return Shot(shot_id=shot_id, start_frame=start_frame, end_frame=end_frame, start_s=start_s, end_s=end_s,
                analysed_frames=10, ended_by="end", max_drift=0.0, usable=True)


def test_config_defaults_are_the_papers() -> None:
    config = ClipConfig()
    assert config.frames_per_clip == 90
    assert config.keyframe_offsets == (5, 15, 25, 35, 45, 55, 65, 75, 85)
    with pytest.raises(ValueError, match="exactly 9 keyframes"):
        ClipConfig(keyframe_step=5)


def test_nearest_indices_hand_values() -> None:
    src = [0.0, 0.1, 0.2, 0.3]
    assert nearest_indices(src, [0.0, 0.04, 0.05, 0.06, 0.29, 0.5]).tolist() == [0, 0, 0, 1, 3, 3]


@pytest.mark.parametrize(("fps", "expected_step"), [(60, 2.0), (30, 1.0), (10, 1 / 3)])
def test_resampling_to_30_fps(fps: int, expected_step: float) -> None:
    n = fps * 4
    shot = _shot(0, n - 1, 0.0, (n - 1) / fps)
    (plan,) = plan_clips("v", shot, ClipConfig(), float(fps))
    assembler = ClipAssembler([plan])
    done = []
    for i in range(n):
        done += assembler.update(i, i / fps, np.full((2, 2, 3), i % 256, np.uint8))
    done += assembler.finish()
    (clip,) = done
    assert len(clip.frames) == 90
    expected = nearest_indices(np.arange(n) / fps, np.arange(90) / 30.0)
    assert clip.source_indices == expected.tolist()
    assert np.mean(np.diff(clip.source_indices)) == pytest.approx(expected_step, abs=0.02)
    assert clip.clip_id == "v_0_0"


def test_resampling_uses_timestamps_not_frame_counts() -> None:
    # Variable frame rate: frames every 1/20 s, then every 1/50 s.
    times = [k / 20 for k in range(40)] + [2.0 + k / 50 for k in range(1, 80)]
    shot = _shot(0, len(times) - 1, 0.0, times[-1])
    (plan,) = plan_clips("v", shot, ClipConfig(), 30.0)
    assembler = ClipAssembler([plan])
    clips = []
    for i, t in enumerate(times):
        clips += assembler.update(i, t, np.zeros((2, 2, 3), np.uint8))
    clips += assembler.finish()
    (clip,) = clips
    assert clip.source_indices == nearest_indices(times, plan.slot_times_s).tolist()
    assert max(abs(a - b) for a, b in zip(clip.source_times_s, plan.slot_times_s, strict=True)) <= 0.5 / 20 + 1e-9


def test_plans_stay_inside_the_shot() -> None:
    config = ClipConfig()
    shot = _shot(30, 300, 1.0, 10.0)  # 9 s: three clips, the third ends at 9.97 s
    plans = plan_clips("v", shot, config, 30.0)
    assert [p.start_s for p in plans] == pytest.approx([1.0, 4.0, 7.0])
    assert plan_clips("v", _shot(0, 80, 0.0, 2.5), config, 30.0) == []
    # Frames outside the shot are never used, even when nearer in time.
    assembler = ClipAssembler(plans[:1])
    out = []
    for i in range(0, 301):
        out += assembler.update(i, i / 30, np.zeros((2, 2, 3), np.uint8))
    assert out[0].source_indices[0] == 30 and all(30 <= i <= 300 for i in out[0].source_indices)


def test_incomplete_clip_is_reported() -> None:
    (plan,) = plan_clips("v", _shot(0, 89, 0.0, 89 / 30), ClipConfig(), 30.0)
    assembler = ClipAssembler([plan])
    for i in range(60):  # the video stops early
        assembler.update(i, i / 30, np.zeros((2, 2, 3), np.uint8))
    assert assembler.finish() == [] and assembler.incomplete == [plan]


def test_mosaic_layout_and_even_crop() -> None:
    keyframes = [np.full((5, 7, 3), 10 * k, np.uint8) for k in range(9)]
    mosaic = make_mosaic(keyframes)
    assert mosaic.shape == (15, 21, 3)
    for k in range(9):
        r, c = divmod(k, 3)
        assert np.all(mosaic[5 * r: 5 * r + 5, 7 * c: 7 * c + 7] == 10 * k)
    assert even_crop(keyframes[0]).shape == (4, 6, 3)
    with pytest.raises(ValueError, match="9 keyframes"):
        make_mosaic(keyframes[:8])


def test_written_clip_reads_back(tmp_path: Path) -> None:
    frames = [numbered_frame(i, 96, 64) for i in range(120)]
    video = write_video(tmp_path / "src.mp4", frames, fps=30, codec="libx264", options={"crf": "10"})
    config = ClipConfig()
    (plan,) = plan_clips("src", _shot(10, 119, 10 / 30, 119 / 30), config, 30.0)
    assembler = ClipAssembler([plan])
    done = []
    for f in open_video(video):
        done += assembler.update(f.index, f.time_s, f.rgb)
    done += assembler.finish()
    (clip,) = done
    files = write_clip(tmp_path / "out", clip, config)
    assert files.clip_id == "src_0_10" and (files.width, files.height) == (96, 64)
    out = tmp_path / "out"
    decoded = list(open_video(out / files.video))
    assert len(decoded) == 90 and decoded[0].rgb.shape == (64, 96, 3)
    np.testing.assert_allclose([f.time_s for f in decoded], np.arange(90) / 30, atol=1e-3)
    assert [frame_number(f.rgb) for f in decoded] == [(10 + j) % 12 for j in range(90)]
    assert files.keyframes[0] == "keyframes/src_0_10_5.jpg" and len(files.keyframes) == 9
    for offset, name in zip(config.keyframe_offsets, files.keyframes, strict=True):
        assert frame_number(np.asarray(Image.open(out / name))) == (10 + offset) % 12
    mosaic = np.asarray(Image.open(out / files.mosaic))
    assert mosaic.shape == (192, 288, 3)
    assert frame_number(mosaic[64:128, 96:192]) == (10 + 45) % 12  # tile 4 = keyframe 45
    meta = json.loads((out / files.meta).read_text())
    assert meta["source_frame_indices"] == list(range(10, 100)) and meta["keyframes"] == list(files.keyframes)
