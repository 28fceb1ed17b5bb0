"""``arti3d --help`` stays light: the CLI imports torch, mediapipe and matplotlib only in the command that needs
them (the start-up time itself is measured in benchmarks/bench_cli.py, never asserted here)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "torchvision", "mediapipe", "matplotlib", "distributed")


def _modules_after(code: str) -> set[str]:
    probe = f"import sys, json\n{code}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_cli_import_and_parse_do_not_import_heavy_modules() -> None:
    loaded = _modules_after("from arti3d.cli.main import build_parser\nbuild_parser()")
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


@pytest.mark.parametrize("command", ["", "run", "demo", "mine", "train", "synth", "eval", "convert-official"])
def test_help_does_not_import_heavy_modules(command: str) -> None:
    argv = [command, "--help"] if command else ["--help"]
    code = ("import contextlib, io\nfrom arti3d.cli.main import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    main({argv!r})")
    loaded = _modules_after(code)
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
