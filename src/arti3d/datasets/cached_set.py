"""The official dataset format ``cached_set_<split>.json``: frozen records, one reader and one writer.

Frame: pixels of each key frame (u right, v down; boxes xyxy, ``arti3d.conventions``). The annotated
``normal`` is stored as the file gives it: our files (annotations with ``plane_offset_m``) hold unit
normals in the camera frame; the authors' test split holds normals in its own frame, which
:func:`arti3d.conventions.official_annotation_normal_to_camera` converts.

The layout is the authors' (``docs/official-format.md``): ``info`` (``description``, ``git_hexsha``,
``date_created`` as ``dd/mm/YYYY HH:MM:SS``), ``categories`` (:data:`CATEGORIES`) and ``data``, one record
per key frame: ``file_name``, ``image_id`` (sequential, positives first), ``height``, ``width`` and
``annotations`` (``[]`` for a negative key frame). An annotation has ``bbox`` [x1, y1, x2, y2] pixels,
``bbox_mode`` (0 XYXY_ABS; 1 XYWH_ABS is read and converted), ``category_id`` (:data:`CATEGORY_IDS`),
``rot_axis`` / ``tran_axis`` (two points [x1, y1, x2, y2] on the axis, or null), and, in our files,
``normal``, ``plane_offset_m`` (metres) and ``segmentation`` (COCO RLE of the visible mask). The packaged
JSON Schema ``arti3d/schema/cached-set-v1.schema.json`` describes it (:func:`cached_set_schema`).

Key frames are the clip frames :func:`keyframe_offsets` (5, 15, ..., 85 of a 90-frame clip) and are
named ``<clip name>_<frame offset>.<ext>`` (:func:`keyframe_file_name`, :func:`parse_keyframe_name`).
The authors' generator stored several boxes of one key frame as several records with the same
``file_name``; the reader keeps records as they are, and each consumer merges them as it needs.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import cache
from importlib import metadata, resources
from pathlib import Path
from typing import Any, cast

from arti3d.errors import InputError, SchemaError
from arti3d.geometry.masks import Rle
from arti3d.io.atomic import write_json_atomic
from arti3d.io.documents import load_json_document
from arti3d.results import MotionType

__all__ = ["CATEGORIES", "CATEGORY_IDS", "CATEGORY_KINDS", "DATE_FORMAT", "SPLITS", "CachedSet",
           "CachedSetAnnotation", "CachedSetRecord", "DatasetFormatError", "cached_set_schema", "date_created",
           "keyframe_file_name", "keyframe_offsets", "parse_cached_set", "parse_keyframe_name", "read_cached_set",
           "write_cached_set"]

#: The splits of a dataset, one ``cached_set_<split>.json`` each.
SPLITS: tuple[str, ...] = ("train", "val", "test")
#: ``category_id`` of each motion type.
CATEGORY_IDS: dict[MotionType, int] = {"rotation": 0, "translation": 1}
#: Motion type of each ``category_id``.
CATEGORY_KINDS: dict[int, MotionType] = {v: k for k, v in CATEGORY_IDS.items()}
#: The ``categories`` list of every file.
CATEGORIES: tuple[dict[str, Any], ...] = ({"id": 0, "name": "arti_rot"}, {"id": 1, "name": "arti_tran"})
#: Format of ``info.date_created``.
DATE_FORMAT = "%d/%m/%Y %H:%M:%S"
#: Size of a record that gives none (the authors' frames are all 640x480).
DEFAULT_SIZE_PX = (640, 480)

_KEYFRAME = re.compile(r"^(?P<clip>.+)_(?P<offset>\d+)$")
Box = tuple[float, float, float, float]
Segment = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


class DatasetFormatError(SchemaError, InputError):
    """A dataset file does not follow its format (the message names the file, the record and the field)."""


def keyframe_offsets(num_frames: int = 90, step: int = 10, first: int | None = None) -> tuple[int, ...]:
    """Key frames of a clip of ``num_frames``: every ``step``-th frame from ``first`` (default ``step // 2``).

    >>> keyframe_offsets()
    (5, 15, 25, 35, 45, 55, 65, 75, 85)
    """
    return tuple(range(step // 2 if first is None else first, num_frames, step))


def keyframe_file_name(clip: str, offset: int, ext: str = "jpg") -> str:
    """``<clip>_<offset>.<ext>``, the key-frame naming of the format."""
    return f"{clip}_{offset}.{ext}"


def parse_keyframe_name(file_name: str) -> tuple[str, int] | None:
    """(clip name, frame offset) of a key-frame path, or None when its stem is not ``<clip>_<offset>``.

    >>> parse_keyframe_name("keyframes/abcdefghijk_3_120_15.jpg")
    ('abcdefghijk_3_120', 15)
    """
    m = _KEYFRAME.match(Path(file_name).stem)
    return None if m is None else (m.group("clip"), int(m.group("offset")))


@dataclass(frozen=True, slots=True, kw_only=True)
class CachedSetAnnotation:
    """One annotated part of a key frame, as stored (numbers keep their JSON type).

    Attributes:
        kind: the motion type (``category_id``).
        box_xyxy_px: (x1, y1, x2, y2) in the key frame's pixels (XYWH boxes converted on reading).
        rot_axis_px: two points (x1, y1, x2, y2) on the rotation axis, or None.
        tran_axis_px: two points (x1, y1, x2, y2) along the translation axis, or None.
        normal: the plane normal as stored (see the module docstring for its frame), or None.
        plane_offset_m: plane offset in metres (our files), or None.
        segmentation: COCO RLE of the visible mask (our files), or None.
    """

    kind: MotionType
    box_xyxy_px: Box
    rot_axis_px: Segment | None = None
    tran_axis_px: Segment | None = None
    normal: Vec3 | None = None
    plane_offset_m: float | None = None
    segmentation: Rle | None = None

    @property
    def axis_px(self) -> Segment | None:
        """The axis of the part's own kind when its two points differ (the official readers' test), else None."""
        seg = self.rot_axis_px if self.kind == "rotation" else self.tran_axis_px
        return None if seg is None or (seg[0] == seg[2] and seg[1] == seg[3]) else seg

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``bbox_mode`` 0; ``normal``, ``plane_offset_m``, ``segmentation`` only when set)."""
        out: dict[str, Any] = {"bbox": list(self.box_xyxy_px), "bbox_mode": 0, "category_id": CATEGORY_IDS[self.kind],
                               "rot_axis": _list(self.rot_axis_px), "tran_axis": _list(self.tran_axis_px)}
        if self.normal is not None:
            out["normal"] = list(self.normal)
        if self.plane_offset_m is not None:
            out["plane_offset_m"] = self.plane_offset_m
        if self.segmentation is not None:
            out["segmentation"] = self.segmentation.to_dict()
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class CachedSetRecord:
    """One record: a key frame and its annotations (none for a negative key frame).

    Attributes:
        file_name: the key frame's path as stored (relative paths are relative to the JSON's folder).
        width, height: key-frame size in pixels.
        annotations: its annotated parts.
        image_id: the stored id (-1 before writing; the writer numbers records).
    """

    file_name: str
    width: int
    height: int
    annotations: tuple[CachedSetAnnotation, ...] = ()
    image_id: int = -1

    @property
    def keyframe(self) -> tuple[str, int] | None:
        """(clip name, frame offset) from ``file_name`` (:func:`parse_keyframe_name`)."""
        return parse_keyframe_name(self.file_name)

    def to_dict(self, image_id: int) -> dict[str, Any]:
        """The JSON form with ``image_id``."""
        return {"file_name": self.file_name, "image_id": image_id, "height": self.height, "width": self.width,
                "annotations": [a.to_dict() for a in self.annotations]}


