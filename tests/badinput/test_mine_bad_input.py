"""``arti3d mine`` on bad input: hostile Charades ids, same-stem videos, repeated paths, bad output folders and
annotation files, all one line and exit 2, and nothing read or written outside the given folders."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from arti3d.errors import InputError
from arti3d.mine.charades import read_charades_csv
from arti3d.mine.clips import ClipConfig
from arti3d.mine.hands import HandConfig
from arti3d.mine.manifest import Manifest
from arti3d.mine.runner import MineConfig, run_mining
from tests.badinput.corpus import BINARY, HOSTILE_JSON, assert_one_line_error, each, run_cli, tree, write_corpus
from tests.io.media import write_video
from tests.mine.scenes import static_video

NO_HANDS = MineConfig(clips=ClipConfig(max_side_px=96, write_video=False), hands=HandConfig(enabled=False))
_HEADER = "id,subject,scene,quality,relevance,verified,script,objects,descriptions,actions,length\n"


def _row(video_id: str, actions: str = "c008 0.0 6.0", length: str = "6.0") -> str:
    return f'{video_id},S,Kitchen,5,5,Yes,x,door,x,"{actions}",{length}\n'


def test_charades_ids_that_leave_the_folders_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    videos = tmp_path / "a" / "b" / "videos"
    videos.mkdir(parents=True)
    static_video(tmp_path / "a" / "x.mp4", np.random.default_rng(0), 7.0)  # what ../../x would find
    out = tmp_path / "a" / "b" / "out"
    for hostile in ("../../x", "..", "/etc/passwd", "a/b", "x\\y", ".hidden", "", "x" * 300, "ok\x00nul"):
        (tmp_path / "rows.csv").write_text(_HEADER + _row("GOOD1") + _row(hostile.replace('"', "")),
                                           encoding="utf-8")
        code, err = run_cli(["mine", "--charades", str(tmp_path / "rows.csv"), str(videos), "-o", str(out)], capsys)
        assert_one_line_error(code, err, "rows.csv", "line 3", "not a plain video name")
    assert tree(tmp_path / "a") == ["b", "b/videos", "x.mp4"]  # nothing written anywhere, not even out/


def test_charades_csv_corpus(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    corpus = write_corpus(tmp_path / "csv", {
        "empty": "", "binary": BINARY, "no_columns": "a,b\n1,2\n", "nan_length": _HEADER + _row("V1", length="nan"),
        "huge_length": _HEADER + _row("V1", length="9" * 5000), "inf_time": _HEADER + _row("V1", "c008 0 inf"),
        "bad_action": _HEADER + _row("V1", "c008 zero six"),
    }, ".csv")
    (tmp_path / "csv" / "folder.csv").mkdir()
    corpus["folder"] = tmp_path / "csv" / "folder.csv"
    corpus["missing"] = tmp_path / "csv" / "missing.csv"

    def check(name: str, path: Path) -> None:
        code, err = run_cli(["mine", "--charades", str(path), "-o", str(tmp_path / "out")], capsys)
        assert_one_line_error(code, err, path.name)

    each(corpus, check)
    assert not (tmp_path / "out").exists()
    (tmp_path / "ok.csv").write_text(_HEADER + _row("AB12_c-3"))
    (video,) = read_charades_csv(tmp_path / "ok.csv")
    assert video.video_id == "AB12_c-3"


def test_same_stem_in_another_folder_is_mined_not_skipped(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    first = static_video(tmp_path / "one" / "clip.mp4", rng, 4.0)
    second = static_video(tmp_path / "two" / "clip.mp4", rng, 4.0)
    out = tmp_path / "out"
    cfg = NO_HANDS
    a = run_mining([first], out, cfg, workers=1, progress=False)
    b = run_mining([second], out, cfg, workers=1, progress=False)
    assert [v.status for v in a.videos] == ["done"] and [v.status for v in b.videos] == ["done"]
    assert a.videos[0].video_id == "clip" and b.videos[0].video_id.startswith("clip-")
    again = run_mining([first, second], out, cfg, workers=1, progress=False)
    assert [v.status for v in again.videos] == ["skipped", "skipped"]
    assert [v.video_id for v in again.videos] == [a.videos[0].video_id, b.videos[0].video_id]


def test_the_same_path_twice_is_mined_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    video = static_video(tmp_path / "v.mp4", np.random.default_rng(4), 4.0)
    monkeypatch.chdir(tmp_path)
    cfg = NO_HANDS
    summary = run_mining([video, Path("v.mp4"), tmp_path / "." / "v.mp4"], tmp_path / "out", cfg, workers=1,
                         progress=False)
    assert [v.video_id for v in summary.videos] == ["v"]
    attempts = {r["attempt"] for r in Manifest.in_folder(tmp_path / "out").records() if r["type"] == "video"}
    assert len(attempts) == 1


def test_output_folder_problems(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = write_video(tmp_path / "v.mp4", [np.zeros((32, 32, 3), np.uint8)] * 3, codec="libx264")
    blocker = tmp_path / "file"
    blocker.write_text("mine")
    for out, needle in ((blocker, "not a folder"), (blocker / "sub", "sub"), (Path("/proc/arti3d-out"), "arti3d-out")):
        for mode in (["--no-hands", str(video)], ["--annotations", str(video)], ["--charades", str(video)]):
            code, err = run_cli(["mine", *mode, "-o", str(out)], capsys)
            assert_one_line_error(code, err, needle)
    assert blocker.read_text() == "mine"


def test_annotation_and_list_files_corpus(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mined"
    out.mkdir()
    (out / "manifest.jsonl").write_text("")
    corpus = write_corpus(tmp_path / "ann", {**HOSTILE_JSON, "huge_coord": '[{"clip_id": "c", "articulated": true, '
                                             '"boxes": [{"box": [0, 0, ' + "9" * 400 + ', 1], "type": "rotation"}]}]',
                                             "lines_binary": b'{"clip_id": "c"}\n' + BINARY}, ".jsonl")
    corpus.pop("empty")  # an empty annotation file is no annotation: valid, nothing imported
    (tmp_path / "ann" / "dir.jsonl").mkdir()
    corpus["folder"] = tmp_path / "ann" / "dir.jsonl"

    def check(name: str, path: Path) -> None:
        code, err = run_cli(["mine", "--annotations", str(path), "-o", str(out)], capsys)
        assert_one_line_error(code, err, path.name)

    each(corpus, check)
    (tmp_path / "val.txt").write_bytes(BINARY)
    code, err = run_cli(["mine", "--annotations", str(corpus["list"]), "-o", str(out), "--val-sources",
                         str(tmp_path / "val.txt")], capsys)
    assert_one_line_error(code, err, "val.txt", "UTF-8")
    for flags in (["--split-seed", "-1"], ["--negatives-per-shot", "-2"]):
        code, err = run_cli(["mine", "--annotations", str(corpus["list"]), "-o", str(out), *flags], capsys)
        assert_one_line_error(code, err)
    assert sorted(p.name for p in out.iterdir()) == ["manifest.jsonl"]


def test_binary_manifest_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "mined"
    out.mkdir()
    (out / "manifest.jsonl").write_bytes(BINARY)
    (tmp_path / "ann.json").write_text("[]")
    code, err = run_cli(["mine", "--annotations", str(tmp_path / "ann.json"), "-o", str(out)], capsys)
    assert_one_line_error(code, err, "manifest.jsonl")


def test_bad_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = tmp_path / "v.mp4"
    shutil.copy(write_video(tmp_path / "w.mp4", [np.zeros((32, 32, 3), np.uint8)] * 3, codec="libx264"), video)
    for flags in (["--stride", "0"], ["--analysis-size", "-1"], ["--max-speed", "nan"], ["--clip-size", "3"],
                  ["--workers", "x"], ["--category-min-score", "inf"], ["--source", "uploader"]):
        code, err = run_cli(["mine", str(video), "-o", str(tmp_path / "out"), "--no-hands", *flags], capsys)
        assert_one_line_error(code, err)
    code, err = run_cli(["mine", "-o", str(tmp_path / "out")], capsys)
    assert_one_line_error(code, err, "no VIDEOS")
    code, err = run_cli(["mine", "--charades", str(tmp_path / "none.csv"), "--clip-size", "2", "-o",
                         str(tmp_path / "out")], capsys)
    assert_one_line_error(code, err)
    with pytest.raises(InputError):
        read_charades_csv(tmp_path / "none.csv")
