"""The mining manifest: ``OUTDIR/manifest.jsonl``, one JSON object a line, every decision with its reason.

Record types (key ``type``), all carrying ``video_id`` and ``attempt`` (one id per processing of a video):

* ``shot``: a shot found (frames, times, why it ended) with ``decision`` (``kept``/``dropped``) and ``reason``.
* ``clip``: a planned clip with ``decision`` (``written``/``dropped``), ``reason`` and, when written, its files.
* ``video``: the last record of an attempt: ``status`` ``done`` (with counts and the source's info) or
  ``failed`` (with ``error``). A video is complete when it has a ``done`` record; rerunning skips it. Records
  of attempts without a ``done`` record (a crash, a failure) are ignored by the readers.

Only the coordinating process appends (whole attempts at once, flushed and fsynced), so lines never interleave.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from arti3d.errors import InputError
from arti3d.io.documents import read_text_document

__all__ = ["MANIFEST_NAME", "Manifest"]

MANIFEST_NAME = "manifest.jsonl"


class Manifest:
    """Reader/appender of one manifest file."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    @classmethod
    def in_folder(cls, outdir: str | os.PathLike[str]) -> Manifest:
        """The manifest of a mining output folder."""
        return cls(Path(outdir) / MANIFEST_NAME)

    def append(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Append records (strict JSON, one per line) and make them durable."""
        lines = "".join(json.dumps(dict(r), allow_nan=False, ensure_ascii=False) + "\n" for r in records)
        if not lines:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(lines)
            f.flush()
            os.fsync(f.fileno())

    def records(self) -> list[dict[str, Any]]:
        """Every parseable record in file order; a torn last line (crash while writing) is skipped.

        Raises:
            InputError: a line other than the last is not JSON.
        """
        if not self.path.exists():
            return []
        lines = read_text_document(self.path, "mining manifest").splitlines()
        out = []
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except (json.JSONDecodeError, RecursionError, ValueError) as exc:
                if number == len(lines):
                    break
                reason = exc.msg if isinstance(exc, json.JSONDecodeError) else type(exc).__name__
                raise InputError(f"{self.path}: line {number} is not JSON ({reason})") from None
            if isinstance(record, dict):
                out.append(record)
        return out

    def completed(self) -> dict[str, dict[str, Any]]:
        """video_id -> its latest ``done`` video record."""
        done: dict[str, dict[str, Any]] = {}
        for r in self.records():
            if r.get("type") == "video" and r.get("status") == "done":
                done[str(r["video_id"])] = r
        return done

    def failed(self) -> dict[str, dict[str, Any]]:
        """video_id -> its latest ``failed`` record, for videos that never completed."""
        done = self.completed()
        failed: dict[str, dict[str, Any]] = {}
        for r in self.records():
            if r.get("type") == "video" and r.get("status") == "failed" and str(r["video_id"]) not in done:
                failed[str(r["video_id"])] = r
        return failed

    def current(self, record_type: str) -> list[dict[str, Any]]:
        """Records of ``record_type`` that belong to the completed attempt of their video, in file order."""
        attempts = {vid: r.get("attempt") for vid, r in self.completed().items()}
        return [r for r in self.records()
                if r.get("type") == record_type and attempts.get(str(r.get("video_id"))) == r.get("attempt")]

    def written_clips(self) -> dict[str, dict[str, Any]]:
        """clip_id -> its ``written`` clip record (completed attempts only)."""
        return {str(r["clip_id"]): r for r in self.current("clip") if r.get("decision") == "written"}
