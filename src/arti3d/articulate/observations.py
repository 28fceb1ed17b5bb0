"""A track's observed frames, cropped, with their times. Frame: pixels; time: seconds or frame indices.

Positions are indices into the detection lists, one list per analysed frame (not frame indices). Frames inside a
track's span that have no detection of the track are gap frames; their frame index is read from the
other detections of that frame, or interpolated linearly between the neighbouring known indices
(exact for a constant decoding stride).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pycocotools import mask as coco_mask

from arti3d.articulate.config import ArticulationConfig
from arti3d.articulate.raster import CropBox, SpanIouEvaluator
from arti3d.errors import InputError
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import Rle
from arti3d.results import FrameDetection, Track

__all__ = ["TrackObservations", "observe_track", "position_frame_indices", "with_span"]


@dataclass(frozen=True, slots=True, eq=False)
class TrackObservations:
    """Everything the fit needs about one track.

    Attributes:
        track: the track.
        positions: (T,) positions of the frames whose detection has a mask (the observed frames).
        detections: the T observed detections.
        masks: (T, h, w) bool masks inside ``crop``.
        occluders: (T, h, w) bool pixels to ignore, or None.
        crop: the working crop.
        times: (T,) observed frames' times.
        span_positions: (S,) every position from the track's first to its last frame.
        span_frames: (S,) their frame indices.
        span_times: (S,) their times.
        time_unit: "s" (timestamps given) or "frame" (frame indices used as time).
        evaluator: the reprojection IoU of the observed masks.
    """

    track: Track
    positions: NDArray[np.int64]
    detections: tuple[FrameDetection, ...]
    masks: NDArray[np.bool_]
    occluders: NDArray[np.bool_] | None
    crop: CropBox
    times: NDArray[np.float64]
    span_positions: NDArray[np.int64]
    span_frames: NDArray[np.int64]
    span_times: NDArray[np.float64]
    time_unit: Literal["s", "frame"]
    evaluator: SpanIouEvaluator

    @property
    def duration(self) -> float:
        """Time from the span's first to its last frame (``time_unit``)."""
        return float(self.span_times[-1] - self.span_times[0])


def position_frame_indices(known: Sequence[int | None]) -> NDArray[np.int64]:
    """Frame index per position: the known ones, the others interpolated (or extrapolated by stride 1)."""
    pos = np.array([i for i, f in enumerate(known) if f is not None], dtype=np.float64)
    val = np.array([f for f in known if f is not None], dtype=np.float64)
    all_pos = np.arange(len(known), dtype=np.float64)
    if pos.size == 0:
        return all_pos.astype(np.int64)
    out = np.interp(all_pos, pos, val)
    out = np.where(all_pos < pos[0], val[0] - (pos[0] - all_pos), out)
    out = np.where(all_pos > pos[-1], val[-1] + (all_pos - pos[-1]), out)
    return np.rint(out).astype(np.int64)


def with_span(obs: TrackObservations, first: int, last: int, span_frame_indices: NDArray[np.int64],
              timestamps_s: Sequence[float] | None) -> TrackObservations:
    """``obs`` over the span of positions ``first`` to ``last`` (clipped to the analysed frames; it must hold the
    observed ones): the same observed frames, more (or fewer) gap frames before and after them."""
    first, last = max(0, int(first)), min(int(span_frame_indices.size) - 1, int(last))
    if first > int(obs.positions[0]) or last < int(obs.positions[-1]):
        raise ValueError(f"with_span: positions {first}-{last} do not hold the observed "
                         f"{int(obs.positions[0])}-{int(obs.positions[-1])}")
    span = np.arange(first, last + 1, dtype=np.int64)
    times = (np.asarray(timestamps_s, dtype=np.float64) if timestamps_s is not None
             else span_frame_indices.astype(np.float64))
    return dataclasses.replace(obs, span_positions=span, span_frames=span_frame_indices[span], span_times=times[span])


