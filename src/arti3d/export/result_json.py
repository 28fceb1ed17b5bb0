"""``result.json``: the versioned result schema (``arti3d/schema/result-v1.schema.json``, version
``arti3d.results.SCHEMA_VERSION``), via ``VideoResult.save``.

Units follow ``arti3d.conventions`` (camera frame, metres, the video's pixels, degrees in ``*_deg`` keys).
"""

from __future__ import annotations

from pathlib import Path

from arti3d.export.frames import FrameProvider
from arti3d.results import VideoResult

__all__ = ["RESULT_NAME", "write_result_json"]

RESULT_NAME = "result.json"


def write_result_json(result: VideoResult, outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write ``outdir/result.json`` atomically (``frames`` is unused) and return ``[path]``."""
    del frames
    return [result.save(Path(outdir) / RESULT_NAME)]
