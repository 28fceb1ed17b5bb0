"""Annotations made on clip mosaics -> the official ``cached_set_<split>.json`` (:mod:`arti3d.datasets.cached_set`).

Input (our format; the paper's Hive CSVs are not public): a JSON list, or JSON lines, of clip records::

    {"clip_id": "<id from the manifest>", "articulated": true,
     "boxes": [{"box": [x1, y1, x2, y2], "type": "rotation" | "translation", "axis": [x1, y1, x2, y2] | null}]}

with every coordinate normalised to the clip's 3 x 3 mosaic (0..1 across its width and height; mosaic tile
(r, c) is keyframe 3 r + c). A box belongs to the tile holding its centre and must lie inside that tile
widened by ``tile_slack`` (official: tiles of 0.35 starting at 0, 0.32, 0.64); it is clipped to the tile and
scaled to the keyframe's pixels (xyxy floats, edges at 0..W, torchvision's box convention). Axis endpoints are
mapped through the same tile, not clipped (an axis may leave the image), and floored to the integer pixel that
holds them (integer (u, v) = pixel centre, ``arti3d.conventions``); identical endpoints -> null. The inverse
maps (:func:`frame_box_to_mosaic`, :func:`frame_axis_to_mosaic`) put integer axis points at pixel centres, so
keyframe -> mosaic -> keyframe gives the same boxes (to float rounding) and the same integer axes.

Splits are assigned per source (uploader; the ``source`` of each video record in the manifest) so that one
source never straddles splits: listed sources go to the split that lists them, the others by a seeded hash.
Negatives are keyframes of clips annotated ``articulated: false`` from shots that also gave a positive clip
(``negatives_per_shot`` clips per shot, chosen with the seed). Positive keyframes without a box are left out.
One record per keyframe holds all its boxes (the official generator repeated the record per box).
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from arti3d.datasets.cached_set import SPLITS, CachedSetAnnotation, CachedSetRecord, date_created, write_cached_set
from arti3d.errors import InputError
from arti3d.io.documents import load_json_document, load_json_lines, read_text_document
from arti3d.mine.manifest import Manifest

__all__ = ["SPLITS", "ImportConfig", "ImportReport", "MosaicBox", "assign_split", "assign_tile",
           "frame_axis_to_mosaic", "frame_box_to_mosaic", "import_annotations", "mosaic_axis_to_frame",
           "mosaic_box_to_frame", "read_mosaic_annotations"]



@dataclass(frozen=True, slots=True, kw_only=True)
class ImportConfig:
    """Settings of the annotation import.

    Attributes:
        fractions: share of sources in train, val, test (paper: 7845/601/1001 videos).
        split_sources: sources forced into a split (official: ``val.txt``, ``test.txt``), split -> sources.
        seed: seeds the split hash and the choice of negatives.
        negatives_per_shot: negative clips taken from each shot that has a positive clip.
        tile_slack: how far (mosaic fraction) a box may overhang its tile (official: 0.35 - 1/3).
        date_created: ``info.date_created`` (dd/mm/YYYY HH:MM:SS); None: ``SOURCE_DATE_EPOCH`` when set, else
            now, UTC (:func:`arti3d.datasets.cached_set.date_created`).
    """

    fractions: tuple[float, float, float] = (0.83, 0.06, 0.11)
    split_sources: Mapping[str, Sequence[str]] = field(default_factory=dict)
    seed: int = 0
    negatives_per_shot: int = 1
    tile_slack: float = 0.35 - 1.0 / 3.0
    date_created: str | None = None

    def __post_init__(self) -> None:
        if len(self.fractions) != 3 or min(self.fractions) < 0 or not math.isclose(sum(self.fractions), 1.0):
            raise ValueError(f"ImportConfig.fractions must be 3 non-negative shares summing to 1. Got "
                             f"{self.fractions}")
        unknown = set(self.split_sources) - set(SPLITS)
        if unknown:
            raise ValueError(f"ImportConfig.split_sources keys must be {SPLITS}. Got {sorted(unknown)}")
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"ImportConfig.seed must be in [0, 2**63). Got {self.seed}")
        if self.negatives_per_shot < 0:
            raise ValueError(f"ImportConfig.negatives_per_shot must be >= 0. Got {self.negatives_per_shot}")
        if not 0.0 <= self.tile_slack < 1.0 / 3.0:
            raise ValueError(f"ImportConfig.tile_slack must be in [0, 1/3). Got {self.tile_slack}")


@dataclass(frozen=True, slots=True, kw_only=True)
class MosaicBox:
    """One annotated box on a mosaic (normalised coordinates)."""

    box: tuple[float, float, float, float]
    kind: Literal["rotation", "translation"]
    axis: tuple[float, float, float, float] | None


@dataclass(frozen=True, slots=True, kw_only=True)
class ImportReport:
    """What an import wrote and what it left out (with reasons)."""

    files: dict[str, str]
    counts: dict[str, dict[str, int]]
    skipped: tuple[str, ...]


def assign_tile(box: Sequence[float], slack: float = 0.35 - 1.0 / 3.0) -> int | None:
    """The mosaic tile (0..8, row by row) of a normalised box: the tile holding its centre, when the box lies
    inside that tile widened by ``slack``; None when it straddles tiles."""
    x1, y1, x2, y2 = (float(v) for v in box)
    col = min(2, max(0, math.floor(3.0 * (x1 + x2) / 2.0)))
    row = min(2, max(0, math.floor(3.0 * (y1 + y2) / 2.0)))
    inside = (x1 >= col / 3 - slack and x2 <= (col + 1) / 3 + slack and y1 >= row / 3 - slack
              and y2 <= (row + 1) / 3 + slack)
    return 3 * row + col if inside else None


def mosaic_box_to_frame(box: Sequence[float], tile: int, width: int, height: int) -> list[float]:
    """Normalised mosaic box -> keyframe pixels xyxy (clipped to the tile, edges at 0..W/H)."""
    row, col = divmod(tile, 3)
    x1, y1, x2, y2 = (float(v) for v in box)
    fx = [min(1.0, max(0.0, 3.0 * x - col)) * width for x in (x1, x2)]
    fy = [min(1.0, max(0.0, 3.0 * y - row)) * height for y in (y1, y2)]
    return [fx[0], fy[0], fx[1], fy[1]]


def frame_box_to_mosaic(box: Sequence[float], tile: int, width: int, height: int) -> list[float]:
    """Inverse of :func:`mosaic_box_to_frame` for a box inside the frame."""
    row, col = divmod(tile, 3)
    x1, y1, x2, y2 = (float(v) for v in box)
    return [(x1 / width + col) / 3.0, (y1 / height + row) / 3.0, (x2 / width + col) / 3.0,
            (y2 / height + row) / 3.0]


def mosaic_axis_to_frame(axis: Sequence[float], tile: int, width: int, height: int) -> list[int] | None:
    """Normalised mosaic segment -> integer keyframe pixels (the pixel holding each endpoint; may lie outside
    the frame); None when both endpoints fall in one pixel."""
    row, col = divmod(tile, 3)
    x1, y1, x2, y2 = (float(v) for v in axis)
    eps = 1e-6  # a click exactly on a pixel boundary (k / W) must not fall to k - 1 by float rounding
    out = [math.floor((3.0 * x1 - col) * width + eps), math.floor((3.0 * y1 - row) * height + eps),
           math.floor((3.0 * x2 - col) * width + eps), math.floor((3.0 * y2 - row) * height + eps)]
    return None if out[:2] == out[2:] else out


def frame_axis_to_mosaic(axis: Sequence[int], tile: int, width: int, height: int) -> list[float]:
    """Inverse of :func:`mosaic_axis_to_frame`: integer pixels -> their centres in normalised mosaic units."""
    row, col = divmod(tile, 3)
    x1, y1, x2, y2 = (int(v) for v in axis)
    return [((x1 + 0.5) / width + col) / 3.0, ((y1 + 0.5) / height + row) / 3.0,
            ((x2 + 0.5) / width + col) / 3.0, ((y2 + 0.5) / height + row) / 3.0]


def assign_split(source: str, config: ImportConfig) -> str:
    """The split of a source: the one that lists it, else by a seeded hash into ``config.fractions``."""
    for split in SPLITS:
        if source in set(config.split_sources.get(split, ())):
            return split
    digest = hashlib.sha256(f"{config.seed}/{source}".encode()).digest()
    u = int.from_bytes(digest[:8], "big") / 2.0**64
    train, val, _ = config.fractions
    return "train" if u < train else "val" if u < train + val else "test"


def _is_finite_number(x: Any) -> bool:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an integer too large for a float
        return False


def _parse_box(entry: Any, where: str) -> MosaicBox:
    if not isinstance(entry, dict) or "box" not in entry or "type" not in entry:
        raise InputError(f"{where}: a box needs 'box' and 'type'. Got {entry!r}")
    kind = {"rot": "rotation", "tran": "translation"}.get(str(entry["type"]), str(entry["type"]))
    if kind not in ("rotation", "translation"):
        raise InputError(f"{where}: 'type' must be 'rotation' or 'translation'. Got {entry['type']!r}")
    values = [entry["box"]] + ([entry["axis"]] if entry.get("axis") is not None else [])
    for v in values:
        if not (isinstance(v, list) and len(v) == 4 and all(_is_finite_number(x) for x in v)):
            raise InputError(f"{where}: coordinates must be 4 finite numbers. Got {v!r}")
    x1, y1, x2, y2 = entry["box"]
    if not (0.0 <= x1 < x2 <= 1.0 and 0.0 <= y1 < y2 <= 1.0):
        raise InputError(f"{where}: box must satisfy 0 <= x1 < x2 <= 1 and 0 <= y1 < y2 <= 1. Got {entry['box']}")
    axis = tuple(float(v) for v in entry["axis"]) if entry.get("axis") is not None else None
    return MosaicBox(box=tuple(float(v) for v in entry["box"]), kind=kind, axis=axis)  # type: ignore[arg-type]


def read_mosaic_annotations(path: str | os.PathLike[str]) -> dict[str, tuple[bool, list[MosaicBox]]]:
    """clip_id -> (articulated, boxes) from a JSON list or JSON-lines file (see the module docstring)."""
    p = Path(path)
    text = read_text_document(p, "annotation file")
    items = load_json_document(p, "annotation file") if text.lstrip().startswith("[") else \
        load_json_lines(p, "annotation file")
    out: dict[str, tuple[bool, list[MosaicBox]]] = {}
    for n, item in enumerate(items):
        where = f"{p}: record {n}"
        if not isinstance(item, dict) or "clip_id" not in item or "articulated" not in item:
            raise InputError(f"{where}: needs 'clip_id' and 'articulated'")
        boxes = [_parse_box(b, f"{where} box {k}") for k, b in enumerate(item.get("boxes") or [])]
        out[str(item["clip_id"])] = (bool(item["articulated"]), boxes)
    return out


def _positive_records(clip: dict[str, Any], boxes: Sequence[MosaicBox], config: ImportConfig,
                      skipped: list[str]) -> list[CachedSetRecord]:
    width, height = int(clip["width"]), int(clip["height"])
    per_tile: dict[int, list[CachedSetAnnotation]] = {}
    for box in boxes:
        tile = assign_tile(box.box, config.tile_slack)
        if tile is None:
            skipped.append(f"{clip['clip_id']}: box {list(box.box)} straddles mosaic tiles")
            continue
        pixel_box = mosaic_box_to_frame(box.box, tile, width, height)
        if not (pixel_box[0] < pixel_box[2] and pixel_box[1] < pixel_box[3]):
            skipped.append(f"{clip['clip_id']}: box {list(box.box)} is empty inside its tile")
            continue
        axis = mosaic_axis_to_frame(box.axis, tile, width, height) if box.axis is not None else None
        segment = None if axis is None else (axis[0], axis[1], axis[2], axis[3])
        per_tile.setdefault(tile, []).append(CachedSetAnnotation(
            kind=box.kind, box_xyxy_px=(pixel_box[0], pixel_box[1], pixel_box[2], pixel_box[3]),
            rot_axis_px=segment if box.kind == "rotation" else None,
            tran_axis_px=segment if box.kind == "translation" else None))
    keyframes = clip["keyframes"]
    return [CachedSetRecord(file_name=keyframes[tile], width=width, height=height, annotations=tuple(annotations))
            for tile, annotations in sorted(per_tile.items())]


def _negative_records(clip: dict[str, Any]) -> list[CachedSetRecord]:
    return [CachedSetRecord(file_name=name, width=int(clip["width"]), height=int(clip["height"]))
            for name in clip["keyframes"]]


def _pick_negatives(clips: Mapping[str, dict[str, Any]], labels: Mapping[str, tuple[bool, list[MosaicBox]]],
                    config: ImportConfig) -> list[str]:
    positive_shots = {(clips[c]["video_id"], clips[c]["shot_id"]) for c, (art, _) in labels.items()
                      if art and c in clips}
    candidates: dict[tuple[str, int], list[str]] = {}
    for c, (art, _) in sorted(labels.items()):
        if not art and c in clips and (clips[c]["video_id"], clips[c]["shot_id"]) in positive_shots:
            candidates.setdefault((clips[c]["video_id"], clips[c]["shot_id"]), []).append(c)
    rng = np.random.default_rng(config.seed)
    chosen = []
    for key in sorted(candidates):
        pool = candidates[key]
        take = min(config.negatives_per_shot, len(pool))
        chosen += [pool[i] for i in sorted(rng.choice(len(pool), size=take, replace=False))]
    return chosen


def import_annotations(outdir: str | os.PathLike[str], annotations: str | os.PathLike[str],
                       config: ImportConfig | None = None) -> ImportReport:
    """Write ``OUTDIR/cached_set_{train,val,test}.json`` from mosaic annotations of the clips mined into OUTDIR.

    ``file_name`` values are relative to OUTDIR (where the JSON files are). Raises :class:`InputError` for a
    malformed annotation file or an OUTDIR without a manifest.
    """
    cfg = config or ImportConfig()
    out = Path(outdir)
    manifest = Manifest.in_folder(out)
    if not manifest.path.exists():
        raise InputError(f"{manifest.path}: no mining manifest (run `arti3d mine` into {out} first)")
    clips = manifest.written_clips()
    sources = {vid: str(r.get("source", vid)) for vid, r in manifest.completed().items()}
    labels = read_mosaic_annotations(annotations)
    skipped = [f"{c}: not a written clip of {manifest.path}" for c in sorted(labels) if c not in clips]
    records: dict[str, tuple[list[CachedSetRecord], list[CachedSetRecord]]] = {s: ([], []) for s in SPLITS}
    for clip_id, (articulated, boxes) in sorted(labels.items()):
        if articulated and clip_id in clips:
            split = assign_split(sources.get(clips[clip_id]["video_id"], clips[clip_id]["video_id"]), cfg)
            records[split][0].extend(_positive_records(clips[clip_id], boxes, cfg, skipped))
    for clip_id in _pick_negatives(clips, labels, cfg):
        split = assign_split(sources.get(clips[clip_id]["video_id"], clips[clip_id]["video_id"]), cfg)
        records[split][1].extend(_negative_records(clips[clip_id]))
    date = cfg.date_created or date_created()
    description = ("arti3d mined clips; image sizes per record, axis and box are in absolute pixels of the keyframe; "
                   "file_name relative to this file")
    files, counts = {}, {}
    for split, (positives, negatives) in records.items():
        path = write_cached_set(out / f"cached_set_{split}.json", positives + negatives, description=description,
                                date=date)
        files[split] = str(path)
        counts[split] = {"positive_frames": len(positives), "negative_frames": len(negatives),
                         "boxes": sum(len(r.annotations) for r in positives)}
    return ImportReport(files=files, counts=counts, skipped=tuple(skipped))