@dataclass(frozen=True, slots=True, kw_only=True)
class CachedSet:
    """A parsed ``cached_set_<split>.json``.

    Attributes:
        path: the file it was read from.
        info: the ``info`` object as stored.
        records: the records in file order.
    """

    path: Path
    info: dict[str, Any]
    records: tuple[CachedSetRecord, ...]

    @property
    def camera_normals(self) -> bool:
        """True when the normals are ours (camera frame): some annotation carries ``plane_offset_m``."""
        return any(a.plane_offset_m is not None for r in self.records for a in r.annotations)


def _list(values: Sequence[float] | None) -> list[float] | None:
    return None if values is None else list(values)


def _numbers(value: Any, n: int, where: str) -> tuple[Any, ...]:
    ok = isinstance(value, list | tuple) and len(value) == n and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise DatasetFormatError(f"{where}: expected a list of {n} finite numbers. Got {value!r}")
    return tuple(value)


def _box(ann: dict[str, Any], where: str) -> Box:
    x1, y1, a, b = cast(Box, _numbers(ann.get("bbox"), 4, f"{where}.bbox"))
    mode = ann.get("bbox_mode", 0)
    if isinstance(mode, bool) or mode not in (0, 1):
        raise DatasetFormatError(f"{where}.bbox_mode: only 0 (XYXY_ABS) and 1 (XYWH_ABS) are supported. Got {mode!r}")
    if mode == 1:  # XYWH_ABS
        a, b = x1 + a, y1 + b
    if not (x1 <= a and y1 <= b):
        raise DatasetFormatError(f"{where}.bbox: expected x1 <= x2 and y1 <= y2. Got {ann.get('bbox')!r}")
    return (x1, y1, a, b)