def _decode_crop(rle: Rle, rows: slice, cols: slice) -> NDArray[np.bool_]:
    """The crop of a decoded RLE (converted to bool after cropping: cheaper than the full frame)."""
    full = coco_mask.decode({"size": [rle.height, rle.width], "counts": rle.counts.encode("ascii")})
    return full[rows, cols].astype(bool)


def _crop_box(dets: Sequence[FrameDetection], camera: Camera, config: ArticulationConfig) -> CropBox:
    boxes = np.array([d.box_xyxy_px for d in dets], dtype=np.float64)
    x1, y1 = boxes[:, 0].min(), boxes[:, 1].min()
    x2, y2 = boxes[:, 2].max(), boxes[:, 3].max()
    mx = config.crop_margin_frac * (x2 - x1) + config.crop_margin_px
    my = config.crop_margin_frac * (y2 - y1) + config.crop_margin_px
    c0 = int(np.clip(np.floor(x1 - mx), 0, camera.width - 1))
    c1 = int(np.clip(np.ceil(x2 + mx), c0 + 1, camera.width))
    r0 = int(np.clip(np.floor(y1 - my), 0, camera.height - 1))
    r1 = int(np.clip(np.ceil(y2 + my), r0 + 1, camera.height))
    return CropBox(row0=r0, col0=c0, height=r1 - r0, width=c1 - c0,
                   image_height=camera.height, image_width=camera.width)


def observe_track(track: Track, detections: Sequence[Sequence[FrameDetection]], frame_positions: dict[int, int],
                  span_frame_indices: NDArray[np.int64], camera: Camera, config: ArticulationConfig,
                  occluders: Sequence[NDArray[np.bool_] | None] | None,
                  timestamps_s: Sequence[float] | None) -> TrackObservations | None:
    """Decode and crop the masks of a track's observed frames; None when fewer than 2 frames have a mask."""
    picked: list[tuple[int, FrameDetection]] = []
    for frame, j in zip(track.frames, track.detection_indices, strict=True):
        pos = frame_positions[frame]
        det = detections[pos][j]
        if det.mask is not None:
            if (det.mask.height, det.mask.width) != (camera.height, camera.width):
                raise InputError(f"detections[{pos}][{j}].mask: size {det.mask.height}x{det.mask.width} "
                                 f"does not match the camera's {camera.height}x{camera.width}")
            picked.append((pos, det))
    if len(picked) < 2:
        return None
    crop = _crop_box([d for _, d in picked], camera, config)
    rs = slice(crop.row0, crop.row0 + crop.height)
    cs = slice(crop.col0, crop.col0 + crop.width)
    masks = np.stack([_decode_crop(d.mask, rs, cs) for _, d in picked])  # type: ignore[arg-type]
    occ = None
    if occluders is not None and any(occluders[p] is not None for p, _ in picked):
        occ = np.zeros_like(masks)
        for k, (p, _) in enumerate(picked):
            if occluders[p] is not None:
                occ[k] = np.asarray(occluders[p], dtype=bool)[rs, cs]
    positions = np.array([p for p, _ in picked], dtype=np.int64)
    first, last = frame_positions[track.frames[0]], frame_positions[track.frames[-1]]
    span_positions = np.arange(first, last + 1, dtype=np.int64)
    if timestamps_s is not None:
        all_times = np.asarray(timestamps_s, dtype=np.float64)
        unit: Literal["s", "frame"] = "s"
    else:
        all_times = span_frame_indices.astype(np.float64)
        unit = "frame"
    return TrackObservations(
        track=track, positions=positions, detections=tuple(d for _, d in picked), masks=masks, occluders=occ,
        crop=crop, times=all_times[positions], span_positions=span_positions,
        span_frames=span_frame_indices[span_positions], span_times=all_times[span_positions], time_unit=unit,
        evaluator=SpanIouEvaluator(masks, crop, occ))
