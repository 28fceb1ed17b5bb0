"""What a batch runs on: several inputs, folders of videos, and the ``manifest.jsonl`` of ``arti3d mine``.

:func:`is_batch` says whether the inputs of ``arti3d run`` are one video (one result in OUTDIR, as always) or a
batch (one folder per video in OUTDIR); :func:`expand_inputs` lists the batch's videos in order, each once:

* a video file, an image or a folder of images is one item (a folder of images is the frames of one video);
* a folder holding videos (and no images) stands for its videos, sorted naturally by name (not recursive);
* a mining manifest (``manifest.jsonl``, or any ``.jsonl`` file of its format) stands for its written clips
  (``clip.mp4`` of each clip of the videos whose mining completed), named by their clip id.

A folder with both images and videos, or with neither, is refused: which one was meant cannot be guessed.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from arti3d.errors import InputError
from arti3d.io.images import IMAGE_SUFFIXES, natural_key
from arti3d.io.video import VIDEO_SUFFIXES
from arti3d.mine.manifest import Manifest

__all__ = ["BatchItem", "expand_inputs", "is_batch"]


@dataclass(frozen=True, slots=True, kw_only=True)
class BatchItem:
    """One video of a batch.

    Attributes:
        path: the video file, image or folder of images.
        name: what its id is made from: the file stem, or a mined clip's id.
        origin: the input that named it (a folder or a manifest), or the path itself.
    """

    path: Path
    name: str
    origin: str


def _listing(folder: Path) -> tuple[list[Path], list[Path]]:
    try:
        entries = [e for e in folder.iterdir() if e.is_file() and not e.name.startswith(".")]
    except OSError as exc:
        raise InputError(f"{folder}: cannot list the folder ({exc.strerror or exc})") from None
    images = [e for e in entries if e.suffix.lower() in IMAGE_SUFFIXES]
    videos = sorted((e for e in entries if e.suffix.lower() in VIDEO_SUFFIXES), key=lambda p: natural_key(p.name))
    return images, videos


def _is_manifest(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() == ".jsonl"


def is_batch(inputs: Sequence[str | os.PathLike[str]]) -> bool:
    """True for several inputs, a manifest, or a folder of videos; False for one video, image or image folder."""
    if len(inputs) != 1:
        return True
    path = Path(inputs[0])
    if _is_manifest(path):
        return True
    if path.is_dir():
        images, videos = _listing(path)
        return bool(videos) and not images
    return False


def _manifest_items(path: Path) -> list[BatchItem]:
    clips = Manifest(path).written_clips()
    items = []
    for clip_id, record in clips.items():
        video = record.get("video")
        if not isinstance(video, str) or not video:
            raise InputError(f"{path}: clip {clip_id} was mined without its video (--no-clip-video); "
                             "mine again with clip videos to analyse them")
        items.append(BatchItem(path=path.parent / video, name=clip_id, origin=str(path)))
    if not items:
        raise InputError(f"{path}: the manifest lists no written clip")
    return items


def expand_inputs(inputs: Sequence[str | os.PathLike[str]]) -> list[BatchItem]:
    """The batch's videos in input order, each path once (see the module docstring).

    Raises:
        InputError: a missing input, a folder with both images and videos (or neither), a manifest without
            written clips or with clips mined without video.
    """
    items: list[BatchItem] = []
    for given in inputs:
        path = Path(given)
        if not path.exists():
            raise InputError(f"{path}: no such file or folder")
        if _is_manifest(path):
            items += _manifest_items(path)
        elif path.is_dir():
            images, videos = _listing(path)
            if images and videos:
                raise InputError(f"{path}: the folder holds both images ({images[0].name}) and videos "
                                 f"({videos[0].name}); pass the videos by name ({path}/*{videos[0].suffix}) or move "
                                 "the images to a folder of their own (a folder of images is one video's frames)")
            if videos:
                items += [BatchItem(path=v, name=v.stem, origin=str(path)) for v in videos]
            elif images:
                items.append(BatchItem(path=path, name=path.name, origin=str(path)))
            else:
                raise InputError(f"{path}: the folder holds no videos ({', '.join(sorted(VIDEO_SUFFIXES))}) "
                                 f"and no images")
        else:
            items.append(BatchItem(path=path, name=path.stem, origin=str(path)))
    seen: set[str] = set()
    unique = []
    for item in items:
        key = str(item.path.resolve())
        if key not in seen:
            seen.add(key)
            unique.append(item)
    return unique
