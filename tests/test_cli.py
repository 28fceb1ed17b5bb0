"""The CLI: the self-check runs and passes; bad flags give a one-line error."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from arti3d.cli.main import SUBCOMMANDS, build_parser, main


def test_selfcheck_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selfcheck", "--frames", "8", "--size", "320x240"]) == 0
    out = capsys.readouterr().out
    assert "all checks passed" in out and "NO" not in out


def test_selfcheck_bad_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selfcheck", "--size", "big"]) == 2
    assert "--size must look like" in capsys.readouterr().err


#: The subcommands the README documents.
DOCUMENTED = {"run", "demo", "eval", "mine", "synth", "train", "convert-official", "selfcheck"}


def test_no_unimplemented_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) >= DOCUMENTED
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    for module in SUBCOMMANDS:
        assert f"`{module.NAME}`" in readme, f"the README does not document {module.NAME}"
        source = inspect.getsource(module)
        assert "NotImplementedError" not in source and "not implemented" not in source.lower(), module.NAME
        with pytest.raises(SystemExit) as info:
            sub.choices[module.NAME].parse_args(["--help"])
        assert info.value.code == 0 and f"arti3d {module.NAME}" in capsys.readouterr().out
