"""``arti3d synth`` end to end on a tiny dataset, the contact sheet, and its one-line errors."""

from __future__ import annotations

import json

import cv2

from arti3d.cli.main import main


def test_synth_cli_writes_dataset_and_preview(tmp_path, capsys):
    out = tmp_path / "ds"
    rc = main(["synth", "--out", str(out), "--clips", "3", "--seed", "5", "--frames", "12", "--size", "160x120",
               "--no-video", "--negatives", "0.34", "--preview"])
    assert rc == 0
    assert "wrote 3 clips" in capsys.readouterr().out
    clips = sorted(p.name for p in (out / "clips").iterdir())
    assert clips == [f"s0000000005_{i:05d}_0" for i in range(3)]
    total = sum(len(json.loads((out / f"cached_set_{s}.json").read_text())["data"]) for s in ("train", "val", "test"))
    assert total == 3 * 1  # 12 frames -> key frame 5 only
    sheet = cv2.imread(str(out / "preview.png"))
    assert sheet is not None and sheet.shape[1] == 960 and sheet.shape[0] >= 3 * 200


def test_synth_cli_reports_bad_size_on_one_line(tmp_path, capsys):
    rc = main(["synth", "--out", str(tmp_path), "--clips", "1", "--size", "640by480"])
    err = capsys.readouterr().err
    assert rc == 2 and "--size" in err and err.count("\n") == 1


def test_preview_without_clips_is_an_input_error(tmp_path, capsys):
    rc = main(["synth", "--out", str(tmp_path), "--clips", "0", "--preview"])
    assert rc == 2 and "no clips" in capsys.readouterr().err
