"""``arti3d eval``, ``train`` and ``convert-official`` on bad input: hostile JSON/TOML documents, folders where
files are expected, output paths that are files: one line, exit 2, nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from arti3d.io.documents import load_json_document, load_toml_document
from arti3d.pipeline import RunConfig, analyze
from tests.badinput.conftest import NoDetections
from tests.badinput.corpus import BINARY, HOSTILE_JSON, assert_one_line_error, each, run_cli, write_corpus


@pytest.fixture(scope="module")
def result_json(tmp_path_factory: pytest.TempPathFactory, tiny_video: Path) -> Path:
    """A valid result.json (and it serves as its own ground truth)."""
    out = tmp_path_factory.mktemp("pred") / "run"
    analyze(tiny_video, out, RunConfig(person_mask=False, formats=("json",)), detector=NoDetections(),  # type: ignore[arg-type]
            progress=False)
    return out / "result.json"


def test_hostile_prediction_files(tmp_path: Path, result_json: Path, capsys: pytest.CaptureFixture[str]) -> None:
    corpus = write_corpus(tmp_path / "bad", HOSTILE_JSON, ".json")

    def check(name: str, path: Path) -> None:
        for pred, gt in ((path, result_json), (result_json, path)):  # as the prediction, then as the ground truth
            code, err = run_cli(["eval", "--pred", str(pred), "--gt", str(gt)], capsys)
            assert_one_line_error(code, err, path.name)

    each(corpus, check)


def test_prediction_folder_corpus(tmp_path: Path, result_json: Path, capsys: pytest.CaptureFixture[str]) -> None:
    preds = tmp_path / "preds"
    (preds / "a" / "result.json").mkdir(parents=True)  # a folder named result.json is no result
    shutil.copy(result_json, preds / "b.json")
    code, err = run_cli(["eval", "--pred", str(preds), "--gt", str(result_json)], capsys)
    assert_one_line_error(code, err, "no result.json found")
    (preds / "c").mkdir()
    (preds / "c" / "result.json").write_text(HOSTILE_JSON["deep"])  # type: ignore[arg-type]
    code, err = run_cli(["eval", "--pred", str(preds), "--gt", str(result_json)], capsys)
    assert_one_line_error(code, err, "c/result.json", "nested")
    for missing in (tmp_path / "none", tmp_path / "none.json"):
        code, err = run_cli(["eval", "--pred", str(missing), "--gt", str(result_json)], capsys)
        assert_one_line_error(code, err, "no such file")
        code, err = run_cli(["eval", "--pred", str(result_json), "--gt", str(missing)], capsys)
        assert_one_line_error(code, err, "no such file")
    empty = tmp_path / "empty"
    empty.mkdir()
    code, err = run_cli(["eval", "--pred", str(result_json), "--gt", str(empty)], capsys)
    assert_one_line_error(code, err, "empty", "no clips")


def test_eval_out_problems(tmp_path: Path, result_json: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "metrics"
    blocker.write_text("a user's file")
    for out, needle in ((blocker, "not a folder"), (blocker / "sub", "not writable"),
                        (Path("/proc/arti3d-eval"), "not writable")):
        code, err = run_cli(["eval", "--pred", str(result_json), "--gt", str(result_json), "--out", str(out)], capsys)
        assert_one_line_error(code, err, needle)
    assert blocker.read_text() == "a user's file"
    code, err = run_cli(["eval", "--pred", str(result_json), "--gt", str(result_json), "--out",
                         str(tmp_path / "new" / "eval")], capsys)
    assert code == 0, err
    assert (tmp_path / "new" / "eval" / "metrics.json").is_file()
    code, err = run_cli(["eval", "--pred", str(result_json), "--gt", str(result_json), "--protocol", "lenient"],
                        capsys)
    assert_one_line_error(code, err, "--protocol")


def test_hostile_training_configs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    corpus = {**write_corpus(tmp_path / "json", HOSTILE_JSON, ".json"),
              **{f"toml_{k}": v for k, v in write_corpus(tmp_path / "toml", {
                  "binary": BINARY, "huge_int": "batch_size = " + "9" * 5000, "inf": "lr = inf",
                  "deep": "x = " + "[" * 5000 + "]" * 5000, "truncated": "[data\ntrain_json = 'a", "array": "= [1]",
                  "stages_int": "out_dir = 'o'\nstages = 5\n", "data_int": "out_dir = 'o'\ndata = 5\n",
                  "stages_list": "out_dir = 'o'\nstages = [1, 2]\n", "out_dir_int": "out_dir = 5\n",
              }, ".toml").items()}}
    corpus["folder"] = tmp_path / "folder.toml"
    corpus["folder"].mkdir()
    corpus["missing"] = tmp_path / "missing.toml"

    def check(name: str, path: Path) -> None:
        code, err = run_cli(["train", "--config", str(path), "--no-progress"], capsys)
        assert_one_line_error(code, err, path.name)

    each(corpus, check)


def test_document_reader_refuses_what_the_parsers_choke_on(tmp_path: Path) -> None:
    from arti3d.errors import InputError

    (tmp_path / "deep.toml").write_text("x = " + "[" * 50 + "]" * 50)
    (tmp_path / "ok.toml").write_text("a = [[1, 2], [3]]\nb = 1.5\n")
    with pytest.raises(InputError, match="nested deeper than 10 levels"):
        load_toml_document(tmp_path / "deep.toml", max_depth=10)
    assert load_toml_document(tmp_path / "ok.toml") == {"a": [[1, 2], [3]], "b": 1.5}
    (tmp_path / "big.json").write_text("[" + ",".join(["1"] * 1000) + "]")
    with pytest.raises(InputError, match="too large"):
        load_json_document(tmp_path / "big.json", max_bytes=100)
    assert load_json_document(tmp_path / "big.json") == [1] * 1000


def test_convert_official_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good_shape = tmp_path / "model_final.pth"
    torch.save({"model": {"backbone.bottom_up.stem.conv1.weight": torch.zeros(1)}}, good_shape)
    cases = {
        "missing": (tmp_path / "none.pth", tmp_path / "o.pt"),
        "binary": (tmp_path / "bin.pth", tmp_path / "o.pt"),
        "empty": (tmp_path / "empty.pth", tmp_path / "o.pt"),
        "list": (tmp_path / "list.pth", tmp_path / "o.pt"),
        "partial": (good_shape, tmp_path / "o.pt"),
        "out_is_input": (good_shape, good_shape),
        "out_is_folder": (good_shape, tmp_path),
        "out_under_file": (good_shape, good_shape / "o.pt"),
    }
    (tmp_path / "bin.pth").write_bytes(BINARY)
    (tmp_path / "empty.pth").write_bytes(b"")
    torch.save([1, 2, 3], tmp_path / "list.pth")
    before = good_shape.read_bytes()
    for name, (src, dst) in cases.items():
        code, err = run_cli(["convert-official", str(src), str(dst)], capsys)
        try:
            assert_one_line_error(code, err)
        except AssertionError as exc:
            raise AssertionError(f"{name}: {exc}") from exc
    assert good_shape.read_bytes() == before and not (tmp_path / "o.pt").exists()
