"""Output folders of ``run`` and ``demo``: only arti3d's own files are ever replaced (else a user's data is lost)."""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

import pytest

from arti3d.demo import run_demo
from arti3d.errors import InputError
from arti3d.export import WRITERS
from arti3d.io.output_folder import MARKER_NAME, foreign_entries, owned_files
from arti3d.pipeline import RunConfig, analyze
from tests.badinput.conftest import NoDetections
from tests.badinput.corpus import assert_one_line_error, dead_pid, run_cli, tree, unwritable_parent

JSON_ONLY = RunConfig(person_mask=False, formats=("json",))
ALL = RunConfig(person_mask=False)


def _analyze(source: Path, out: Path, config: RunConfig = JSON_ONLY, overwrite: bool = False) -> None:
    analyze(source, out, config, overwrite=overwrite, detector=NoDetections(), progress=False)  # type: ignore[arg-type]


def _run(args: list[str], capsys: pytest.CaptureFixture[str], model_path: Path) -> tuple[int, str]:
    return run_cli(["run", "--no-progress", "--no-person-mask", "--model", str(model_path), "--formats", "json",
                    *args], capsys)


def test_outputs_are_listed_in_the_marker(tmp_path: Path, tiny_video: Path) -> None:
    _analyze(tiny_video, tmp_path / "out", ALL)
    listed = owned_files(tmp_path / "out")
    assert {"result.json", "overlay.mp4", "viewer.html"} <= listed
    assert listed == {str(p.relative_to(tmp_path / "out")) for p in (tmp_path / "out").rglob("*")
                      if p.is_file() and p.name != MARKER_NAME}
    assert foreign_entries(tmp_path / "out") == []


def test_overwrite_replaces_only_its_own_outputs(tmp_path: Path, tiny_video: Path) -> None:
    out = tmp_path / "out"
    _analyze(tiny_video, out, ALL)
    _analyze(tiny_video, out, JSON_ONLY, overwrite=True)  # fewer formats: the stale files go
    assert sorted(p.name for p in out.iterdir()) == [MARKER_NAME, "result.json"]
    assert owned_files(out) == {"result.json"}


