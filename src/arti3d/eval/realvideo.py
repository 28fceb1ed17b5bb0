"""The realvideo dev annotations (``realvideo_dev.json``, read by :mod:`arti3d.datasets.realvideo`) as
ground truth for the evaluator.

* clip name = the stem of the video file, so result.json predictions pair by name; frame = ``index``.
* a positive frame holds one :class:`~arti3d.eval.ground_truth.GtPart` of the clip's type, its box as
  annotated and its axis encoded as the official reader encodes ``rot_axis`` / ``tran_axis``
  (:func:`~arti3d.eval.ground_truth.gt_part_from_segment`). Translation parts are ``direction_only``: the
  strict protocol's +axis levels accept a predicted translation line within ``MatchConfig.direction_max_deg``
  (20 deg) of the annotated direction instead of asking for EA-score > 0.5 (see :mod:`arti3d.eval.matching`).
* a ``positive: false`` frame is a negative frame (no parts); negatives inside an ``unannotated_motion``
  window were already left out by the reader.
* a positive frame inside an ``unannotated_motion`` window is marked ``ignore_unmatched``, so detections
  overlapping none of its annotated parts (IoU <= ``MatchConfig.iou_min``), which may be the other moving
  part, are neither true nor false positives. Detections of the other part in frames outside its windows
  are false positives as usual: there it does not move.
* ``polygon``, ``axis_visible``, ``note``, ``confidence`` and the windows are not scored.
"""

from __future__ import annotations

import os
from typing import Any

from arti3d.datasets import realvideo as _format
from arti3d.datasets.cached_set import DatasetFormatError
from arti3d.datasets.realvideo import FORMAT_VERSION, RealVideoClip, is_realvideo_doc
from arti3d.errors import InputError
from arti3d.eval.errors import EvalInputError
from arti3d.eval.ground_truth import GroundTruth, GtFrame, gt_part_from_segment

__all__ = ["FORMAT_VERSION", "RealVideoClip", "ground_truth_of_clips", "is_realvideo_doc", "parse_realvideo",
           "parse_realvideo_clips", "read_realvideo", "read_realvideo_clips"]


def parse_realvideo_clips(doc: Any, path: str | os.PathLike[str]) -> list[RealVideoClip]:
    """:func:`arti3d.datasets.realvideo.parse_realvideo_clips`, raising :class:`EvalInputError`."""
    try:
        return _format.parse_realvideo_clips(doc, path)
    except DatasetFormatError as exc:
        raise EvalInputError(str(exc)) from None


def read_realvideo_clips(path: str | os.PathLike[str]) -> list[RealVideoClip]:
    """:func:`arti3d.datasets.realvideo.read_realvideo_clips`, raising :class:`EvalInputError`."""
    try:
        return _format.read_realvideo_clips(path)
    except InputError as exc:  # a missing or malformed file, or a DatasetFormatError
        raise EvalInputError(str(exc)) from None


def _gt_frames(clip: RealVideoClip) -> list[GtFrame]:
    out = []
    for f in clip.frames:
        parts = () if not f.positive or f.box_xyxy_px is None else (
            gt_part_from_segment(clip.kind, f.box_xyxy_px, f.axis_px, direction_only=clip.kind == "translation"),)
        out.append(GtFrame(clip=clip.name, frame_index=f.index, width=clip.width, height=clip.height,
                           parts=parts, records=((0,),) if parts else ((),),
                           ignore_unmatched=f.positive and f.in_unannotated_motion))
    return out


def ground_truth_of_clips(clips: list[RealVideoClip], source: str) -> GroundTruth:
    """One :class:`GroundTruth` ("realvideo" format) holding the scored frames of ``clips``."""
    frames = {(f.clip, f.frame_index): f for c in clips for f in _gt_frames(c)}
    return GroundTruth(source=source, format="realvideo", frames=frames)


def parse_realvideo(doc: Any, path: str | os.PathLike[str]) -> GroundTruth:
    """The ground truth of a parsed realvideo document (see :func:`parse_realvideo_clips`)."""
    return ground_truth_of_clips(parse_realvideo_clips(doc, path), str(path))


def read_realvideo(path: str | os.PathLike[str]) -> GroundTruth:
    """Read a realvideo annotation file as ground truth (``arti3d eval --gt realvideo_dev.json``)."""
    return ground_truth_of_clips(read_realvideo_clips(path), str(path))
