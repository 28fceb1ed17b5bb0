"""DoorDetect (real photos, Open Images subset) as training samples, with weak articulation labels.

Pixels: each photo's own (u right, v down, boxes xyxy). The dataset (``../shared/data/doordetect``, see its
README) gives YOLO boxes ``<class> <cx> <cy> <w> <h>`` relative to the image size, classes 0 door, 1 handle,
2 cabinet door (drawer fronts and cabinet doors share it), 3 refrigerator door, and ``train.txt`` /
``dev.txt`` id lists. It has no masks, axes, planes or articulation state: every part becomes a training box
and the labels below are *derived* from the box and its handle (:class:`WeakLabelRule`).

The weak-label rule (its precision, checked by eye, is in ``src/arti3d/models/MODEL_CARD.md``):

1. A handle belongs to the smallest part box that contains its centre.
2. **Drawer** (translation) when the front is wider than tall (``w / h >= drawer_min_aspect``) and its
   handle is centred (``|hx - cx| <= centred_frac * w``), or, with no handle, when the front is very wide
   (``w / h >= drawer_min_aspect_no_handle``). Everything else is a hinged door (rotation).
3. **Hinge** of a door: the vertical box edge *away from* its handle, when the handle is clearly off-centre
   (``|hx - cx| >= off_centre_frac * w``); otherwise the axis is unknown (no axis loss for that box).
4. **Pull-out direction** of a drawer: the front's normal seen from the camera; for a camera at roughly the
   drawer's height its image points from the principal point (the vanishing point of the viewing axis) to
   the box centre. Unknown (no loss) when the box centre is within ``centre_dead_zone_frac`` of the image
   centre, where that direction is undefined.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from arti3d.errors import InputError
from arti3d.geometry.axis2d import encode_axis, encode_translation_axis
from arti3d.geometry.boxes import box_area, box_center
from arti3d.io.atomic import write_bytes_atomic
from arti3d.train.data import Annotation, Sample

__all__ = [
    "DOOR",
    "HANDLE",
    "CABINET_DOOR",
    "FRIDGE_DOOR",
    "PART_CLASSES",
    "WeakLabelRule",
    "YoloBox",
    "doordetect_samples",
    "export_texture_crops",
    "read_split_ids",
    "read_yolo_boxes",
    "weak_annotation",
]

_LOG = logging.getLogger(__name__)

DOOR, HANDLE, CABINET_DOOR, FRIDGE_DOOR = 0, 1, 2, 3
#: Classes that are articulating planar parts (handles are not).
PART_CLASSES = frozenset({DOOR, CABINET_DOOR, FRIDGE_DOOR})


@dataclass(frozen=True, slots=True, kw_only=True)
class YoloBox:
    """One labelled box of a photo (pixels of that photo)."""

    cls: int
    box_xyxy_px: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class WeakLabelRule:
    """Thresholds of the weak type / axis rule (fractions of the part box width unless stated)."""

    drawer_min_aspect: float = 1.1
    """A front with a centred handle is a drawer when width / height >= this."""
    drawer_min_aspect_no_handle: float = 2.0
    """A front without a handle is a drawer when width / height >= this."""
    centred_frac: float = 0.15
    """A handle is centred when its centre is within this fraction of the width from the box centre."""
    off_centre_frac: float = 0.2
    """A door's hinge is known when its handle is at least this fraction of the width off-centre."""
    centre_dead_zone_frac: float = 0.05
    """No pull-out direction when the box centre is this close (fraction of the image diagonal) to the centre."""

    def __post_init__(self) -> None:
        for name in ("drawer_min_aspect", "drawer_min_aspect_no_handle"):
            if not getattr(self, name) > 0:
                raise ValueError(f"WeakLabelRule.{name} must be positive. Got {getattr(self, name)}")
        for name in ("centred_frac", "off_centre_frac", "centre_dead_zone_frac"):
            if not 0.0 <= getattr(self, name) <= 0.5:
                raise ValueError(f"WeakLabelRule.{name} must be in [0, 0.5]. Got {getattr(self, name)}")


