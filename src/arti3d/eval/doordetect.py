"""DoorDetect photos (YOLO box labels) read into a :class:`GroundTruth` of untyped part boxes.

Frame: each photo's own pixels as displayed (u right, v down, boxes xyxy; ``arti3d.conventions``).

Layout (``doordetect/README.md`` beside the data): ``images/<id>.jpg``, ``labels/<id>.txt`` with one box a
line, ``<class> <cx> <cy> <w> <h>`` relative to the image size (YOLO), and split files ``train.txt`` /
``dev.txt`` listing one id a line. Classes: 0 door, 1 handle, 2 cabinet door (drawer fronts and small
doors), 3 refrigerator door.

How it maps onto the evaluator: every photo is a clip named by its id with one frame, index 0 (a
prediction is a result.json whose ``video.source`` is the photo, so its stem is the id). Classes 0, 2
and 3 become parts of kind "part" (:data:`~arti3d.eval.ground_truth.PartKind`: the labels say nothing of
rotation or translation); handles (1) are left out. Boxes are converted to pixels and clipped to the
image. A photo without a part box is a frame without parts, and a missing label file means no boxes
(the YOLO convention). Untyped parts are scored only by the class-agnostic part AP of the strict
protocol (``ApResult.part_ap``: every detection with score >= ``MatchConfig.part_score_min`` counts as
a part, whatever its rotation / translation label).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from arti3d.errors import InputError
from arti3d.eval.errors import EvalInputError
from arti3d.eval.ground_truth import GroundTruth, GtFrame, GtPart
from arti3d.io.images import IMAGE_SUFFIXES, image_header

__all__ = ["CLASS_NAMES", "DEFAULT_SPLIT", "PART_CLASSES", "DoorDetectImage", "is_doordetect", "read_doordetect",
           "read_doordetect_images"]

#: DoorDetect's class ids.
CLASS_NAMES: dict[int, str] = {0: "door", 1: "handle", 2: "cabinet door", 3: "refrigerator door"}
#: The classes that are articulated parts (handles are not).
PART_CLASSES: frozenset[int] = frozenset({0, 2, 3})
#: The split a DoorDetect folder stands for when no split file is named.
DEFAULT_SPLIT = "dev"


@dataclass(frozen=True, slots=True, kw_only=True)
class DoorDetectImage:
    """One photo of a split.

    Attributes:
        name: the photo's id (clip name).
        image_path: the image file.
        frame: its ground truth (clip ``name``, frame 0).
        class_counts: class id -> boxes of that class in the label file (handles included).
    """

    name: str
    image_path: Path
    frame: GtFrame
    class_counts: dict[int, int]


def _root_of(path: Path) -> Path | None:
    root = path if path.is_dir() else path.parent
    return root if (root / "labels").is_dir() and (root / "images").is_dir() else None


def is_doordetect(path: str | Path) -> bool:
    """True for a DoorDetect folder (``labels/`` and ``images/``) or a ``.txt`` split file inside one."""
    p = Path(path)
    if p.is_file() and p.suffix.lower() != ".txt":
        return False
    return p.exists() and _root_of(p) is not None


def _image_file(root: Path, name: str) -> Path:
    for suffix in sorted(IMAGE_SUFFIXES):
        candidate = root / "images" / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    raise EvalInputError(f"{root / 'images'}: no image for id {name!r}")


def _parse_labels(path: Path, width: int, height: int) -> tuple[list[GtPart], dict[int, int]]:
    parts: list[GtPart] = []
    counts: dict[int, int] = {}
    if not path.is_file():
        return parts, counts
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            cls = int(fields[0])
            cx, cy, w, h = (float(v) for v in fields[1:])
        except ValueError:
            raise EvalInputError(f"{path}: line {n}: expected '<class> <cx> <cy> <w> <h>'. Got {line!r}") from None
        if cls not in CLASS_NAMES:
            raise EvalInputError(f"{path}: line {n}: class {cls} is not one of {sorted(CLASS_NAMES)}")
        if not all(math.isfinite(v) for v in (cx, cy, w, h)) or w <= 0 or h <= 0:
            raise EvalInputError(f"{path}: line {n}: expected finite centre and a positive size. Got {line!r}")
        counts[cls] = counts.get(cls, 0) + 1
        if cls not in PART_CLASSES:
            continue
        x1, x2 = max(0.0, (cx - w / 2) * width), min(float(width), (cx + w / 2) * width)
        y1, y2 = max(0.0, (cy - h / 2) * height), min(float(height), (cy + h / 2) * height)
        if not (x1 < x2 and y1 < y2):
            raise EvalInputError(f"{path}: line {n}: the box lies outside the {width}x{height} image. Got {line!r}")
        parts.append(GtPart(kind="part", box_xyxy_px=(x1, y1, x2, y2)))
    return parts, counts


def _split_file(path: Path) -> Path:
    return path if path.is_file() else path / f"{DEFAULT_SPLIT}.txt"


def read_doordetect_images(path: str | Path) -> list[DoorDetectImage]:
    """The photos of a DoorDetect split: ``path`` is a split file (``doordetect/dev.txt``) or the folder,
    which stands for its ``dev`` split.

    Raises:
        EvalInputError: missing split file, image or unreadable label line (named with its file).
    """
    p = Path(path)
    root = _root_of(p)
    if root is None:
        raise EvalInputError(f"{p}: not a DoorDetect folder (expected labels/ and images/ beside the split file)")
    split = _split_file(p)
    if not split.is_file():
        raise EvalInputError(f"{split}: no such split file")
    names = [line.strip() for line in split.read_text(encoding="utf-8").splitlines() if line.strip()]
    if not names:
        raise EvalInputError(f"{split}: lists no images")
    if len(set(names)) != len(names):
        raise EvalInputError(f"{split}: lists an image twice")
    out = []
    for name in names:
        image = _image_file(root, Path(name).stem)
        try:
            width, height, _, _ = image_header(image)
        except InputError as exc:
            raise EvalInputError(str(exc)) from exc
        parts, counts = _parse_labels(root / "labels" / f"{Path(name).stem}.txt", width, height)
        frame = GtFrame(clip=Path(name).stem, frame_index=0, width=width, height=height, parts=tuple(parts),
                        records=tuple((i,) for i in range(len(parts))) or ((),))
        out.append(DoorDetectImage(name=frame.clip, image_path=image, frame=frame, class_counts=counts))
    return out


def read_doordetect(path: str | Path) -> GroundTruth:
    """A DoorDetect split as ground truth ("doordetect" format; see the module docstring)."""
    images = read_doordetect_images(path)
    return GroundTruth(source=str(_split_file(Path(path))), format="doordetect",
                       frames={(im.name, 0): im.frame for im in images})
