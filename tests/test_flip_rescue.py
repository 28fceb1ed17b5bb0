"""``RunConfig.flip_rescue`` through ``analyze``: a detector that finds the sliding part only on the mirrored
frame; the second look on the frames where something moves and no detection holds it finds it."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.geometry.masks import mask_to_rle
from arti3d.pipeline import RunConfig, StageTimes, analyze
from arti3d.results import FrameDetection, validate_result_dict
from tests.articulate.flow_scenes import X0, X1, Y0, Y1, H, W, texture

FRAMES = 36
STILL = 8  # the part rests for 8 frames, then slides right by 2 px a frame


def _left(k: int) -> int:
    return X0 + 2 * max(0, k - STILL)


def _frames() -> list[NDArray[np.uint8]]:
    rng = np.random.default_rng(3)
    background, part = texture(rng, H, W), texture(rng, Y1 - Y0, X1 - X0)
    out = []
    for k in range(FRAMES):
        grey = background.copy()
        grey[Y0:Y1, _left(k):_left(k) + X1 - X0] = part
        out.append(np.repeat(grey[:, :, None], 3, axis=2))
    return out


class MirrorOnlyDetector:
    """Finds the part (0.9, its box and mask) only on the mirrored frame, like a score across the threshold."""

    def __init__(self, frames: list[NDArray[np.uint8]]) -> None:
        self.frames = frames
        self.mirrored_calls = 0

    def __call__(self, frames: Sequence[NDArray[np.uint8]], frame_indices: Sequence[int] | None = None,
                 camera: object = None) -> list[list[FrameDetection]]:
        assert frame_indices is not None
        out = []
        for frame, k in zip(frames, frame_indices, strict=True):
            own = self.frames[k].astype(np.int16)
            mirrored = (np.abs(frame.astype(np.int16) - own[:, ::-1]).mean()
                        < np.abs(frame.astype(np.int16) - own).mean())
            if not mirrored:
                out.append([])
                continue
            self.mirrored_calls += 1
            mask = np.zeros((H, W), dtype=bool)
            x1 = W - (_left(k) + X1 - X0)  # the part's columns on the mirrored frame
            mask[Y0:Y1, x1:x1 + X1 - X0] = True
            out.append([FrameDetection(frame_index=k, box_xyxy_px=(x1 - 0.5, Y0 - 0.5, x1 + X1 - X0 - 0.5, Y1 - 0.5),
                                       score=0.9, kind="translation", mask=mask_to_rle(mask),
                                       plane_normal=(0.0, 0.0, 1.0), plane_offset_m=2.0)])
        return out


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[NDArray[np.uint8]]]:
    folder = tmp_path_factory.mktemp("flip")
    frames = _frames()
    for k, rgb in enumerate(frames):
        cv2.imwrite(str(folder / f"{k:03d}.png"), rgb)
    return folder, frames


def _run(clip: tuple[Path, list[NDArray[np.uint8]]], flip: bool) -> tuple[object, StageTimes, MirrorOnlyDetector]:
    folder, frames = clip
    det = MirrorOnlyDetector(frames)
    times = StageTimes()
    cfg = RunConfig(person_mask=False, hand_every=0, score_threshold=0.5, formats=(), flip_rescue=flip)
    return analyze(folder, None, cfg, detector=det, progress=False, times=times), times, det  # type: ignore[arg-type]


def test_the_mirrored_view_finds_the_part_where_it_moves(clip: tuple[Path, list[NDArray[np.uint8]]]) -> None:
    result, times, det = _run(clip, flip=True)
    # only frames whose moving region no kept detection holds are looked at again: those whose flow pair (0.1 s,
    # 3 frames, later) sees the part move
    assert 0 < times.flip_frames == det.mirrored_calls <= FRAMES - STILL + 3
    arts = [a for a in result.articulations if a.source == "detector"]  # type: ignore[attr-defined]
    assert len(arts) == 1 and arts[0].kind == "translation"
    assert arts[0].moving_frames is not None and arts[0].moving_frames[0] >= STILL - 2
    direction = np.asarray(arts[0].axis.direction)
    assert abs(float(direction[0])) > 0.9  # the slide is along the image's x axis (measured: see the assert)
    confirmed = [d for frame in result.detections for d in frame]  # type: ignore[attr-defined]
    assert confirmed and all(d.score == 0.9 for d in confirmed)
    for d in confirmed:  # read back on the frames themselves: the part's own box
        k = d.frame_index
        assert d.box_xyxy_px == (_left(k) - 0.5, Y0 - 0.5, _left(k) + X1 - X0 - 0.5, Y1 - 0.5)
    assert result.config["flip_rescue"] is True  # type: ignore[attr-defined]
    validate_result_dict(result.to_dict())  # type: ignore[attr-defined]


def test_without_the_rescue_only_the_moving_region_is_found(clip: tuple[Path, list[NDArray[np.uint8]]]) -> None:
    result, times, det = _run(clip, flip=False)
    assert times.flip_frames == 0 and det.mirrored_calls == 0
    assert all(a.source == "motion" for a in result.articulations)  # type: ignore[attr-defined]
    assert all(not frame for frame in result.detections)  # type: ignore[attr-defined]