def _annotation(ann: Any, where: str) -> CachedSetAnnotation:
    if not isinstance(ann, dict):
        raise DatasetFormatError(f"{where}: expected an annotation object. Got {type(ann).__name__}")
    category = ann.get("category_id")
    kind = CATEGORY_KINDS.get(category) if isinstance(category, int) and not isinstance(category, bool) else None
    if kind is None:
        raise DatasetFormatError(f"{where}.category_id: expected 0 (rotation) or 1 (translation). Got {category!r}")
    axes = [None if ann.get(key) is None else cast(Segment, _numbers(ann[key], 4, f"{where}.{key}"))
            for key in ("rot_axis", "tran_axis")]
    normal = None if ann.get("normal") is None else cast(Vec3, _numbers(ann["normal"], 3, f"{where}.normal"))
    offset = ann.get("plane_offset_m")
    if offset is not None:
        offset = _numbers([offset], 1, f"{where}.plane_offset_m")[0]
    seg = ann.get("segmentation")
    rle = Rle.from_dict(seg) if isinstance(seg, dict) and isinstance(seg.get("counts"), str) and "size" in seg \
        else None  # the authors' polygons (ScanNet files) are not read
    return CachedSetAnnotation(kind=kind, box_xyxy_px=_box(ann, where), rot_axis_px=axes[0], tran_axis_px=axes[1],
                               normal=normal, plane_offset_m=offset, segmentation=rle)


def _size(rec: dict[str, Any], where: str) -> tuple[int, int]:
    width, height = rec.get("width", DEFAULT_SIZE_PX[0]), rec.get("height", DEFAULT_SIZE_PX[1])
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise DatasetFormatError(f"{where}.{name}: expected a positive integer. Got {value!r}")
    return width, height


def _record(rec: Any, where: str) -> CachedSetRecord:
    if not isinstance(rec, dict):
        raise DatasetFormatError(f"{where}: expected a record object")
    file_name = rec.get("file_name")
    if not isinstance(file_name, str) or not file_name:
        raise DatasetFormatError(f"{where}.file_name: expected a key-frame path. Got {file_name!r}")
    anns = rec.get("annotations") or []
    if not isinstance(anns, list):
        raise DatasetFormatError(f"{where}.annotations: expected a list")
    image_id = rec.get("image_id", -1)
    width, height = _size(rec, where)
    return CachedSetRecord(file_name=file_name, width=width, height=height,
                           image_id=image_id if isinstance(image_id, int) else -1,
                           annotations=tuple(_annotation(a, f"{where}.annotations[{j}]") for j, a in enumerate(anns)))


