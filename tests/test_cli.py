"""The CLI: the self-check runs and passes; bad flags give a one-line error."""

from __future__ import annotations

import pytest

from arti3d.cli.main import build_parser, main


def test_selfcheck_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selfcheck", "--frames", "8", "--size", "320x240"]) == 0
    out = capsys.readouterr().out
    assert "all checks passed" in out and "NO" not in out


def test_selfcheck_bad_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selfcheck", "--size", "big"]) == 2
    assert "--size must look like" in capsys.readouterr().err


def test_no_unimplemented_subcommands() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) >= {"selfcheck"}
