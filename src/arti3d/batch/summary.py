"""The batch's table: ``summary.csv`` (one row per video) and ``summary.jsonl`` (the same rows, plus every
articulation of each video), rewritten atomically in input order after each video.

Columns: ``video_id``, ``status`` (``done``, ``failed``, ``skipped``: finished by an earlier run), ``type``,
``frames`` (first-last), ``range`` (first -> last value, degrees or metres) and ``axis`` (camera-frame direction
and its words) and ``confidence`` of the most confident articulation, ``articulations`` (how many),
``frames_analysed``, ``seconds``, ``outdir`` (relative to the batch folder), ``input`` and ``error`` (one line).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from arti3d.errors import InputError
from arti3d.export.descriptions import describe_axis, format_range
from arti3d.io.atomic import write_text_atomic
from arti3d.io.documents import load_json_lines
from arti3d.io.output_folder import record_outputs
from arti3d.results import Articulation, VideoResult

__all__ = ["CSV_COLUMNS", "SUMMARY_CSV", "SUMMARY_JSONL", "VideoRow", "done_row", "failed_row", "read_rows",
           "write_rows"]

SUMMARY_CSV = "summary.csv"
SUMMARY_JSONL = "summary.jsonl"
CSV_COLUMNS = ("video_id", "status", "type", "frames", "range", "axis", "confidence", "articulations",
               "frames_analysed", "seconds", "outdir", "input", "error")


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoRow:
    """One video's line of the summary (see the module docstring); ``details`` only goes to ``summary.jsonl``."""

    video_id: str
    status: Literal["done", "failed", "skipped"]
    input: str
    resolved_path: str
    outdir: str
    type: str = ""
    frames: str = ""
    range: str = ""
    axis: str = ""
    confidence: float | None = None
    articulations: int = 0
    frames_analysed: int = 0
    seconds: float | None = None
    error: str = ""
    details: tuple[dict[str, Any], ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the ``summary.jsonl`` line)."""
        out = asdict(self)
        out["details"] = list(self.details)
        return out


def _axis(art: Articulation) -> str:
    d = art.axis.direction
    numbers = ", ".join(f"{round(float(v), 2) + 0.0:+.2f}" for v in d)
    return f"({numbers}) {describe_axis(art.kind, d, art.up_direction)}"


def _detail(art: Articulation) -> dict[str, Any]:
    return {"track_id": art.track_id, "type": art.kind, "frames": [art.frames[0], art.frames[-1]],
            "range": format_range(art), "axis": _axis(art), "axis_direction": list(art.axis.direction),
            "moving_frames": None if art.moving_frames is None else list(art.moving_frames),
            "confidence": round(art.confidence, 4)}


def done_row(video_id: str, given: str, resolved: str, outdir: str, result: VideoResult, seconds: float | None,
             status: Literal["done", "skipped"] = "done") -> VideoRow:
    """The row of a finished video, its columns from the most confident articulation."""
    arts = sorted(result.articulations, key=lambda a: -a.confidence)
    best = arts[0] if arts else None
    return VideoRow(video_id=video_id, status=status, input=given, resolved_path=resolved, outdir=outdir,
                    type=best.kind if best else "none", frames=f"{best.frames[0]}-{best.frames[-1]}" if best else "",
                    range=format_range(best) if best else "", axis=_axis(best) if best else "",
                    confidence=round(best.confidence, 4) if best else None, articulations=len(arts),
                    frames_analysed=len(result.video.frame_indices),
                    seconds=None if seconds is None else round(seconds, 2),
                    details=tuple(_detail(a) for a in arts))


def failed_row(video_id: str, given: str, resolved: str, outdir: str, error: str,
               seconds: float | None = None) -> VideoRow:
    """The row of a video that failed, with its error on one line."""
    return VideoRow(video_id=video_id, status="failed", input=given, resolved_path=resolved, outdir=outdir,
                    error=" ".join(error.split())[:500], seconds=None if seconds is None else round(seconds, 2))


def write_rows(folder: Path, rows: Sequence[VideoRow]) -> list[Path]:
    """(Re)write ``summary.csv`` and ``summary.jsonl`` in ``folder`` atomically, listed in its marker."""
    record_outputs(folder, (SUMMARY_CSV, SUMMARY_JSONL))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        d = row.to_dict()
        writer.writerow({k: "" if d[k] is None else d[k] for k in CSV_COLUMNS})
    lines = "".join(json.dumps(r.to_dict(), allow_nan=False, ensure_ascii=False) + "\n" for r in rows)
    return [write_text_atomic(folder / SUMMARY_CSV, buf.getvalue()),
            write_text_atomic(folder / SUMMARY_JSONL, lines)]


def read_rows(folder: Path) -> dict[str, dict[str, Any]]:
    """video_id -> its row in an earlier ``summary.jsonl`` of ``folder`` (empty when there is none)."""
    path = folder / SUMMARY_JSONL
    if not path.is_file():
        return {}
    try:
        records = load_json_lines(path, "batch summary")
    except InputError:
        return {}  # a damaged summary is rebuilt from the results themselves
    return {str(r["video_id"]): r for r in records if isinstance(r, dict) and "video_id" in r}
