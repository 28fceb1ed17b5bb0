"""``arti3d run`` on bad input: one line on stderr naming the file and the problem, exit 2, no output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from arti3d.cli.main import main
from arti3d.errors import Arti3dError
from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.masks import mask_to_rle
from arti3d.pipeline import RunConfig, analyze
from arti3d.results import FrameDetection, VideoResult
from tests.badinput.conftest import NoDetections
from tests.io.media import write_video


def _frames(n: int, w: int = 64, h: int = 48) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (h, w, 3), dtype=np.uint8) for _ in range(n)]


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(["run", "--no-progress", "--no-person-mask", *args])
    return code, capsys.readouterr().err


def _assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    code, err = _run([str(tmp_path / "nope.mp4"), "-o", str(tmp_path / "out"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "nope.mp4", "no such file")
    assert not (tmp_path / "out").exists()


def test_folder_without_images(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("hello")
    code, err = _run([str(tmp_path / "empty"), "-o", str(tmp_path / "out"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "empty")
    assert not (tmp_path / "out").exists()


def test_text_file_named_mp4(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    (tmp_path / "fake.mp4").write_text("this is not a video\n" * 20)
    code, err = _run([str(tmp_path / "fake.mp4"), "-o", str(tmp_path / "out"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "fake.mp4")
    assert not (tmp_path / "out").exists()


def test_truncated_mp4(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    whole = write_video(tmp_path / "whole.mp4", _frames(12), codec="libx264")
    data = whole.read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])
    code, err = _run([str(tmp_path / "cut.mp4"), "-o", str(tmp_path / "out"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "cut.mp4")
    assert not (tmp_path / "out").exists()


def test_zero_decodable_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    whole = write_video(tmp_path / "whole.mp4", _frames(5), codec="libx264")
    data = bytearray(whole.read_bytes())
    begin, end = data.find(b"mdat") + 4, data.find(b"moov") - 4
    data[begin:end] = bytes(end - begin)
    (tmp_path / "zeroed.mp4").write_bytes(bytes(data))
    code, err = _run([str(tmp_path / "zeroed.mp4"), "-o", str(tmp_path / "out"), "--model", str(model_path)],
                     capsys)
    _assert_one_line_error(code, err, "zeroed.mp4")
    assert not (tmp_path / "out").exists()


def test_unsupported_pixel_format(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    Image.fromarray(np.zeros((8, 8), np.float32)).save(tmp_path / "depth.tif")
    code, err = _run([str(tmp_path / "depth.tif"), "-o", str(tmp_path / "out"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "depth.tif", "pixel format")


def test_non_empty_outdir_needs_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          model_path: Path) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, err = _run([str(clip), "-o", str(out), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "out", "not empty", "--overwrite")
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_unwritable_outdir(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder")
    code, err = _run([str(clip), "-o", str(blocker / "out"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "out", "not writable")
    code, err = _run([str(clip), "-o", str(blocker), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "file", "not a folder")


def test_corrupt_model_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"\x00garbage" * 100)
    code, err = _run([str(clip), "-o", str(tmp_path / "out"), "--model", str(bad)], capsys)
    _assert_one_line_error(code, err, "broken.pt")
    assert not (tmp_path / "out").exists()


def test_wrong_architecture_model_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    wrong = tmp_path / "resnet.pt"
    torch.save({"conv1.weight": torch.zeros(8, 3, 3, 3)}, wrong)
    code, err = _run([str(clip), "-o", str(tmp_path / "out"), "--model", str(wrong)], capsys)
    _assert_one_line_error(code, err, "resnet.pt", "not an arti3d detector")
    assert not (tmp_path / "out").exists()


def test_unknown_model_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    code, err = _run([str(clip), "-o", str(tmp_path / "out"), "--model", "no-such-model"], capsys)
    _assert_one_line_error(code, err, "no-such-model")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_without_cuda(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    code, err = _run([str(clip), "-o", str(tmp_path / "out"), "--model", str(model_path), "--device", "cuda"],
                     capsys)
    _assert_one_line_error(code, err, "--device cuda", "CUDA is not available")
    assert not (tmp_path / "out").exists()


def test_bad_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    clip = write_video(tmp_path / "clip.mp4", _frames(3), codec="libx264")
    code, err = _run([str(clip), "-o", str(tmp_path / "o1"), "--intrinsics", "1,2,3"], capsys)
    _assert_one_line_error(code, err, "--intrinsics")
    code, err = _run([str(clip), "-o", str(tmp_path / "o2"), "--formats", "json,pdf"], capsys)
    _assert_one_line_error(code, err, "formats", "pdf")
    code, err = _run([str(clip), "-o", str(tmp_path / "o3"), "--stride", "0"], capsys)
    _assert_one_line_error(code, err, "stride")


def test_one_frame_video_gives_detections_only(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                               model_path: Path) -> None:
    # One frame cannot show motion: the run succeeds with per-frame detections and no articulation.
    clip = write_video(tmp_path / "one.mp4", _frames(1), codec="libx264")
    code = main(["run", "--no-progress", "--no-person-mask", str(clip), "-o", str(tmp_path / "out"),
                 "--model", str(model_path), "--formats", "json"])
    assert code == 0, capsys.readouterr().err
    res = VideoResult.load(tmp_path / "out" / "result.json")
    assert res.video.frame_indices == (0,) and res.articulations == ()


class _BoxDetector:
    """Detects the bright rectangle of the huge test image (at whatever size it is given)."""

    def __init__(self) -> None:
        self.sizes: list[tuple[int, int]] = []

    def __call__(self, frames: list[np.ndarray], frame_indices: list[int] | None = None,
                 camera: object = None) -> list[list[FrameDetection]]:
        out = []
        for i, rgb in enumerate(frames):
            self.sizes.append((rgb.shape[1], rgb.shape[0]))
            mask = rgb[..., 0] > 100
            box = mask_to_box(mask)
            assert box is not None
            out.append([FrameDetection(frame_index=(frame_indices or [0])[i], box_xyxy_px=box, score=0.9,
                                       kind="rotation", mask=mask_to_rle(mask), rotation_axis=(0.0, -1.0, 10.0))])
        return out


def test_absurd_size_is_downscaled(tmp_path: Path) -> None:
    # An 8000x8000 still: decoded and detected at the working size (longer side 1280), results reported in
    # the image's own pixels.
    big = np.zeros((8000, 8000, 3), np.uint8)
    big[2000:6000, 3000:5000] = (200, 180, 150)
    Image.fromarray(big).save(tmp_path / "huge.png", compress_level=1)
    del big
    det = _BoxDetector()
    res = analyze(tmp_path / "huge.png", tmp_path / "out", RunConfig(person_mask=False, formats=("json",)),
                  detector=det, progress=False)  # type: ignore[arg-type]
    assert det.sizes == [(1280, 1280)]
    assert (res.video.width, res.video.height) == (8000, 8000)
    assert (res.camera.width, res.camera.height) == (8000, 8000)
    (d,) = res.detections[0]
    np.testing.assert_allclose(d.box_xyxy_px, (3000, 2000, 5000, 6000))
    assert d.mask is not None and (d.mask.height, d.mask.width) == (8000, 8000)
    assert abs(d.mask.area - 2000 * 4000) / (2000 * 4000) < 0.01
    # the axis 10 px left of the box centre at 1280 px is 62.5 px left of it at 8000 px
    assert d.rotation_axis is not None
    np.testing.assert_allclose(d.rotation_axis, (0.0, -1.0, 62.5), atol=1e-9)
    assert VideoResult.load(tmp_path / "out" / "result.json") == res


def test_bad_intrinsics_fail_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             model_path: Path, tiny_video: Path) -> None:
    for text in ("-500,-500,320,240", "0,0,320,240", "500,500,nan,240", "inf,500,320,240", "1e999,1,1,1", "a,b,c,d"):
        code, err = _run([str(tiny_video), "-o", str(tmp_path / "out"), f"--intrinsics={text}",
                          "--model", str(tmp_path / "never-loaded.pt")], capsys)
        _assert_one_line_error(code, err, "--intrinsics")
    assert not (tmp_path / "out").exists()


def test_hostile_numeric_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str], tiny_video: Path) -> None:
    for flags in (["--fov", "nan"], ["--fov", "400"], ["--score-threshold", "inf"], ["--stride", "-3"],
                  ["--threads", "0"], ["--start", "5", "--end", "2"], ["--stride", "9" * 5000], ["--device", "tpu"],
                  ["--no-such-flag"], ["--formats", ""], ["--formats", ",,"], ["--formats", "../x"]):
        code, err = _run([str(tiny_video), "-o", str(tmp_path / "out"), *flags], capsys)
        _assert_one_line_error(code, err)
    assert not (tmp_path / "out").exists()


def test_malformed_model_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], tiny_video: Path,
                               model_path: Path) -> None:
    good = torch.load(model_path, weights_only=True)
    bad = {
        "no_config": {k: v for k, v in good.items() if k != "config"},
        "list_state": {**good, "model": [1, 2, 3]},
        "str_config": {**good, "config": "lite"},
        "none_tensors": {**good, "model": dict.fromkeys(good["model"])},
        "list_payload": [good["format"]],
        "empty": None,
    }
    for name, payload in bad.items():
        path = tmp_path / f"{name}.pt"
        if payload is None:
            path.write_bytes(b"")
        else:
            torch.save(payload, path)
        code, err = _run([str(tiny_video), "-o", str(tmp_path / "out"), "--model", str(path)], capsys)
        _assert_one_line_error(code, err, f"{name}.pt")
    (tmp_path / "folder.pt").mkdir()
    code, err = _run([str(tiny_video), "-o", str(tmp_path / "out"), "--model", str(tmp_path / "folder.pt")], capsys)
    _assert_one_line_error(code, err, "folder.pt")
    assert not (tmp_path / "out").exists()


def test_extreme_aspect_overlay_is_scaled(tmp_path: Path) -> None:
    # 20000x20: libx264 refuses the size; the overlay is scaled to fit (aspect kept) and every other file written.
    Image.fromarray(np.full((20, 20000, 3), 128, np.uint8)).save(tmp_path / "strip.png")
    analyze(tmp_path / "strip.png", tmp_path / "out", RunConfig(person_mask=False),
            detector=NoDetections(), progress=False)  # type: ignore[arg-type]
    import av

    with av.open(str(tmp_path / "out" / "overlay.mp4")) as container:
        stream = container.streams.video[0]
        assert (stream.width, stream.height) == (4096, 4)
        assert sum(1 for _ in container.decode(stream)) == 1
    assert VideoResult.load(tmp_path / "out" / "result.json").video.width == 20000


def test_overlay_that_cannot_be_encoded_fails_before_the_work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    from arti3d.export import overlay_video

    monkeypatch.setattr(overlay_video, "_encoder_accepts", lambda codec, w, h: False)
    Image.fromarray(np.zeros((20, 40, 3), np.uint8)).save(tmp_path / "small.png")

    class MustNotRun:
        def __call__(self, *args: object, **kwargs: object) -> None:
            raise AssertionError("the detector ran although the overlay cannot be written")

    with pytest.raises(Arti3dError, match="overlay.mp4 cannot be written for a 40x20 video"):
        analyze(tmp_path / "small.png", tmp_path / "out", RunConfig(person_mask=False), detector=MustNotRun(),  # type: ignore[arg-type]
                progress=False)
    assert not (tmp_path / "out").exists()


def test_hostile_paths_and_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    # a PNG that declares 100000 x 100000 pixels (a decompression bomb): refused, never decoded
    (tmp_path / "bomb.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 100000, 100000,
                                                                                          8, 2, 0, 0, 0))
                                        + chunk(b"IDAT", zlib.compress(b"\x00" * 100)) + chunk(b"IEND", b""))
    (tmp_path / "empty.mp4").write_bytes(b"")
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    (tmp_path / "binimgs").mkdir()
    (tmp_path / "binimgs" / "a.jpg").write_bytes(b"\xff\xd8\xff" + bytes(range(256)) * 4)
    for source, needle in ((tmp_path / "bomb.png", "bomb.png"), (tmp_path / "empty.mp4", "empty"),
                           (tmp_path / "loop1", "loop1"), (tmp_path / "binimgs", "a.jpg"), (Path("/dev/null"), "null")):
        code, err = _run([str(source), "-o", str(tmp_path / "out"), "--model", str(model_path)], capsys)
        _assert_one_line_error(code, err, needle)
    code, err = _run([str(tmp_path / "bomb.png"), "-o", str(tmp_path / "loop1"), "--model", str(model_path)], capsys)
    _assert_one_line_error(code, err, "loop1")
    assert not (tmp_path / "out").exists()
