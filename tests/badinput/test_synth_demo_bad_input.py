"""``arti3d synth``, ``demo`` and ``selfcheck`` on bad input: hostile numbers and sizes are refused with the
reason before anything is rendered or written; output paths that are files are one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from arti3d.synth import SynthConfig
from arti3d.synth.config import MAX_MEMORY_BYTES
from tests.badinput.corpus import BINARY, assert_one_line_error, run_cli, unwritable_parent


def _synth(out: Path, *flags: str) -> list[str]:
    return ["synth", "--out", str(out), "--clips", "1", "--frames", "2", "--size", "64x48", "--no-video", *flags]


@pytest.mark.parametrize(("flags", "needle"), [
    (["--fps", "inf"], "fps"), (["--fps", "nan"], "fps"), (["--fps", "0"], "fps"), (["--fps", "-30"], "fps"),
    (["--fps", "1e9"], "fps"),
    (["--size", "40000x40000"], "at most 4096 px"), (["--size", "0x0"], ">= 32"), (["--size", "33x48"], "even"),
    (["--size", "abc"], "--size"), (["--size", "640x480x3"], "--size"), (["--size", "9" * 5000 + "x480"], "--size"),
    (["--size", "4096x4096", "--frames", "90"], "GiB of memory"), (["--frames", str(10**9)], "GiB of memory"),
    (["--frames", "1"], "--frames must be"), (["--clips", "-1"], "--clips"), (["--clips", str(10**12)], "--clips"),
    (["--workers", "0"], "--workers"), (["--workers", "100000"], "--workers"), (["--seed", "-1"], "--seed"),
    (["--negatives", "2"], "--negatives must be"), (["--negatives", "nan"], "--negatives must be"),
    (["--shake", "inf"], "--shake must be"), (["--depth", "some"], "--depth"), (["--frames", "ten"], "--frames"),
])
def test_hostile_numbers_and_flags(flags: list[str], needle: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_cli(_synth(tmp_path / "out", *flags), capsys)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "out").exists()


def test_size_bound_is_about_memory() -> None:
    cfg = SynthConfig(width=1280, height=720, num_frames=90)
    assert cfg.memory_estimate_bytes < MAX_MEMORY_BYTES
    with pytest.raises(ValueError, match=r"needs about 1\d\.\d GiB"):
        SynthConfig(width=4096, height=4096, num_frames=90)
    SynthConfig(width=4096, height=4096, num_frames=90, render_frames="keyframes")  # 9 frames fit


def test_output_and_texture_paths(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a user's file")
    for out, needle in ((blocker, "not a folder"), (blocker / "sub", "not writable"),
                        (unwritable_parent() / "arti3d-synth", "not writable")):
        code, err = run_cli(_synth(out), capsys)
        assert_one_line_error(code, err, needle)
    assert blocker.read_text() == "a user's file"
    (tmp_path / "photos").mkdir()
    (tmp_path / "photos" / "notes.txt").write_text("no images")
    for textures in (tmp_path / "none", blocker, tmp_path / "photos"):
        code, err = run_cli(_synth(tmp_path / "out", "--textures", str(textures)), capsys)
        assert_one_line_error(code, err, "--textures")
    assert not (tmp_path / "out").exists()


def test_preview_of_broken_datasets(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_cli(["synth", "--out", str(tmp_path / "empty"), "--clips", "0", "--preview"], capsys)
    assert_one_line_error(code, err, "no clips")
    clip = tmp_path / "ds" / "clips" / "c0"
    clip.mkdir(parents=True)
    (clip / "gt.json").write_bytes(BINARY)
    code, err = run_cli(["synth", "--out", str(tmp_path / "ds"), "--clips", "0", "--preview"], capsys)
    assert_one_line_error(code, err, "gt.json")


def test_corrupt_extra_npz_in_preview(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_cli(_synth(tmp_path / "ds"), capsys)
    assert code == 0, err
    (extra,) = (tmp_path / "ds").glob("clips/*/extra.npz")
    extra.write_bytes(extra.read_bytes()[:100])
    code, err = run_cli(["synth", "--out", str(tmp_path / "ds"), "--clips", "0", "--preview"], capsys)
    assert_one_line_error(code, err, "extra.npz")


@pytest.mark.parametrize("flags", [["--frames", "0"], ["--frames", str(10**6)], ["--frames", "x"], ["--seed", "-1"],
                                   ["--seed", "9" * 5000], ["--bogus"]])
def test_demo_bad_flags(flags: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_cli(["demo", "-o", str(tmp_path / "demo"), "--no-progress", *flags], capsys)
    assert_one_line_error(code, err)
    assert not (tmp_path / "demo").exists()


def test_demo_output_paths(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, needle in ((blocker, "not a folder"), (blocker / "sub", "not writable"), (Path("/"), "root")):
        code, err = run_cli(["demo", "-o", str(out), "--no-progress"], capsys)
        assert_one_line_error(code, err, needle)
    code, err = run_cli(["demo", "-o", str(tmp_path / "d"), "--no-progress", "--model", str(blocker)], capsys)
    assert_one_line_error(code, err, "file")
    assert not (tmp_path / "d").exists()


def test_unknown_command_and_selfcheck_flags(capsys: pytest.CaptureFixture[str]) -> None:
    for args in (["no-such-command"], [], ["selfcheck", "--bogus"], ["run", "--help-me"]):
        code, err = run_cli(args, capsys)
        assert_one_line_error(code, err)
