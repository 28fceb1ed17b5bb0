"""Predictions for evaluation: our ``result.json`` files, matched to the ground truth by clip name and frame.

Frame: pixels of each video (boxes xyxy); normals in the OpenCV camera frame (``arti3d.conventions``).
A prediction is matched to ground truth by clip name (the stem of ``video.source``, or the folder holding
``result.json`` when that stem is generic) and frame index (``FrameDetection.frame_index``, the official
frame offset). The evaluated frames are the ground-truth frames of predicted clips that the prediction
analysed (``video.frame_indices``); :class:`Coverage` reports what was left out. :func:`video_scored` ranks the
detections by their video-level score (``FrameDetection.video_score``) instead of the per-frame ``score``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

from arti3d.errors import SchemaError
from arti3d.eval.errors import EvalInputError
from arti3d.eval.ground_truth import GroundTruth, GtFrame, clip_name_of_result
from arti3d.geometry.axis2d import rescale_line
from arti3d.results import FrameDetection, VideoResult

__all__ = ["Coverage", "EvalFrame", "PredictionSet", "find_result_files", "load_predictions", "pair_frames",
           "rescale_detection", "video_scored"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True)
class PredictionSet:
    """Loaded predictions.

    Attributes:
        results: clip name -> result.
        paths: clip name -> the file it came from.
    """

    results: dict[str, VideoResult]
    paths: dict[str, Path]


@dataclass(frozen=True, slots=True, kw_only=True)
class EvalFrame:
    """One evaluated frame: its ground truth and the detections predicted for it."""

    gt: GtFrame
    detections: tuple[FrameDetection, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class Coverage:
    """How much of the ground truth the predictions cover.

    Attributes:
        gt_clips, gt_frames: clips / frames in the ground truth.
        clips, frames: clips / frames evaluated.
        missing_clips: ground-truth clips without a prediction (first few names kept in ``examples``).
        rescaled_clips: predicted clips whose frame size differs from the ground truth's, mapped onto it.
    """

    gt_clips: int
    gt_frames: int
    clips: int
    frames: int
    missing_clips: int
    examples: tuple[str, ...]
    rescaled_clips: int = 0

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"gt_clips": self.gt_clips, "gt_frames": self.gt_frames, "clips": self.clips, "frames": self.frames,
                "missing_clips": self.missing_clips, "missing_examples": list(self.examples),
                "rescaled_clips": self.rescaled_clips}


def find_result_files(path: str | Path) -> list[Path]:
    """``path`` itself if it is a file, else every ``result.json`` below the folder, sorted."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise EvalInputError(f"{p}: no such file or folder")
    files = sorted(f for f in p.rglob("result.json") if f.is_file())  # a folder named result.json is no result
    if not files:
        raise EvalInputError(f"{p}: no result.json found in this folder or below")
    return files


def load_predictions(path: str | Path, known_clips: Collection[str] | None = None) -> PredictionSet:
    """Load one ``result.json`` or a folder of them (searched recursively); clip names must be unique.

    ``known_clips`` (the ground truth's) only helps to name results of generically named sources
    (see :func:`~arti3d.eval.ground_truth.clip_name_of_result`)."""
    results: dict[str, VideoResult] = {}
    paths: dict[str, Path] = {}
    for f in find_result_files(path):
        try:
            result = VideoResult.load(f)
        except SchemaError as exc:
            raise EvalInputError(str(exc)) from exc
        clip = clip_name_of_result(result, f, known_clips)
        if clip in results:
            raise EvalInputError(f"{f}: clip {clip!r} was already predicted by {paths[clip]}")
        _check_frame_indices(result, f)
        results[clip] = result
        paths[clip] = f
    return PredictionSet(results=results, paths=paths)


def video_scored(predictions: PredictionSet) -> PredictionSet:
    """The predictions with each detection's ``score`` replaced by its ``video_score``, for ``--score video``.

    Raises:
        EvalInputError: a detection has no video score (a result.json of schema 1.0, or of a run that computed
            none), naming the file and the detection.
    """
    results = {}
    for clip, result in predictions.results.items():
        frames = []
        for i, dets in enumerate(result.detections):
            for j, det in enumerate(dets):
                if det.video_score is None:
                    raise EvalInputError(f"{predictions.paths[clip]}: detections[{i}][{j}] has no video_score "
                                         f"(schema {result.schema_version} reads null: a file of schema 1.0 or a "
                                         "run without video scores); score it with --score raw")
            frames.append(tuple(dataclasses.replace(d, score=float(d.video_score or 0.0)) for d in dets))
        results[clip] = dataclasses.replace(result, detections=tuple(frames))
    return PredictionSet(results=results, paths=dict(predictions.paths))


def _check_frame_indices(result: VideoResult, path: Path) -> None:
    for i, (frame_index, dets) in enumerate(zip(result.video.frame_indices, result.detections, strict=True)):
        for j, det in enumerate(dets):
            if det.frame_index != frame_index:
                raise EvalInputError(f"{path}: detections[{i}][{j}].frame_index is {det.frame_index} but "
                                     f"video.frame_indices[{i}] is {frame_index}")


