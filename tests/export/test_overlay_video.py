"""overlay.mp4: decoded back with PyAV (codec, size, count, timestamps, content) and the drawing itself."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import av
import numpy as np
import pytest

from arti3d.export import overlay_video
from arti3d.export.overlay_video import KIND_RGB, MASK_ALPHA, OVERLAY_NAME, draw_overlay, pick_encoder, write_overlay
from arti3d.geometry.camera import Camera
from arti3d.results import VideoInfo, VideoResult
from tests.export.scenes import door_scene, drawer_scene, negative_scene


def _decode(path: Path) -> tuple[str, list[float], list[np.ndarray]]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        name = stream.codec_context.name
        frames = list(container.decode(stream))
        return name, [float(f.time) for f in frames], [f.to_ndarray(format="rgb24") for f in frames]


def test_overlay_decodes_with_real_timestamps(tmp_path: Path) -> None:
    scene = door_scene()
    r = scene.result
    assert write_overlay(r, tmp_path, scene.provider) == [tmp_path / OVERLAY_NAME]
    codec, times, images = _decode(tmp_path / OVERLAY_NAME)
    assert pick_encoder() == "libx264"  # PyAV 18.1.1's bundled FFmpeg has libx264
    assert codec == "h264"
    assert len(images) == len(r.video.frame_indices)
    assert images[0].shape == (r.video.height, r.video.width, 3)
    ts = np.asarray(r.video.timestamps_s)
    np.testing.assert_allclose(times, ts - ts[0], atol=1.5 / 90000)
    for i in (0, 5, 11):  # the decoded video is the drawn overlay, up to H.264 loss
        drawn = draw_overlay(scene.frames[i], r, i).astype(float)
        err_drawn = float(np.mean(np.abs(images[i].astype(float) - drawn)))
        err_raw = float(np.mean(np.abs(images[i].astype(float) - scene.frames[i])))
        # 6 levels: yuv420p halves the chroma of a 6-px checkerboard and 1-px text at 160x120 (CRF 20)
        assert err_drawn < 6.0 and err_drawn < 0.6 * err_raw


def test_overlay_draws_mask_box_axis_and_value() -> None:
    scene = door_scene()
    r = scene.result
    img = draw_overlay(scene.frames[0], r, 0)
    det = r.detections[0][0]
    mask = det.mask.decode()
    blue = np.asarray(KIND_RGB["rotation"], dtype=float)
    x1, y1, x2, y2 = (int(round(v)) for v in det.box_xyxy_px)
    interior = np.zeros_like(mask)
    interior[y1 + 6:y2 - 6, x1 + 6:x2 - 6] = True
    interior &= mask
    expected = (1 - MASK_ALPHA) * scene.frames[0][interior].astype(float) + MASK_ALPHA * blue
    np.testing.assert_allclose(img[interior].astype(float), expected, atol=1.0)
    assert np.all(img[(y1 + y2) // 2, x2] == blue)  # right edge of the box
    # the hinge is the door's left edge at u = 79.5 - 0.4 / 2 * f: the blue axis passes there
    u_hinge = round(r.camera.cx - 0.4 / 2.0 * r.camera.fx)
    column = img[y1 - 3:y2 + 3, u_hinge - 1:u_hinge + 2].reshape(-1, 3).astype(float)
    assert np.min(np.linalg.norm(column - blue, axis=1)) < 30
    # the legend (bottom-left) differs between 0 and 55 degrees; the frame itself is unchanged outside
    last = draw_overlay(scene.frames[0], r, len(r.video.frame_indices) - 1)
    assert not np.array_equal(img[-14:, :60], last[-14:, :60])
    np.testing.assert_array_equal(img[:20, -20:], scene.frames[0][:20, -20:])


def test_overlay_gap_frame_still_shows_the_articulation_axis() -> None:
    scene = door_scene()
    (gap,) = scene.gap_positions
    img = draw_overlay(scene.frames[gap], scene.result, gap)
    blue = np.asarray(KIND_RGB["rotation"], dtype=float)
    assert np.sum(np.linalg.norm(img.astype(float) - blue, axis=-1) < 30) > 50


def test_overlay_gap_frame_draws_the_models_part_box() -> None:
    scene = door_scene()
    (gap,) = scene.gap_positions
    art = scene.result.articulations[0]
    j = art.frames.index(scene.result.video.frame_indices[gap])
    box = (30.0, 20.0, 70.0, 60.0)
    with_box = dataclasses.replace(art, part_boxes_px=tuple(box if k == j else None for k in range(len(art.frames))))
    blue = np.asarray(KIND_RGB["rotation"], dtype=float)
    img = draw_overlay(scene.frames[gap], dataclasses.replace(scene.result, articulations=(with_box,)), gap)
    plain = draw_overlay(scene.frames[gap], scene.result, gap)
    edge = (slice(20, 61), 70)  # the box's right edge, a column
    assert np.all(np.linalg.norm(img[edge].astype(float) - blue, axis=-1) < 1.0)
    assert not np.all(np.linalg.norm(plain[edge].astype(float) - blue, axis=-1) < 1.0)


def test_overlay_translation_colour_and_detection_only_result(tmp_path: Path) -> None:
    drawer = drawer_scene()
    img = draw_overlay(drawer.frames[3], drawer.result, 3)
    pink = np.asarray(KIND_RGB["translation"], dtype=float)
    assert np.sum(np.linalg.norm(img.astype(float) - pink, axis=-1) < 30) > 50
    neg = negative_scene()  # no articulation: boxes, masks and the detections' own axes
    img = draw_overlay(neg.frames[0], neg.result, 0)
    blue = np.asarray(KIND_RGB["rotation"], dtype=float)
    assert np.sum(np.linalg.norm(img.astype(float) - blue, axis=-1) < 30) > 50
    assert write_overlay(neg.result, tmp_path, neg.provider) == [tmp_path / OVERLAY_NAME]
    assert len(_decode(tmp_path / OVERLAY_NAME)[2]) == len(neg.result.video.frame_indices)


def test_overlay_odd_size_is_padded(tmp_path: Path, rng: np.random.Generator) -> None:
    w, h, n = 161, 121, 4
    video = VideoInfo(source="odd.mp4", width=w, height=h, fps=0.0, frame_indices=tuple(range(n)),
                      timestamps_s=(0.0, 0.1, 0.25, 0.3))
    result = VideoResult(video=video, camera=Camera.default(w, h), detections=((),) * n)
    frames = [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(n)]
    write_overlay(result, tmp_path, frames.__getitem__)
    _, times, images = _decode(tmp_path / OVERLAY_NAME)
    assert images[0].shape == (h + 1, w + 1, 3)
    np.testing.assert_allclose(times, video.timestamps_s, atol=1.5 / 90000)


def test_overlay_falls_back_to_mpeg4_with_a_warning(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(overlay_video, "H264_ENCODERS", ("no_such_h264_encoder",))
    pick_encoder.cache_clear()
    try:
        with caplog.at_level(logging.WARNING, logger="arti3d.export.overlay_video"):
            scene = drawer_scene()
            write_overlay(scene.result, tmp_path, scene.provider)
        assert "no H.264 encoder" in caplog.text
        codec, _, images = _decode(tmp_path / OVERLAY_NAME)
        assert codec == "mpeg4" and len(images) == len(scene.frames)
    finally:
        pick_encoder.cache_clear()


def test_overlay_failure_leaves_no_file(tmp_path: Path) -> None:
    scene = door_scene()

    def broken(i: int) -> np.ndarray:
        if i == 6:
            raise RuntimeError("decoder died")
        return scene.frames[i]

    with pytest.raises(RuntimeError, match="decoder died"):
        write_overlay(scene.result, tmp_path, broken)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="frame provider gave shape"):
        write_overlay(scene.result, tmp_path, lambda i: scene.frames[i][:, :-1])
    assert list(tmp_path.iterdir()) == []


def test_overlay_of_stills_is_spaced_evenly(tmp_path: Path, rng: np.random.Generator) -> None:
    w, h, n = 64, 48, 3
    video = VideoInfo(source="images/", width=w, height=h, fps=0.0, frame_indices=tuple(range(n)),
                      timestamps_s=(0.0,) * n)
    result = VideoResult(video=video, camera=Camera.default(w, h), detections=((),) * n)
    frames = [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(n)]
    write_overlay(result, tmp_path, frames.__getitem__)
    _, times, _ = _decode(tmp_path / OVERLAY_NAME)
    np.testing.assert_allclose(times, [0.0, 0.2, 0.4], atol=1.5 / 90000)
