"""Reading user-supplied text documents (JSON, JSON lines, TOML, plain lists) without ever raising anything
but :class:`arti3d.errors.InputError` (one line naming the file and the problem).

Hostile files are refused with a reason instead of a traceback: a folder or a device where a file was
expected, bytes that are not UTF-8, files past ``max_bytes``, numbers Python refuses to convert (integers of
more than 4300 digits) or that overflow to infinity, ``NaN``/``Infinity`` constants (not JSON), and
nesting deeper than ``max_depth`` (our formats need fewer than 10 levels; the parsers would otherwise hit
Python's recursion limit).
"""

from __future__ import annotations

import json
import math
import os
import sys
import tomllib
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from arti3d.errors import InputError

__all__ = ["MAX_DEPTH", "MAX_DOCUMENT_BYTES", "load_json_document", "load_json_lines", "load_toml_document",
           "read_text_document"]

#: Largest document read (bytes). result.json of a long video with masks stays far below it.
MAX_DOCUMENT_BYTES = 1 << 30
#: Deepest nesting of arrays/objects accepted.
MAX_DEPTH = 64


def read_text_document(path: str | os.PathLike[str], what: str = "file", *,
                       max_bytes: int = MAX_DOCUMENT_BYTES) -> str:
    """The UTF-8 text of a regular file; :class:`InputError` if missing, not a file, too big or not text."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file (a {what} was expected)")
    if not p.is_file():
        raise InputError(f"{p}: expected a {what}, got a {'folder' if p.is_dir() else 'special file'}")
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise InputError(f"{p}: {size} bytes is too large for a {what} (at most {max_bytes})")
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: not a UTF-8 text {what} (byte {exc.start} is {data[exc.start]:#04x}); "
                         "is it a binary file?") from None


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"the number {text[:20]}{'...' if len(text) > 20 else ''} is not finite")
    return value


def _no_constant(text: str) -> float:
    raise ValueError(f"{text} is not a JSON number")


def _depth(value: Any) -> int:
    """Nesting depth of arrays/objects (a scalar is 0), computed without recursion."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, dict):
            item = list(item.values())
        if isinstance(item, list):
            deepest = max(deepest, level + 1)
            stack.extend((child, level + 1) for child in item if isinstance(child, dict | list))
    return deepest


def _check_depth(value: Any, where: str, max_depth: int) -> Any:
    if _depth(value) > max_depth:
        raise InputError(f"{where}: nested deeper than {max_depth} levels")
    return value


def _parse(parse: Callable[[], Any], where: str, kind: str, max_depth: int) -> Any:
    try:
        value = parse()
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid {kind} ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid {kind} ({' '.join(str(exc).split())})") from None
    except RecursionError:
        raise InputError(f"{where}: nested too deeply to read (at most {max_depth} levels)") from None
    except ValueError as exc:  # 5000-digit integers, overflowing floats, NaN/Infinity
        reason = ' '.join(str(exc).split())
        if "integer string conversion" in reason:
            reason = f"an integer has more than {sys.get_int_max_str_digits()} digits"
        raise InputError(f"{where}: not valid {kind} ({reason[:200]})") from None
    return _check_depth(value, where, max_depth)


def _loads_json(text: str) -> Any:
    return json.loads(text, parse_float=_finite_float, parse_constant=_no_constant)


def load_json_document(path: str | os.PathLike[str], what: str = "JSON file", *, max_depth: int = MAX_DEPTH,
                       max_bytes: int = MAX_DOCUMENT_BYTES) -> Any:
    """Parse a strict JSON file (see the module docstring for what is refused)."""
    text = read_text_document(path, what, max_bytes=max_bytes)
    return _parse(lambda: _loads_json(text), str(path), "JSON", max_depth)


def load_json_lines(path: str | os.PathLike[str], what: str = "JSON lines file", *, max_depth: int = MAX_DEPTH,
                    max_bytes: int = MAX_DOCUMENT_BYTES) -> list[Any]:
    """One JSON value per non-blank line."""
    text = read_text_document(path, what, max_bytes=max_bytes)
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            out.append(_parse(partial(_loads_json, line), f"{path}: line {number}", "JSON", max_depth))
    return out


def load_toml_document(path: str | os.PathLike[str], what: str = "TOML file", *, max_depth: int = MAX_DEPTH,
                       max_bytes: int = MAX_DOCUMENT_BYTES) -> dict[str, Any]:
    """Parse a TOML file (a table); non-finite floats (``inf``, ``nan``) are refused."""
    text = read_text_document(path, what, max_bytes=max_bytes)
    return _parse(lambda: tomllib.loads(text, parse_float=_finite_float), str(path), "TOML", max_depth)
