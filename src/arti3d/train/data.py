"""Training samples from a ``cached_set_<split>.json``: the official Internet-video format (spec 7.2) or ours.

Pixels are those of the stored image; normals are camera-frame unit vectors; depth is metres.

* Official JSON: boxes, classes, ``rot_axis`` / ``tran_axis`` segments (encoded relative to the GT box
  centre as spec 2.1); no masks, planes or depth. Several records with the same ``file_name`` (the
  official quirk, spec 7.2) are merged into one image. Its test-split ``normal`` has its own convention and
  is ignored.
* Our synthetic JSON (contract 3) adds ``normal`` (camera frame) and ``plane_offset_m`` per annotation; masks
  come from the clip's ``gt.json`` (the detection at that frame) and depth from its ``extra.npz``.
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.errors import InputError, SchemaError
from arti3d.geometry.axis2d import encode_axis, encode_translation_axis
from arti3d.geometry.boxes import box_center
from arti3d.geometry.masks import Rle

__all__ = ["Annotation", "Sample", "load_image_rgb", "load_sample_extras", "read_cached_set"]

_LOG = logging.getLogger(__name__)
_KEYFRAME = re.compile(r"^(?P<clip>.+)_(?P<offset>\d+)$")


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


def _annotation(ann: dict[str, Any], where: str) -> Annotation:
    try:
        box = tuple(float(x) for x in ann["bbox"])
        category = int(ann["category_id"])
    except (KeyError, TypeError, ValueError) as exc:
        raise SchemaError(f"{where}: bad annotation ({exc})") from exc
    if len(box) != 4 or category not in (0, 1) or int(ann.get("bbox_mode", 0)) != 0:
        raise SchemaError(f"{where}: expected bbox [x1, y1, x2, y2] (bbox_mode 0) and category_id 0/1. Got {ann}")
    center = box_center(box)[0]
    rot = tran = normal = None
    seg = ann.get("rot_axis")
    if seg is not None and not (seg[0] == seg[2] and seg[1] == seg[3]):
        s, c, q = encode_axis(seg, center)
        rot = (s, c, 100.0 * q)
    seg = ann.get("tran_axis")
    if seg is not None and not (seg[0] == seg[2] and seg[1] == seg[3]):
        tran = encode_translation_axis(seg, center)
    if ann.get("normal") is not None and "plane_offset_m" in ann:
        n = np.asarray(ann["normal"], dtype=np.float64)
        if n.shape == (3,) and np.linalg.norm(n) > 0:
            normal = tuple(float(x) for x in n / np.linalg.norm(n))
    seg_rle = ann.get("segmentation")
    mask = Rle.from_dict(seg_rle) if isinstance(seg_rle, dict) and isinstance(seg_rle.get("counts"), str) else None
    return Annotation(box_xyxy_px=box, label=category + 1, rot_axis=rot, tran_axis=tran,  # type: ignore[arg-type]
                      normal=normal, mask=mask)  # type: ignore[arg-type]


def _clip_of(image_path: Path, json_dir: Path) -> tuple[Path | None, int | None]:
    m = _KEYFRAME.match(image_path.stem)
    if m is None:
        return None, None
    clip_dir = json_dir / "clips" / m.group("clip")
    return (clip_dir, int(m.group("offset"))) if clip_dir.is_dir() else (None, int(m.group("offset")))


def read_cached_set(path: str | Path, *, image_root: str | Path | None = None, keep_negatives: bool = True,
                    max_images: int | None = None) -> list[Sample]:
    """The images of a ``cached_set_<split>.json``, one :class:`Sample` per distinct ``file_name``."""
    p = Path(path)
    try:
        summary = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InputError(f"{p}: dataset JSON not found") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON: {exc}") from exc
    records = summary.get("data") if isinstance(summary, dict) else None
    if not isinstance(records, list):
        raise SchemaError(f"{p}: expected an object with a 'data' list (official cached_set format)")
    root = Path(image_root) if image_root is not None else None
    merged: dict[Path, list[Annotation]] = {}
    for i, rec in enumerate(records):
        if "file_name" not in rec:
            raise SchemaError(f"{p}: data[{i}] has no file_name")
        image = _resolve(str(rec["file_name"]), p.parent, root)
        anns = [_annotation(a, f"{p}: data[{i}].annotations[{j}]") for j, a in enumerate(rec.get("annotations", []))]
        merged.setdefault(image, []).extend(anns)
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
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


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
