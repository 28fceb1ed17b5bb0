"""Per-clip ``result.json`` predictions on the key frames of a ``cached_set`` split, for ``arti3d eval``.

The detector runs on every key frame of the JSON; the detections of one clip are written as a
:class:`arti3d.results.VideoResult` in ``OUT/<clip>/result.json`` with ``video.source = <clip>`` and
``frame_index`` = the key frame's offset (how ``arti3d eval`` pairs predictions with ground truth), so
``arti3d eval --pred OUT --gt JSON`` scores them.
Frame pixels are the key frames' own; no tracking or temporal optimisation is involved.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from tqdm import tqdm

from arti3d.datasets.cached_set import parse_keyframe_name
from arti3d.detect.detector import Detector
from arti3d.errors import InputError
from arti3d.geometry.camera import Camera
from arti3d.results import VideoInfo, VideoResult
from arti3d.train.data import load_image_rgb, read_cached_set

__all__ = ["predict_keyframes"]

def predict_keyframes(detector: Detector, cached_set: str | Path, out_dir: str | Path, *,
                      progress: bool = True) -> list[Path]:
    """Run ``detector`` on the key frames of ``cached_set`` and write one result.json per clip."""
    samples = read_cached_set(cached_set, keep_negatives=True)
    by_clip: dict[str, list[tuple[int, Path]]] = defaultdict(list)
    for s in samples:
        key = parse_keyframe_name(s.image_path.name)
        if key is None:
            raise InputError(f"{s.image_path}: key frame names must be <clip>_<offset>.<ext>")
        by_clip[key[0]].append((key[1], s.image_path))
    written = []
    for clip, frames in tqdm(sorted(by_clip.items()), desc="predict", disable=not progress):
        frames.sort()
        images = [load_image_rgb(p) for _, p in frames]
        h, w = images[0].shape[:2]
        dets = detector(images, frame_indices=[f for f, _ in frames])
        result = VideoResult(
            video=VideoInfo(source=clip, width=w, height=h, fps=0.0, frame_indices=tuple(f for f, _ in frames),
                            timestamps_s=tuple(0.0 for _ in frames)),
            camera=Camera.default(w, h), detections=tuple(tuple(d) for d in dets),
            config={"detector": detector.config.name, "keyframes_only": True})
        written.append(result.save(Path(out_dir) / clip / "result.json"))
    return written
