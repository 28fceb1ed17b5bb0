"""Batch runs: inputs expanded, one folder and one summary row per video, failures recorded, resumable, the
output-folder rules of ``arti3d run``, the detector loaded once, local processes and dask."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from PIL import Image

from arti3d.batch import SUMMARY_CSV, SUMMARY_JSONL, expand_inputs, is_batch, run_batch
from arti3d.batch import runner as batch_runner
from arti3d.cli.main import main
from arti3d.errors import InputError
from arti3d.io.output_folder import MARKER_NAME
from arti3d.pipeline import RunConfig
from tests.badinput.conftest import tiny_frames
from tests.io.media import write_video


def _cfg(model: Path) -> RunConfig:
    return RunConfig(model=str(model), person_mask=False, formats=("json",))


def _csv(folder: Path) -> list[dict[str, str]]:
    with open(folder / SUMMARY_CSV, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_is_batch_and_expand_inputs(tmp_path: Path, videos: list[Path]) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(2):
        Image.fromarray(tiny_frames(1)[0]).save(frames / f"{i}.png")
    assert not is_batch([videos[0]]) and not is_batch([frames])
    assert is_batch([videos[0], videos[1]]) and is_batch([tmp_path / "in"])
    items = expand_inputs([tmp_path / "in", videos[0], frames])  # a folder of videos, a repeat, an image folder
    assert [i.path.name for i in items] == ["a.mp4", "b.mp4", "c.mp4", "frames"]
    assert [i.name for i in items] == ["a", "b", "c", "frames"]


def test_expand_inputs_refuses_ambiguous_folders(tmp_path: Path, videos: list[Path]) -> None:
    Image.fromarray(tiny_frames(1)[0]).save(tmp_path / "in" / "still.png")
    with pytest.raises(InputError, match="both images .* and videos"):
        expand_inputs([tmp_path / "in"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no videos .* and no images"):
        expand_inputs([tmp_path / "empty"])
    with pytest.raises(InputError, match="no such file"):
        expand_inputs([tmp_path / "missing.mp4"])


def test_manifest_input_gives_its_written_clips(tmp_path: Path) -> None:
    mined = tmp_path / "mined"
    (mined / "clips" / "v_0_12").mkdir(parents=True)
    write_video(mined / "clips" / "v_0_12" / "clip.mp4", tiny_frames(2), codec="libx264")
    records = [{"type": "clip", "video_id": "v", "attempt": "a1", "clip_id": "v_0_12", "decision": "written",
                "video": "clips/v_0_12/clip.mp4"},
               {"type": "clip", "video_id": "v", "attempt": "a1", "clip_id": "v_0_99", "decision": "dropped"},
               {"type": "video", "video_id": "v", "attempt": "a1", "status": "done"}]
    manifest = mined / "manifest.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in records))
    assert is_batch([manifest])
    (item,) = expand_inputs([manifest])
    assert item.name == "v_0_12" and item.path == mined / "clips" / "v_0_12" / "clip.mp4"


def test_batch_rows_failures_and_resume(tmp_path: Path, videos: list[Path], model_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    loads: list[str] = []
    real_load = batch_runner.load_detector
    monkeypatch.setattr(batch_runner, "load_detector", lambda m, d, *a: loads.append(m) or real_load(m, d, *a))
    batch_runner._cached_detector.cache_clear()
    out = tmp_path / "out"
    summary = run_batch(expand_inputs(videos), out, _cfg(model_path))
    assert [(r.video_id, r.status) for r in summary.rows] == [("a", "done"), ("b", "done"), ("c", "failed")]
    assert len(loads) == 1  # the detector is loaded once, not once per video
    assert "not a video PyAV can read" in summary.rows[2].error
    assert (out / "a" / "result.json").is_file() and (out / "b" / "result.json").is_file()
    assert not (out / "c").exists()  # a failed video leaves nothing
    rows = _csv(out)
    assert [r["video_id"] for r in rows] == ["a", "b", "c"]
    assert rows[0]["type"] == "none" and rows[0]["frames_analysed"] == "2" and rows[0]["outdir"] == "a"
    assert [json.loads(line)["status"] for line in (out / SUMMARY_JSONL).read_text().splitlines()] == [
        "done", "done", "failed"]
    videos[2].unlink()
    write_video(videos[2], tiny_frames(2), codec="libx264")  # fixed: the next run tries it again
    again = run_batch(expand_inputs(videos), out, _cfg(model_path))
    assert [(r.video_id, r.status) for r in again.rows] == [("a", "skipped"), ("b", "skipped"), ("c", "done")]
    redo = run_batch(expand_inputs(videos[:1]), out, _cfg(model_path), overwrite=True)
    assert [r.status for r in redo.rows] == ["done"]


def test_batch_ids_of_same_named_videos(tmp_path: Path, model_path: Path) -> None:
    paths = []
    for folder in ("x", "y"):
        (tmp_path / folder).mkdir()
        paths.append(write_video(tmp_path / folder / "clip.mp4", tiny_frames(2), codec="libx264"))
    first = run_batch(expand_inputs(paths), tmp_path / "out", _cfg(model_path))
    ids = [r.video_id for r in first.rows]
    assert len(set(ids)) == 2 and all(i.startswith("clip-") for i in ids)
    second = run_batch(expand_inputs(paths[::-1]), tmp_path / "out", _cfg(model_path))
    assert {r.video_id: r.status for r in second.rows} == dict.fromkeys(ids, "skipped")  # same ids, any order


def test_batch_folder_rules(tmp_path: Path, videos: list[Path], model_path: Path) -> None:
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("my file")
    with pytest.raises(InputError, match="holds files arti3d did not write"):
        run_batch(expand_inputs(videos), user, _cfg(model_path))
    assert sorted(p.name for p in user.iterdir()) == ["notes.txt"]
    with pytest.raises(InputError, match="contains the input"):
        run_batch(expand_inputs(videos), tmp_path, _cfg(model_path))
    out = tmp_path / "out"
    run_batch(expand_inputs(videos[:1]), out, _cfg(model_path))
    leftover = out / ".a.tmp-999999999-x"  # left by a killed run (no such process)
    leftover.mkdir()
    (leftover / "result.json").write_text("{}")
    run_batch(expand_inputs(videos[:2]), out, _cfg(model_path))
    assert not leftover.exists()
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER_NAME, "a", "b", SUMMARY_CSV, SUMMARY_JSONL])
    # a single run with --overwrite into the batch folder keeps the per-video folders (arti3d's own)
    code = main(["run", str(videos[0]), "-o", str(out), "--overwrite", "--model", str(model_path), "--no-progress",
                 "--no-person-mask", "--formats", "json"])
    assert code == 0 and (out / "a" / "result.json").is_file() and (out / "result.json").is_file()
    (out / "b" / "notes.txt").write_text("a user's file in a per-video folder makes it the user's")
    with pytest.raises(InputError, match="b/"):
        run_batch(expand_inputs(videos[:2]), out, _cfg(model_path), overwrite=True)
    assert (out / "b" / "notes.txt").is_file() and (out / "b" / "result.json").is_file()


def test_batch_in_two_processes(tmp_path: Path, videos: list[Path], model_path: Path) -> None:
    summary = run_batch(expand_inputs(videos), tmp_path / "out", _cfg(model_path), workers=2)
    assert [r.status for r in summary.rows] == ["done", "done", "failed"]


def test_batch_on_a_dask_cluster(tmp_path: Path, videos: list[Path], model_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        summary = run_batch(expand_inputs(videos), tmp_path / "out", _cfg(model_path),
                            scheduler=cluster.scheduler_address)
    assert [r.status for r in summary.rows] == ["done", "done", "failed"]


def test_cli_batch(tmp_path: Path, videos: list[Path], model_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", str(tmp_path / "in"), "-o", str(tmp_path / "out"), "--model", str(model_path), "--no-progress",
            "--no-person-mask", "--formats", "json,html"]
    assert main(args) == 0  # one failure does not fail the batch
    out = capsys.readouterr().out
    assert "batch of 3 videos" in out and "2 done, 0 skipped (finished before), 1 failed" in out
    assert (tmp_path / "out" / "a" / "viewer.html").is_file()
    (tmp_path / "in" / "a.mp4").unlink()
    (tmp_path / "in" / "b.mp4").unlink()
    assert main([*args, "--overwrite"]) == 1  # every video failed
