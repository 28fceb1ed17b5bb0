"""The bad-input corpus: hostile files generated on the fly (small, fast), and the one-line-error check.

Classes (the issue's list): missing, empty, truncated, wrong type (binary, a folder where a file is expected,
a file where a folder is expected), huge (numbers and sizes), hostile paths (``../``), hostile numbers
(5000-digit integers, ``NaN``, ``1e999``), and deeply nested documents.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from arti3d.cli.main import main

#: Binary bytes that are not UTF-8 (a PNG header and a NUL).
BINARY = b"\x89PNG\r\n\x1a\n\x00\xff\xfe" * 64


def huge_int_json(key: str = "value") -> str:
    """A JSON object holding an integer of 5000 digits (Python refuses to convert more than 4300)."""
    return '{"' + key + '": ' + "7" * 5000 + "}"


def deep_json(depth: int = 100_000) -> str:
    """An array nested ``depth`` levels deep (past Python's recursion limit)."""
    return "[" * depth + "]" * depth


#: Text documents every JSON reader must refuse on one line: name -> content.
HOSTILE_JSON: dict[str, str | bytes] = {
    "empty": "",
    "truncated": '{"schema_version": "1.0", "video": {"source": "x.mp4", "wid',
    "binary": BINARY,
    "huge_int": huge_int_json(),
    "deep": deep_json(),
    "nan": '{"value": NaN}',
    "overflow": '{"value": 1e999}',
    "list": "[1, 2, 3]",
}


def write_corpus(folder: Path, entries: dict[str, str | bytes], suffix: str) -> dict[str, Path]:
    """Write each entry to ``folder/<name><suffix>``; returns name -> path."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, content in entries.items():
        path = folder / f"{name}{suffix}"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        out[name] = path
    return out


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``arti3d ARGS`` in this process; returns (exit status, stderr)."""
    capsys.readouterr()
    code = main(args)
    return code, capsys.readouterr().err


def assert_one_line_error(code: int, err: str, *needles: str) -> str:
    """Exit status 2 and exactly one non-empty stderr line (no traceback) holding every needle."""
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def tree(folder: Path) -> list[str]:
    """Every path below ``folder`` (relative, sorted), to compare before/after."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def dead_pid() -> int:
    """The id of a process that has exited (for leftovers of a 'killed' run)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def unwritable_parent() -> Path:
    """A folder in which even root cannot create anything (``/proc`` refuses new entries)."""
    if not Path("/proc/self").is_dir():
        pytest.skip("needs /proc")
    return Path("/proc")


def each(entries: dict[str, Path], check: Callable[[str, Path], None]) -> None:
    """Run ``check`` on every corpus entry, naming the entry in a failure."""
    for name, path in entries.items():
        try:
            check(name, path)
        except AssertionError as exc:
            raise AssertionError(f"corpus entry {name!r} ({path.name}): {exc}") from exc
