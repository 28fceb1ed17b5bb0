"""Training samples from a ``cached_set_<split>.json``: the official Internet-video format (spec 7.2) or ours.

Pixels are those of the stored image; normals are camera-frame unit vectors; depth is metres.

Both are read by :mod:`arti3d.datasets.cached_set`; this module only adapts its records.

* Official JSON: boxes, classes, ``rot_axis`` / ``tran_axis`` segments (encoded relative to the GT box
  centre as spec 2.1); no masks, planes or depth. Several records with the same ``file_name`` (the
  official quirk, spec 7.2) are merged into one image. Its test-split ``normal`` has its own convention and
  is ignored.
* Our synthetic JSON (``arti3d synth``: ``DIR/cached_set_<split>.json`` beside ``DIR/clips/<id>/``) adds
  ``normal`` (camera frame) and ``plane_offset_m`` per annotation; masks come from the clip's ``gt.json``
  (the detection at that frame) and depth from its ``extra.npz``.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.datasets import cached_set as datasets
from arti3d.datasets.cached_set import CATEGORY_IDS, CachedSetAnnotation, parse_keyframe_name
from arti3d.errors import InputError
from arti3d.geometry.axis2d import encode_axis, encode_translation_axis
from arti3d.geometry.boxes import box_center
from arti3d.geometry.masks import Rle

__all__ = ["Annotation", "Sample", "load_image_rgb", "load_sample_extras", "read_cached_set"]

_LOG = logging.getLogger(__name__)
#: Detector class label of each motion type (0 is the background): ``category_id`` + 1.
LABELS = {kind: category + 1 for kind, category in CATEGORY_IDS.items()}


@dataclass(frozen=True, slots=True, kw_only=True)
class Annotation:
    """One labelled part in one image (image pixels)."""

    box_xyxy_px: tuple[float, float, float, float]
    label: int
    """1 rotation, 2 translation."""
    rot_axis: tuple[float, float, float] | None = None
    """(sin t, cos t, offset_px) relative to the box centre."""
    tran_axis: tuple[float, float] | None = None
    """(sin t, cos t) of the translation line's normal."""
    normal: tuple[float, float, float] | None = None
    """Unit plane normal, camera frame."""
    mask: Rle | None = None
    """Visible mask (the annotation's COCO-RLE ``segmentation``), if given."""
    fg_target: float = 1.0
    """Target probability of the part's class for the box classifier; the rest goes to background. 1 for a
    part known to be articulating; lower for a part that may be closed and static (real DoorDetect photos)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Sample:
    """One training image."""

    image_path: Path
    annotations: tuple[Annotation, ...]
    clip_dir: Path | None = None
    """Synthetic clip folder (holds gt.json and extra.npz), if any."""
    frame_index: int | None = None
    """Frame index inside the clip, if known."""


def _resolve(file_name: str, json_dir: Path, image_root: Path | None) -> Path:
    p = Path(file_name)
    if not p.is_absolute():
        return json_dir / p
    if not p.exists() and image_root is not None:
        return image_root / p.name
    return p


def _annotation(ann: CachedSetAnnotation) -> Annotation:
    box = cast(tuple[float, float, float, float], tuple(float(x) for x in ann.box_xyxy_px))
    center = box_center(box)[0]
    rot = tran = normal = None
    seg = ann.rot_axis_px
    if seg is not None and not (seg[0] == seg[2] and seg[1] == seg[3]):
        s, c, q = encode_axis(seg, center)
        rot = (s, c, 100.0 * q)
    seg = ann.tran_axis_px
    if seg is not None and not (seg[0] == seg[2] and seg[1] == seg[3]):
        tran = encode_translation_axis(seg, center)
    if ann.normal is not None and ann.plane_offset_m is not None:  # ours: camera frame; the authors' are ignored
        n = np.asarray(ann.normal, dtype=np.float64)
        if np.linalg.norm(n) > 0:
            normal = cast(tuple[float, float, float], tuple(float(x) for x in n / np.linalg.norm(n)))
    return Annotation(box_xyxy_px=box, label=LABELS[ann.kind], rot_axis=rot, tran_axis=tran, normal=normal,
                      mask=ann.segmentation)


def _clip_of(image_path: Path, json_dir: Path) -> tuple[Path | None, int | None]:
    key = parse_keyframe_name(image_path.name)
    if key is None:
        return None, None
    clip_dir = json_dir / "clips" / key[0]
    return (clip_dir, key[1]) if clip_dir.is_dir() else (None, key[1])


def read_cached_set(path: str | Path, *, image_root: str | Path | None = None, keep_negatives: bool = True,
                    max_images: int | None = None) -> list[Sample]:
    """The images of a ``cached_set_<split>.json`` (:mod:`arti3d.datasets.cached_set`), one :class:`Sample`
    per distinct ``file_name``, in the order of their first record."""
    cached = datasets.read_cached_set(path)
    p = cached.path
    root = Path(image_root) if image_root is not None else None
    merged: dict[Path, list[Annotation]] = {}
    for rec in cached.records:
        image = _resolve(rec.file_name, p.parent, root)
        merged.setdefault(image, []).extend(_annotation(a) for a in rec.annotations)
    samples = []
    for image, anns in merged.items():
        if not anns and not keep_negatives:
            continue
        clip_dir, offset = _clip_of(image, p.parent)
        samples.append(Sample(image_path=image, annotations=tuple(anns), clip_dir=clip_dir, frame_index=offset))
        if max_images is not None and len(samples) >= max_images:
            break
    if not samples:
        raise InputError(f"{p}: no usable images")
    return samples


def load_image_rgb(path: Path) -> NDArray[np.uint8]:
    """RGB uint8 (H, W, 3); InputError naming the file if it cannot be read (never a silent black image)."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"{path}: cannot read image")
    return cast("NDArray[np.uint8]", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


@lru_cache(maxsize=64)
def _clip_gt(clip_dir: Path) -> dict[int, list[dict[str, Any]]]:
    data = json.loads((clip_dir / "gt.json").read_text(encoding="utf-8"))
    by_frame: dict[int, list[dict[str, Any]]] = {}
    for per_frame in data.get("detections", []):
        for det in per_frame:
            by_frame.setdefault(int(det["frame_index"]), []).append(det)
    return by_frame


def _clip_depth(clip_dir: Path, frame_index: int) -> NDArray[np.float32] | None:
    path = clip_dir / "extra.npz"
    if not path.is_file():
        return None
    with np.load(path) as npz:
        for key in (f"depth_{frame_index:06d}", f"depth_{frame_index}"):
            if key in npz.files:
                return np.asarray(npz[key], dtype=np.float32)
        key = "depth_m" if "depth_m" in npz.files else "depth"
        if key in npz.files:
            frames = npz["depth_frames"] if "depth_frames" in npz.files else None
            depth = npz[key]
            if frames is not None:
                hits = np.flatnonzero(np.asarray(frames) == frame_index)
                return np.asarray(depth[hits[0]], dtype=np.float32) if hits.size else None
            if depth.ndim == 3 and frame_index < depth.shape[0]:
                return np.asarray(depth[frame_index], dtype=np.float32)
    return None


def load_sample_extras(sample: Sample, height: int, width: int) -> tuple[list[NDArray[np.bool_] | None],
                                                                         NDArray[np.float32] | None]:
    """Per-annotation visible masks (None if unknown) and the depth map (None if unknown) of a sample.

    Masks come from the annotation's ``segmentation`` RLE, else from the clip's ``gt.json`` detection at that
    frame with the best box IoU (>= 0.5).
    """
    masks: list[NDArray[np.bool_] | None] = [None] * len(sample.annotations)
    for k, ann in enumerate(sample.annotations):
        if ann.mask is not None and (ann.mask.height, ann.mask.width) == (height, width):
            masks[k] = ann.mask.decode()
    if sample.clip_dir is None or sample.frame_index is None:
        return masks, None
    dets = _clip_gt(sample.clip_dir).get(sample.frame_index, []) if any(m is None for m in masks) else []
    for k, ann in enumerate(sample.annotations):
        if masks[k] is not None:
            continue
        best, best_iou = None, 0.5
        for det in dets:
            iou = _iou(ann.box_xyxy_px, det["box_xyxy_px"])
            if iou > best_iou and det.get("mask_rle") is not None:
                best, best_iou = det, iou
        if best is not None:
            m = Rle.from_dict(best["mask_rle"]).decode()
            if m.shape == (height, width):
                masks[k] = m
    depth = _clip_depth(sample.clip_dir, sample.frame_index)
    if depth is not None and depth.shape != (height, width):
        _LOG.warning("%s: depth %s does not match the image %s; ignored", sample.clip_dir, depth.shape,
                     (height, width))
        depth = None
    return masks, depth


def _iou(a: Any, b: Any) -> float:
    ax1, ay1, ax2, ay2 = (float(x) for x in a)
    bx1, by1, bx2, by2 = (float(x) for x in b)
    iw = max(0.0, min(ax2, bx2) - max(ax1, bx1))
    ih = max(0.0, min(ay2, by2) - max(ay1, by1))
    inter = iw * ih
    union = (ax2 - ax1) * (ay2 - ay1) + (bx2 - bx1) * (by2 - by1) - inter
    return inter / union if union > 0 else 0.0