def parse_cached_set(doc: Any, path: str | os.PathLike[str]) -> CachedSet:
    """A parsed JSON document as a :class:`CachedSet`; ``path`` is named in errors.

    Raises:
        DatasetFormatError: naming the file, the record and the field.
    """
    p = Path(path)
    records = doc.get("data") if isinstance(doc, dict) else None
    if not isinstance(records, list):
        raise DatasetFormatError(f"{p}: expected an object with a 'data' list of key-frame records "
                                 "(official cached_set format)")
    out: list[CachedSetRecord] = []
    sizes: dict[str, tuple[int, int]] = {}
    try:
        for i, rec in enumerate(records):
            record = _record(rec, f"data[{i}]")
            if sizes.setdefault(record.file_name, (record.width, record.height)) != (record.width, record.height):
                raise DatasetFormatError(f"data[{i}]: size {record.width}x{record.height} differs from an earlier "
                                         "record of the same key frame")
            out.append(record)
    except DatasetFormatError as exc:
        raise DatasetFormatError(f"{p}: {exc}") from None
    info = doc.get("info")
    return CachedSet(path=p, info=dict(info) if isinstance(info, dict) else {}, records=tuple(out))


def read_cached_set(path: str | os.PathLike[str]) -> CachedSet:
    """Read a ``cached_set_<split>.json`` (the authors' or ours).

    Raises:
        InputError: the file is missing or not JSON.
        DatasetFormatError: a record does not follow the format (names the file, record and field).
    """
    return parse_cached_set(load_json_document(path, "cached_set JSON file"), path)


def date_created(default: datetime | None = None) -> str:
    """``info.date_created``: ``SOURCE_DATE_EPOCH`` (seconds, the reproducible-builds convention) when set,
    else ``default``, else now (UTC). Raises :class:`InputError` when ``SOURCE_DATE_EPOCH`` is no integer."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if epoch:
        try:
            when = datetime.fromtimestamp(int(epoch), UTC)
        except (ValueError, OverflowError, OSError) as exc:
            raise InputError(f"SOURCE_DATE_EPOCH must be an integer number of seconds. Got {epoch!r}") from exc
    else:
        when = default or datetime.now(UTC)
    return when.strftime(DATE_FORMAT)


def write_cached_set(path: str | os.PathLike[str], records: Iterable[CachedSetRecord], *, description: str,
                     date: str) -> Path:
    """Write ``records`` as a ``cached_set`` file, positives first then negatives (each in the given order),
    numbered 0, 1, ...; ``date`` is ``info.date_created`` (see :func:`date_created`). Atomic; returns the path."""
    recs = list(records)
    ordered = [r for r in recs if r.annotations] + [r for r in recs if not r.annotations]
    doc = {"info": {"description": description, "git_hexsha": _generator(), "date_created": date},
           "categories": [dict(c) for c in CATEGORIES], "data": [r.to_dict(i) for i, r in enumerate(ordered)]}
    return write_json_atomic(path, doc, indent=None)


def _generator() -> str:
    """``info.git_hexsha``: which arti3d wrote the file (the authors stored their commit there)."""
    try:
        return f"arti3d {metadata.version('arti3d')}"
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        return "arti3d"


@cache
def _schema_text() -> str:
    return resources.files("arti3d").joinpath("schema/cached-set-v1.schema.json").read_text(encoding="utf-8")


def cached_set_schema() -> dict[str, Any]:
    """The packaged JSON Schema of the format (``arti3d/schema/cached-set-v1.schema.json``)."""
    schema: dict[str, Any] = json.loads(_schema_text())
    return schema