def _check_against_gt(clip: str, result: VideoResult, path: Path, gt: GroundTruth,
                      gt_frames: tuple[int, ...]) -> None:
    analysed = set(result.video.frame_indices)
    if gt.lists_every_frame:
        extra = sorted(analysed - set(gt_frames))
        if extra:
            raise EvalInputError(f"{path}: frame {extra[0]} of clip {clip!r} is not in the ground truth "
                                 f"{gt.source} (it has frames {gt_frames[0]}..{gt_frames[-1]})")
    elif not analysed & set(gt_frames):
        raise EvalInputError(f"{path}: the analysed frames of clip {clip!r} include none of its ground-truth "
                             f"keyframes {list(gt_frames)}")


def _rescaled_axis(params: tuple[float, ...], center: tuple[float, float], sx: float,
                   sy: float) -> tuple[float, float, float]:
    """(sin t, cos t, offset_px) of an axis line after scaling the image by (sx, sy); (0, 0) axes are kept."""
    s, c = params[0], params[1]
    p = params[2] if len(params) == 3 else 0.0
    if s == 0.0 and c == 0.0:
        return (s, c, p)
    return rescale_line(s, c, p, 1.0 / sx, 1.0 / sy)


def rescale_detection(det: FrameDetection, sx: float, sy: float) -> FrameDetection:
    """``det`` in an image scaled by (sx, sy) (the authors' 640x480 squash, for example): box and 2D axes
    mapped, each axis kept as the same line; normals, offsets and masks are left as they are."""
    x1, y1, x2, y2 = det.box_xyxy_px
    cx, cy = (float(v) for v in det.center_px)
    rot = None if det.rotation_axis is None else _rescaled_axis(det.rotation_axis, (cx, cy), sx, sy)
    tra = None if det.translation_axis is None else _rescaled_axis(det.translation_axis, (cx, cy), sx, sy)[:2]
    return dataclasses.replace(det, box_xyxy_px=(x1 * sx, y1 * sy, x2 * sx, y2 * sy), rotation_axis=rot,
                               translation_axis=tra, mask=None)


def _scale_to_gt(clip: str, result: VideoResult, gt: GroundTruth, first_frame: int) -> tuple[float, float] | None:
    first = gt.frames[(clip, first_frame)]
    if (result.video.width, result.video.height) == (first.width, first.height):
        return None
    log.info("clip %r: predictions at %dx%d are mapped onto the ground truth's %dx%d pixels", clip,
             result.video.width, result.video.height, first.width, first.height)
    return (first.width / result.video.width, first.height / result.video.height)


def pair_frames(predictions: PredictionSet, gt: GroundTruth) -> tuple[list[EvalFrame], Coverage]:
    """The evaluated frames, in ground-truth order, and the coverage.

    Predictions made at another frame size than the ground truth's (e.g. 1280x720 against the authors'
    640x480) are mapped onto the ground truth's pixels with :func:`rescale_detection`.

    Raises:
        EvalInputError: a prediction names a clip the ground truth does not have, a frame outside a
            fully listed ground-truth clip, or none of a keyframe-only clip's keyframes.
    """
    gt_clips = gt.clips()
    for clip, result in predictions.results.items():
        if clip not in gt_clips:
            known = ", ".join(sorted(gt_clips)[:3]) + (", ..." if len(gt_clips) > 3 else "")
            raise EvalInputError(f"{predictions.paths[clip]}: clip {clip!r} is not in the ground truth {gt.source} "
                                 f"({len(gt_clips)} clips: {known})")
        _check_against_gt(clip, result, predictions.paths[clip], gt, gt_clips[clip])
    by_frame: dict[tuple[str, int], tuple[FrameDetection, ...]] = {}
    rescaled = 0
    for clip, result in predictions.results.items():
        scale = _scale_to_gt(clip, result, gt, gt_clips[clip][0])
        rescaled += scale is not None
        for frame_index, dets in zip(result.video.frame_indices, result.detections, strict=True):
            by_frame[(clip, frame_index)] = dets if scale is None else tuple(
                rescale_detection(d, *scale) for d in dets)
    frames = [EvalFrame(gt=g, detections=by_frame[key]) for key, g in gt.frames.items() if key in by_frame]
    missing = sorted(set(gt_clips) - set(predictions.results))
    coverage = Coverage(gt_clips=len(gt_clips), gt_frames=len(gt.frames),
                        clips=len(gt_clips) - len(missing), frames=len(frames),
                        missing_clips=len(missing), examples=tuple(missing[:5]), rescaled_clips=rescaled)
    if missing:
        log.warning("%d of %d ground-truth clips have no prediction (e.g. %s)", len(missing), len(gt_clips),
                    ", ".join(missing[:3]))
    if len(frames) < sum(len(gt_clips[c]) for c in predictions.results):
        log.warning("some ground-truth frames of predicted clips were not analysed; they are not evaluated")
    return frames, coverage
