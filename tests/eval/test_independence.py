"""The evaluation code never imports the stages it measures (detector, tracker, optimiser, ...)."""

from __future__ import annotations

import ast
from pathlib import Path

import arti3d.eval

ALLOWED = ("arti3d.eval", "arti3d.results", "arti3d.datasets", "arti3d.geometry", "arti3d.conventions",
           "arti3d.errors", "arti3d.io")


def test_eval_imports_only_records_formats_geometry_errors_and_io() -> None:
    root = Path(arti3d.eval.__file__).parent
    seen = set()
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                if name == "arti3d" or name.startswith("arti3d."):
                    seen.add(name)
                    assert name.startswith(ALLOWED), f"{path.name} imports {name}"
    assert "arti3d.results" in seen and "arti3d.geometry.axis2d" in seen
