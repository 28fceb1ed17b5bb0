"""open_video: every source kind, container timestamps, striding, rotation, downscaling, and every bad input."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest
from PIL import Image

from arti3d.errors import InputError
from arti3d.io import Frame, open_video
from tests.io.media import frame_number, numbered_frame, rotate_mp4_display, write_video


def _frames(n: int, width: int = 64, height: int = 48) -> list[np.ndarray]:
    return [numbered_frame(i, width, height) for i in range(n)]


@pytest.mark.parametrize(("suffix", "codec", "pix_fmt"), [
    (".mp4", "libx264", "yuv420p"), (".avi", "mpeg4", "yuv420p"), (".mov", "mjpeg", "yuvj420p"),
    (".mkv", "ffv1", "yuv420p"), (".webm", "libvpx", "yuv420p")])
def test_video_formats_decode_all_frames_in_order(tmp_path: Path, suffix: str, codec: str, pix_fmt: str) -> None:
    path = write_video(tmp_path / f"clip{suffix}", _frames(12), fps=30, codec=codec, pix_fmt=pix_fmt)
    reader = open_video(path)
    assert (reader.info.kind, reader.info.width, reader.info.height) == ("video", 64, 48)
    assert reader.info.fps == pytest.approx(30.0)
    assert abs(reader.info.frame_count - 12) <= 1
    frames = list(reader)
    assert [f.index for f in frames] == list(range(12))
    assert [frame_number(f.rgb) for f in frames] == list(range(12))
    assert all(isinstance(f, Frame) and f.rgb.dtype == np.uint8 and f.rgb.shape == (48, 64, 3) for f in frames)
    np.testing.assert_allclose([f.time_s for f in frames], np.arange(12) / 30.0, atol=1e-3)


def test_gif_is_read_as_a_video(tmp_path: Path) -> None:
    path = write_video(tmp_path / "anim.gif", _frames(5), fps=10, codec="gif", pix_fmt="rgb8")
    frames = list(open_video(path))
    assert len(frames) == 5
    assert frames[0].rgb.shape == (48, 64, 3)
    np.testing.assert_allclose([f.time_s for f in frames], np.arange(5) / 10.0, atol=1e-2)


def test_variable_frame_rate_uses_container_timestamps(tmp_path: Path) -> None:
    times = [0.0, 0.1, 0.3, 0.35, 0.9, 1.0]
    path = write_video(tmp_path / "vfr.mkv", _frames(len(times)), codec="ffv1", times_s=times)
    frames = list(open_video(path))
    np.testing.assert_allclose([f.time_s for f in frames], times, atol=1e-3)
    assert [frame_number(f.rgb) for f in frames] == list(range(len(times)))


def test_stride_start_end_select_by_index(tmp_path: Path) -> None:
    path = write_video(tmp_path / "clip.mp4", _frames(12), codec="libx264")
    reader = open_video(path, stride=3, start=2, end=11)
    frames = list(reader)
    assert [f.index for f in frames] == [2, 5, 8]
    assert [frame_number(f.rgb) for f in frames] == [2, 5, 8]
    np.testing.assert_allclose([f.time_s for f in frames], [2 / 30, 5 / 30, 8 / 30], atol=1e-3)
    assert reader.selected_count_estimate == 3
    assert [f.index for f in reader] == [2, 5, 8]  # a reader can be iterated again


def test_portrait_and_downscale_keep_aspect(tmp_path: Path) -> None:
    path = write_video(tmp_path / "portrait.mp4", _frames(3, width=90, height=160), codec="libx264")
    full = open_video(path)
    assert (full.info.width, full.info.height) == (90, 160)
    small = open_video(path, max_side_px=80)
    assert (small.info.width, small.info.height, small.info.native_height) == (45, 80, 160)
    assert next(iter(small)).rgb.shape == (80, 45, 3)
    assert open_video(path, max_side_px=1000).info.height == 160  # never upscales


def test_display_rotation_is_applied(tmp_path: Path) -> None:
    coded = write_video(tmp_path / "coded.mp4", _frames(2, width=64, height=32), codec="mpeg4")
    path = rotate_mp4_display(coded, tmp_path / "phone.mp4")
    reader = open_video(path)
    assert (reader.info.width, reader.info.height, reader.info.rotation_deg) == (32, 64, 270)
    rgb = next(iter(reader)).rgb
    assert rgb.shape == (64, 32, 3)
    # The white bar on the left of the coded picture is at the top once turned 90 degrees clockwise.
    assert rgb[:6].mean() > 240 and rgb[12:].mean() < 100
    small = open_video(path, max_side_px=32)
    assert (small.info.width, small.info.height) == (16, 32)
    rgb = next(iter(small)).rgb
    assert rgb.shape == (32, 16, 3) and rgb[:3].mean() > 240 and rgb[6:].mean() < 100


def test_huge_video_is_downscaled_while_decoding(tmp_path: Path) -> None:
    big = np.zeros((8000, 8000, 3), np.uint8)
    big[:, :4000] = 200
    path = write_video(tmp_path / "huge.avi", [big, big], codec="mjpeg", pix_fmt="yuvj420p")
    del big
    reader = open_video(path, max_side_px=500)
    assert (reader.info.width, reader.info.height) == (500, 500)
    frames = list(reader)
    assert len(frames) == 2 and frames[0].rgb.shape == (500, 500, 3)
    assert frames[0].rgb[:, :240].mean() == pytest.approx(200, abs=3)
    assert frames[0].rgb[:, 260:].mean() == pytest.approx(0, abs=3)


def test_image_folder_sorted_naturally(tmp_path: Path) -> None:
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in (1, 2, 10, 3):
        Image.fromarray(numbered_frame(i, 40, 30)).save(folder / f"img{i}.png")
    (folder / "notes.txt").write_text("not an image")
    reader = open_video(folder, stride=1)
    assert (reader.info.kind, reader.info.frame_count, reader.info.fps) == ("images", 4, 30.0)  # the clock used
    frames = list(reader)
    assert [frame_number(f.rgb) for f in frames] == [1, 2, 3, 10]
    np.testing.assert_allclose([f.time_s for f in frames], np.arange(4) / 30.0)
    assert [f.time_s for f in open_video(folder, image_fps=10.0)] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert open_video(folder, image_fps=10.0).info.fps == 10.0


@pytest.mark.parametrize("max_side_px", [None, 64])
def test_image_folder_of_different_sizes_is_refused(tmp_path: Path, max_side_px: int | None) -> None:
    # 200x100 and 160x80 both become 64x32 at max_side_px=64: the sizes must be compared before downscaling,
    # or the second image would be reported in the first one's pixels
    folder = tmp_path / "photos"
    folder.mkdir()
    Image.fromarray(numbered_frame(1, 200, 100)).save(folder / "a.png")
    Image.fromarray(numbered_frame(2, 160, 80)).save(folder / "b.png")
    with pytest.raises(InputError, match=r"b\.png: 160x80 pixels, but the first image a\.png is 200x100.*one by one"):
        open_video(folder, max_side_px=max_side_px)
    for name in ("a.png", "b.png"):  # each image alone is fine, in its own pixels
        assert open_video(folder / name).info.native_width == {"a.png": 200, "b.png": 160}[name]


def test_single_image_reports_its_clock(tmp_path: Path) -> None:
    Image.fromarray(numbered_frame(1, 40, 30)).save(tmp_path / "one.png")
    assert open_video(tmp_path / "one.png").info.fps == 30.0


def test_single_image_with_exif_rotation(tmp_path: Path) -> None:
    img = Image.fromarray(numbered_frame(4, 60, 20))
    exif = Image.Exif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise for display
    img.save(tmp_path / "photo.jpg", exif=exif, quality=95)
    reader = open_video(tmp_path / "photo.jpg")
    assert (reader.info.kind, reader.info.width, reader.info.height) == ("image", 20, 60)
    (frame,) = list(reader)
    assert frame.rgb.shape == (60, 20, 3) and frame.index == 0


def test_huge_jpeg_is_downscaled(tmp_path: Path) -> None:
    big = np.zeros((6000, 8000, 3), np.uint8)
    big[:3000] = 250
    Image.fromarray(big).save(tmp_path / "huge.jpg", quality=80)
    del big
    (frame,) = list(open_video(tmp_path / "huge.jpg", max_side_px=400))
    assert frame.rgb.shape == (300, 400, 3)
    assert frame.rgb[:140].mean() == pytest.approx(250, abs=3) and frame.rgb[160:].mean() < 3


def _one_line_error(path: Path, match: str) -> str:
    with pytest.raises(InputError, match=match) as info:
        open_video(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


def test_missing_path(tmp_path: Path) -> None:
    _one_line_error(tmp_path / "nope.mp4", "no such file")


def test_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    _one_line_error(tmp_path / "empty", "holds no images")


def test_text_file_named_mp4(tmp_path: Path) -> None:
    (tmp_path / "fake.mp4").write_text("this is not a video\n" * 20)
    _one_line_error(tmp_path / "fake.mp4", "not a video")


def test_empty_file(tmp_path: Path) -> None:
    (tmp_path / "zero.mp4").write_bytes(b"")
    _one_line_error(tmp_path / "zero.mp4", "empty file")


def test_truncated_mp4(tmp_path: Path) -> None:
    path = write_video(tmp_path / "whole.mp4", _frames(10), codec="libx264")
    data = path.read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])
    _one_line_error(tmp_path / "cut.mp4", "not a video|no decodable|decod")


def test_zero_decodable_frames(tmp_path: Path) -> None:
    path = write_video(tmp_path / "whole.mp4", _frames(5), codec="libx264")
    data = bytearray(path.read_bytes())
    begin, end = data.find(b"mdat") + 4, data.find(b"moov") - 4
    assert 0 < begin < end
    data[begin:end] = bytes(end - begin)  # the index survives, every coded picture is zeros
    (tmp_path / "zeroed.mp4").write_bytes(bytes(data))
    _one_line_error(tmp_path / "zeroed.mp4", "cannot decode its first frame|no decodable")


def test_container_without_frames(tmp_path: Path) -> None:
    container = av.open(str(tmp_path / "noframes.mkv"), mode="w")
    stream = container.add_stream("ffv1", rate=30)
    stream.width, stream.height, stream.pix_fmt = 32, 32, "yuv420p"
    container.start_encoding()
    container.close()
    _one_line_error(tmp_path / "noframes.mkv", "no decodable|not a video")


def test_audio_only_file_has_no_video_stream(tmp_path: Path) -> None:
    path = tmp_path / "sound.wav"
    container = av.open(str(path), mode="w")
    stream = container.add_stream("pcm_s16le", rate=8000)
    frame = av.AudioFrame.from_ndarray(np.zeros((1, 800), np.int16), format="s16", layout="mono")
    frame.sample_rate = 8000
    for packet in stream.encode(frame):
        container.mux(packet)
    container.close()
    _one_line_error(path, "no video stream")


def test_unsupported_pixel_format_image(tmp_path: Path) -> None:
    Image.fromarray(np.zeros((8, 8), np.float32)).save(tmp_path / "depth.tif")
    _one_line_error(tmp_path / "depth.tif", "unsupported pixel format")


def test_corrupt_image_in_folder(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    _one_line_error(tmp_path, "a.png")


def test_invalid_arguments(tmp_path: Path) -> None:
    path = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    for kwargs in ({"stride": 0}, {"start": -1}, {"start": 5, "end": 5}, {"max_side_px": 0}):
        with pytest.raises(ValueError):
            open_video(path, **kwargs)


def test_truncated_faststart_mp4_raises_after_the_decodable_frames(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    noise = [rng.integers(0, 255, (96, 128, 3), dtype=np.uint8) for _ in range(30)]
    path = write_video(tmp_path / "whole.mp4", noise, codec="libx264", container_options={"movflags": "faststart"})
    data = path.read_bytes()
    assert data.find(b"moov") < data.find(b"mdat")  # the index is before the data: the header survives the cut
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    reader = open_video(cut)
    seen: list[int] = []
    with pytest.raises(InputError, match="truncated, decoded") as info:
        for frame in reader:
            seen.append(frame.index)
    assert str(cut) in str(info.value) and 0 < len(seen) < 30
    assert [f.index for f in open_video(cut, allow_truncated=True)] == seen
