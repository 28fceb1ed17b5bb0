"""The dataset formats arti3d reads and writes, each owned by one module (frozen records, reader, writer).

* :mod:`arti3d.datasets.cached_set`: the official ``cached_set_<split>.json`` (written by ``arti3d synth``
  and ``arti3d mine``, read by ``arti3d train`` and ``arti3d eval``), its category ids, key frames and
  packaged JSON Schema.
* :mod:`arti3d.datasets.realvideo`: the hand-made annotations of real videos (``realvideo_dev.json``).

The tools are adapters: they turn these records into what they need (training samples, ground truth).
"""

from arti3d.datasets.cached_set import (
    CATEGORY_IDS,
    SPLITS,
    CachedSet,
    CachedSetAnnotation,
    CachedSetRecord,
    DatasetFormatError,
    keyframe_offsets,
    read_cached_set,
    write_cached_set,
)
from arti3d.datasets.realvideo import RealVideoClip, RealVideoFrame, read_realvideo_clips

__all__ = [
    "CATEGORY_IDS",
    "SPLITS",
    "CachedSet",
    "CachedSetAnnotation",
    "CachedSetRecord",
    "DatasetFormatError",
    "RealVideoClip",
    "RealVideoFrame",
    "keyframe_offsets",
    "read_cached_set",
    "read_realvideo_clips",
    "write_cached_set",
]