def read_split_ids(root: str | Path, split: str) -> list[str]:
    """Image ids listed in ``root/<split>.txt`` (one a line)."""
    path = Path(root) / f"{split}.txt"
    if not path.is_file():
        raise InputError(f"{path}: DoorDetect split list not found")
    ids = [line.strip() for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    if not ids:
        raise InputError(f"{path}: empty split list")
    return ids


def read_yolo_boxes(path: str | Path, width: int, height: int) -> list[YoloBox]:
    """The boxes of one YOLO label file, in pixels of a ``width`` x ``height`` image (clipped to it)."""
    p = Path(path)
    boxes = []
    for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        try:
            cls = int(parts[0])
            cx, cy, w, h = (float(x) for x in parts[1:5])
        except (ValueError, IndexError) as exc:
            raise InputError(f"{p}:{n}: expected '<class> <cx> <cy> <w> <h>'. Got {line!r}") from exc
        if len(parts) != 5 or cls not in (DOOR, HANDLE, CABINET_DOOR, FRIDGE_DOOR) or w <= 0 or h <= 0:
            raise InputError(f"{p}:{n}: expected class 0-3 and a positive size. Got {line!r}")
        x1, x2 = max(0.0, (cx - w / 2) * width), min(float(width), (cx + w / 2) * width)
        y1, y2 = max(0.0, (cy - h / 2) * height), min(float(height), (cy + h / 2) * height)
        if x2 - x1 >= 1.0 and y2 - y1 >= 1.0:
            boxes.append(YoloBox(cls=cls, box_xyxy_px=(x1, y1, x2, y2)))
    return boxes


def _contains(box: tuple[float, float, float, float], u: float, v: float) -> bool:
    return box[0] <= u <= box[2] and box[1] <= v <= box[3]


def _handle_of(part: YoloBox, others: list[YoloBox], handles: list[YoloBox]) -> tuple[float, float] | None:
    """Centre of the handle assigned to ``part`` (rule 1; of several, the one farthest from its centre), or None."""
    area = float(box_area(part.box_xyxy_px)[0])
    cx = float(box_center(part.box_xyxy_px)[0, 0])
    best = None
    for hnd in handles:
        u, v = (float(c) for c in box_center(hnd.box_xyxy_px)[0])
        if not _contains(part.box_xyxy_px, u, v):
            continue
        if any(o is not part and _contains(o.box_xyxy_px, u, v) and float(box_area(o.box_xyxy_px)[0]) < area
               for o in others):
            continue  # a smaller part holds this handle
        if best is None or abs(u - cx) > abs(best[0] - cx):
            best = (u, v)
    return best


def weak_annotation(part: YoloBox, handle_uv: tuple[float, float] | None, image_size: tuple[int, int],
                    rule: WeakLabelRule = WeakLabelRule()) -> Annotation:
    """The training :class:`Annotation` of one part box: type, and the hinge / pull-out direction when known."""
    x1, y1, x2, y2 = part.box_xyxy_px
    w, h = x2 - x1, y2 - y1
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    aspect = w / h
    centred = handle_uv is not None and abs(handle_uv[0] - cx) <= rule.centred_frac * w
    drawer = (centred and aspect >= rule.drawer_min_aspect) or (
        handle_uv is None and aspect >= rule.drawer_min_aspect_no_handle)
    center = np.array([cx, cy])
    if drawer:
        width, height = image_size
        pu, pv = (width - 1) / 2.0, (height - 1) / 2.0
        du, dv = cx - pu, cy - pv
        if np.hypot(du, dv) <= rule.centre_dead_zone_frac * np.hypot(width, height):
            return Annotation(box_xyxy_px=part.box_xyxy_px, label=2)
        seg = (cx, cy, cx + du, cy + dv)
        return Annotation(box_xyxy_px=part.box_xyxy_px, label=2, tran_axis=encode_translation_axis(seg, center))
    if handle_uv is None or abs(handle_uv[0] - cx) < rule.off_centre_frac * w:
        return Annotation(box_xyxy_px=part.box_xyxy_px, label=1)
    hinge_u = x2 if handle_uv[0] < cx else x1
    s, c, q = encode_axis((hinge_u, y1, hinge_u, y2), center)
    return Annotation(box_xyxy_px=part.box_xyxy_px, label=1, rot_axis=(s, c, 100.0 * q))


def _image_size(path: Path) -> tuple[int, int]:
    """(width, height) from the file header (no decode)."""
    try:
        with Image.open(path) as img:
            return int(img.width), int(img.height)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read image ({exc})") from exc


def doordetect_samples(root: str | Path, split: str = "train", rule: WeakLabelRule = WeakLabelRule(), *,
                       fg_target: float = 1.0) -> list[Sample]:
    """One :class:`Sample` per photo of ``split`` with weak labels for each door / cabinet / fridge-door box.

    ``fg_target`` is the class-target probability of every part (``Annotation.fg_target``): the photos show
    parts that are mostly closed and static, so a value below 1 keeps "being articulated" (learned from the
    synthetic clips, where static fronts are background) apart from "is a part"."""
    base = Path(root)
    samples = []
    for image_id in read_split_ids(base, split):
        image = base / "images" / f"{image_id}.jpg"
        labels = base / "labels" / f"{image_id}.txt"
        if not image.is_file() or not labels.is_file():
            raise InputError(f"{base}: image or labels of {image_id!r} missing")
        size = _image_size(image)
        boxes = read_yolo_boxes(labels, *size)
        parts = [b for b in boxes if b.cls in PART_CLASSES]
        handles = [b for b in boxes if b.cls == HANDLE]
        anns = tuple(dataclasses.replace(weak_annotation(p, _handle_of(p, parts, handles), size, rule),
                                         fg_target=fg_target) for p in parts)
        if anns:
            samples.append(Sample(image_path=image, annotations=anns))
    if not samples:
        raise InputError(f"{base}: no labelled parts in split {split!r}")
    _LOG.info("DoorDetect %s: %d photos, %d parts", split, len(samples), sum(len(s.annotations) for s in samples))
    return samples


def export_texture_crops(root: str | Path, out_dir: str | Path, split: str = "train", *, min_side_px: int = 64,
                         max_side_px: int = 512) -> list[Path]:
    """Write real-photo textures for ``arti3d synth --textures``: each photo and each part crop of ``split``.

    Crops of door / cabinet / fridge-door boxes give real panel appearance; whole photos give real rooms.
    Only the training split is meant to be used (never dev). Returns the written paths.
    """
    base, out = Path(root), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for image_id in read_split_ids(base, split):
        bgr = cv2.imread(str(base / "images" / f"{image_id}.jpg"), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f"{base / 'images' / image_id}.jpg: cannot read image")
        h, w = bgr.shape[:2]
        crops = [("room", bgr)]
        for k, box in enumerate(read_yolo_boxes(base / "labels" / f"{image_id}.txt", w, h)):
            x1, y1, x2, y2 = (round(v) for v in box.box_xyxy_px)
            if box.cls in PART_CLASSES and min(x2 - x1, y2 - y1) >= min_side_px:
                crops.append((f"part{k}", bgr[y1:y2, x1:x2]))
        for tag, img in crops:
            scale = min(1.0, max_side_px / max(img.shape[:2]))
            if scale < 1.0:
                img = cv2.resize(img, (round(img.shape[1] * scale), round(img.shape[0] * scale)),
                                 interpolation=cv2.INTER_AREA)
            path = out / f"{image_id}_{tag}.jpg"
            ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
            if not ok:
                raise InputError(f"{path}: JPEG encoding failed")
            written.append(write_bytes_atomic(path, data.tobytes()))
    return written