def test_overwrite_refuses_a_folder_with_a_users_file(tmp_path: Path, tiny_video: Path,
                                                      capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    out = tmp_path / "out"
    _analyze(tiny_video, out)
    (out / "notes.txt").write_text("mine")
    (out / "photos").mkdir()
    before = tree(out)
    code, err = _run([str(tiny_video), "-o", str(out), "--overwrite"], capsys, model_path)
    assert_one_line_error(code, err, "did not write", "notes.txt", "photos/")
    assert tree(out) == before and (out / "notes.txt").read_text() == "mine"


def test_overwrite_of_a_plain_folder_deletes_nothing(tmp_path: Path, tiny_video: Path,
                                                     capsys: pytest.CaptureFixture[str], model_path: Path) -> None:
    home = tmp_path / "home"
    (home / "docs").mkdir(parents=True)
    (home / "docs" / "thesis.tex").write_text("years of work")
    (home / ".bashrc").write_text("export X=1")
    before = tree(home)
    code, err = _run([str(tiny_video), "-o", str(home), "--overwrite"], capsys, model_path)
    assert_one_line_error(code, err, "home", "did not write")
    assert tree(home) == before


def test_input_inside_the_output_folder_is_never_deleted(tmp_path: Path, tiny_video: Path,
                                                         capsys: pytest.CaptureFixture[str],
                                                         model_path: Path) -> None:
    out = tmp_path / "O"
    out.mkdir()
    video = shutil.copy(tiny_video, out / "input.mp4")
    code, err = _run([str(video), "-o", str(out), "--overwrite"], capsys, model_path)
    assert_one_line_error(code, err, "contains the input", "input.mp4")
    assert Path(video).read_bytes() == tiny_video.read_bytes()
    # the same when the input is one of arti3d's own files (the demo's input/clip.mp4)
    _analyze(tiny_video, tmp_path / "demo_out")
    with pytest.raises(InputError, match="contains the input"):
        run_demo_input = tmp_path / "demo_out" / "input" / "clip.mp4"
        _analyze(run_demo_input, tmp_path / "demo_out", overwrite=True)
    # an image folder as its own output folder
    with pytest.raises(InputError, match="contains the input"):
        _analyze(out, out, overwrite=True)
    assert Path(video).is_file()


def test_demo_refuses_a_folder_of_other_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    home = tmp_path / "home"
    home.mkdir()
    (home / "keep.txt").write_text("mine")
    code, err = run_cli(["demo", "-o", str(home), "--no-progress"], capsys)
    assert_one_line_error(code, err, "home", "did not write")
    assert tree(home) == ["keep.txt"]


def test_demo_replaces_its_own_outputs(tmp_path: Path, tiny_video: Path, model_path: Path) -> None:
    out = tmp_path / "demo_out"
    _analyze(tiny_video, out, ALL)  # an earlier run's outputs may be replaced
    report = run_demo(out, num_frames=3, size=(96, 64), model=str(model_path), progress=False)
    assert report.clip_path == out.resolve() / "input" / "clip.mp4" and report.clip_path.is_file()
    assert {"result.json", "input/clip.mp4", "input/gt.json"} <= owned_files(out)
    assert foreign_entries(out) == []
    (out / "mine.txt").write_text("a user's file")
    with pytest.raises(InputError, match="did not write"):
        run_demo(out, num_frames=3, size=(96, 64), model=str(model_path), progress=False)
    assert (out / "mine.txt").is_file() and (out / "input" / "clip.mp4").is_file()


def test_dot_is_checked_before_the_analysis(tmp_path: Path, tiny_video: Path, capsys: pytest.CaptureFixture[str],
                                            model_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    inode = work.stat().st_ino
    code, err = _run([str(tiny_video), "-o", "."], capsys, model_path)  # empty: fine, and the folder is kept
    assert code == 0, err
    assert (work / "result.json").is_file() and os.stat(".").st_ino == inode
    code, err = _run([str(tiny_video), "-o", "."], capsys, model_path)  # refused before any work
    assert_one_line_error(code, err, str(work), "not empty", "--overwrite")
    _analyze(tiny_video, Path("."), overwrite=True)
    assert os.stat(".").st_ino == inode and sorted(p.name for p in work.iterdir()) == [MARKER_NAME, "result.json"]
    (work / "todo.txt").write_text("x")
    with pytest.raises(InputError, match="todo.txt"):
        _analyze(tiny_video, Path("."), overwrite=True)
    assert (work / "todo.txt").is_file()


def test_leftovers_of_a_killed_run_are_removed(tmp_path: Path, tiny_video: Path,
                                               caplog: pytest.LogCaptureFixture) -> None:
    stale = tmp_path / f".out.tmp-{dead_pid()}-abcd1234"
    stale.mkdir()
    (stale / "result.json").write_text('{"partial')
    live = tmp_path / f".out.tmp-{os.getpid()}-efgh5678"  # a run still in progress: kept
    live.mkdir()
    with caplog.at_level(logging.WARNING):
        _analyze(tiny_video, tmp_path / "out")
    assert not stale.exists() and live.is_dir()
    assert any("interrupted run" in r.getMessage() for r in caplog.records)
    assert any("still in progress" in r.getMessage() for r in caplog.records)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")) == [live.name]


def test_bad_input_leaves_no_new_folders(tmp_path: Path, tiny_video: Path, capsys: pytest.CaptureFixture[str],
                                         model_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code, err = _run([str(tmp_path / "missing.mp4"), "-o", str(tmp_path / "new" / "deeper" / "o")], capsys,
                     model_path)
    assert_one_line_error(code, err, "missing.mp4")
    assert not (tmp_path / "new").exists()

    def broken_writer(*args: object) -> list[Path]:
        raise InputError("the disk is full (simulated)")

    monkeypatch.setitem(WRITERS, "json", broken_writer)
    with pytest.raises(InputError, match="simulated"):
        _analyze(tiny_video, tmp_path / "new" / "deeper" / "o")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_output_path_problems(tmp_path: Path, tiny_video: Path, capsys: pytest.CaptureFixture[str],
                              model_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file")
    for out, needle in ((blocker, "not a folder"), (blocker / "sub", "not writable"),
                        (unwritable_parent() / "arti3d-out", "not writable"), (Path("/"), "root")):
        code, err = _run([str(tiny_video), "-o", str(out)], capsys, model_path)
        assert_one_line_error(code, err, needle)
    assert blocker.read_text() == "a file"


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores folder permissions")
def test_read_only_output_folder(tmp_path: Path, tiny_video: Path, capsys: pytest.CaptureFixture[str],
                                 model_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, err = _run([str(tiny_video), "-o", str(locked / "out")], capsys, model_path)
        assert_one_line_error(code, err, "not writable")
    finally:
        locked.chmod(0o700)


def test_a_users_folder_is_refused_without_walking_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    home = tmp_path / "home"
    (home / "deep" / "er").mkdir(parents=True)
    for i in range(5):
        (home / f"f{i}.txt").write_text("x")

    def no_walk(*args: object, **kwargs: object) -> None:
        raise AssertionError("a folder without arti3d's marker was walked")

    monkeypatch.setattr(os, "walk", no_walk)
    with pytest.raises(InputError, match=r"deep/, f0\.txt, f1\.txt and more"):
        _analyze(tmp_path / "never-read.mp4", home, overwrite=True)
