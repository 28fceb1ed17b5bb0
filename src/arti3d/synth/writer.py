"""Write synthetic clips and datasets to disk. Units: pixels, metres, seconds.

``DIR/clips/<clip_id>/frames/%06d.jpg``, ``clip.mp4`` (H.264), ``gt.json`` (a VideoResult, schema v1)
and ``extra.npz`` (depth in metres, visible/amodal/person masks, per-frame camera motion);
``DIR/keyframes/<clip_id>_<k>.jpg``; ``DIR/cached_set_<split>.json`` in the official format
(:mod:`arti3d.datasets.cached_set`) with file names relative to DIR. Clip ids follow the official clip naming
``<11 characters>_<shot>_<start frame>`` so tools that parse official names work unchanged.
"""

from __future__ import annotations

import logging
import os
import zipfile
from collections.abc import Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass
from datetime import UTC, datetime
from fractions import Fraction
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm.auto import tqdm

from arti3d.datasets.cached_set import SPLITS, CachedSetRecord, date_created, write_cached_set
from arti3d.io.atomic import atomic_write, write_bytes_atomic
from arti3d.io.worker_pool import worker_pool
from arti3d.synth.clip import SimulatedClip, SynthError, simulate_clip
from arti3d.synth.config import GENERATOR_VERSION, SynthConfig
from arti3d.synth.groundtruth import build_result, official_records
from arti3d.synth.shapes import LABEL_FRONT

__all__ = ["SPLITS", "ClipSummary", "assign_splits", "clip_id_for", "clip_seed", "generate_clip", "generate_dataset",
           "write_cached_sets"]

_LOG = logging.getLogger(__name__)
#: ``info.date_created`` of the cached_set files when ``SOURCE_DATE_EPOCH`` is not set: the Unix epoch.
DATE_CREATED = datetime(1970, 1, 1, tzinfo=UTC)


@dataclass(frozen=True, slots=True)
class ClipSummary:
    """What :func:`generate_clip` wrote: the clip folder, id, split and its official key-frame records."""

    path: Path
    clip_id: str
    split: str
    positive: bool
    records: tuple[CachedSetRecord, ...]


def clip_seed(seed: int, index: int) -> int:
    """The seed of clip ``index`` of a dataset generated with ``seed`` (a 32-bit integer)."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1, dtype=np.uint32)[0])


def clip_id_for(seed: int, index: int) -> str:
    """Clip id ``s<seed, 10 digits>_<index, 5 digits>_0`` (the official ``<11 chars>_<shot>_<frame>`` form)."""
    return f"s{seed % 10**10:010d}_{index:05d}_0"


def assign_splits(seed: int, num_clips: int, val_fraction: float = 0.1, test_fraction: float = 0.1) -> list[str]:
    """Per-clip split names, deterministic from ``seed`` and ``num_clips`` (a seeded permutation)."""
    order = np.random.default_rng(np.random.SeedSequence([seed, 7, 7])).permutation(num_clips)
    n_test = int(round(test_fraction * num_clips))
    n_val = int(round(val_fraction * num_clips))
    out = ["train"] * num_clips
    for rank, idx in enumerate(order):
        if rank < n_test:
            out[idx] = "test"
        elif rank < n_test + n_val:
            out[idx] = "val"
    return out


def _jpeg(rgb: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


def _write_video(path: Path, frames: np.ndarray, fps: float, crf: int) -> None:
    import av

    with atomic_write(path) as tmp:
        with av.open(str(tmp), mode="w") as container:
            stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
            stream.width, stream.height = frames.shape[2], frames.shape[1]
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(crf), "preset": "superfast", "threads": "1"}
            for rgb in frames:
                for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)


def _savez_fast(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Like ``np.savez_compressed`` (``np.load`` reads it) but with deflate level 1: 3-5x faster to write."""
    with zipfile.ZipFile(path, mode="w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, mode="w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.ascontiguousarray(array), allow_pickle=False)


def _write_extra(path: Path, clip: SimulatedClip, depth_frames: Sequence[int]) -> None:
    """``extra.npz``: per rendered frame (``frame_indices``, as in gt.json) the visible, amodal and person
    masks and ``T_cam_ref`` (camera of that frame from camera of frame 0, 4x4); depth maps (metres,
    float32) of the frames ``depth_frames`` (frame indices); the intrinsic matrix ``K``."""
    position = {f: p for p, f in enumerate(clip.frame_indices.tolist())}
    idx = np.asarray(depth_frames, dtype=np.int64)
    arrays: dict[str, np.ndarray] = {"depth_m": clip.depth_m[[position[f] for f in depth_frames]], "depth_frames": idx,
              "frame_indices": clip.frame_indices, "visible": clip.visible, "amodal": clip.amodal,
              "person": clip.person, "T_cam_ref": clip.T_cam_ref, "K": clip.camera.K}
    with atomic_write(path, suffix=".npz") as tmp:
        _savez_fast(tmp, arrays)


def _config_record(config: SynthConfig, clip: SimulatedClip, clip_id: str, split: str, seed: int) -> dict[str, Any]:
    return {
        "generator": GENERATOR_VERSION, "seed": seed, "clip_id": clip_id, "split": split,
        "synth": config.to_dict(), "category": clip.part.category, "type": clip.part.kind if clip.positive else None,
        "positive": clip.positive, "labelled_face": "outer" if clip.face_label == LABEL_FRONT else "inner",
        "reference_state": "closed (opening 0)", "keyframes": list(config.keyframes),
        "T_ref_world": clip.T_ref_world.tolist(), "T_cam_ref": [m[:3].reshape(-1).tolist() for m in clip.T_cam_ref],
        "effects": clip.effects.to_dict(), "plan": clip.plan,
    }


def generate_clip(config: SynthConfig, seed: int, outdir: str | os.PathLike[str], *, clip_id: str | None = None,
                  split: str = "train") -> ClipSummary:
    """Render the clip of ``seed`` and write it under ``outdir/clips/<clip_id>/`` (plus its key frames).

    ``clip_id`` defaults to ``clip_id_for(seed, 0)``. Returns what was written; the same config and seed
    give the same bytes of ``gt.json``.
    """
    root = Path(outdir)
    cid = clip_id or clip_id_for(seed, 0)
    folder = root / "clips" / cid
    clip = simulate_clip(config, seed)
    result, axes = build_result(clip, config.fps, _config_record(config, clip, cid, split, seed))
    quality = clip.effects.jpeg_quality
    keyframes = set(config.keyframes)
    for i, rgb in zip(clip.frame_indices.tolist(), clip.rgb, strict=True):
        if config.write_frames or i in keyframes:
            data = _jpeg(rgb, quality)
            if config.write_frames:
                write_bytes_atomic(folder / "frames" / f"{i:06d}.jpg", data)
            if i in keyframes:
                write_bytes_atomic(root / "keyframes" / f"{cid}_{i}.jpg", data)
    if config.write_video and config.render_frames == "all":
        _write_video(folder / "clip.mp4", clip.rgb, config.fps, clip.effects.crf)
    rendered = clip.frame_indices.tolist()
    depth_frames = [f for f in rendered if f in keyframes] if config.depth_frames == "keyframes" else rendered
    _write_extra(folder / "extra.npz", clip, depth_frames)
    result.save(folder / "gt.json")
    records = official_records(result, axes, cid, config.keyframes)
    return ClipSummary(path=folder, clip_id=cid, split=split, positive=clip.positive, records=tuple(records))


def _worker(args: tuple[SynthConfig, int, str, str, str]) -> ClipSummary | None:
    config, seed, outdir, cid, split = args
    cv2.setNumThreads(1)
    try:
        return generate_clip(config, seed, outdir, clip_id=cid, split=split)
    except SynthError as exc:
        _LOG.warning("clip %s skipped: %s", cid, exc)
        return None


def write_cached_sets(outdir: str | os.PathLike[str], summaries: Sequence[ClipSummary]) -> list[Path]:
    """Write ``cached_set_<split>.json`` for every split (positives first, then negatives; ids per split).

    ``info.date_created`` is ``SOURCE_DATE_EPOCH`` when set, else :data:`DATE_CREATED` (a fixed date, so
    that one seed gives the same bytes in every run)."""
    root = Path(outdir)
    date = date_created(DATE_CREATED)
    description = (f"arti3d synthetic articulation set ({GENERATOR_VERSION}); axis and box are in absolute pixels; "
                   "file_name is relative to this file's folder")
    return [write_cached_set(root / f"cached_set_{split}.json",
                             [r for s in summaries if s.split == split for r in s.records],
                             description=description, date=date) for split in SPLITS]


def generate_dataset(config: SynthConfig, outdir: str | os.PathLike[str], num_clips: int, seed: int, *,
                     workers: int = 1, progress: bool = True) -> list[ClipSummary]:
    """Generate ``num_clips`` clips (in ``workers`` processes) and the official ``cached_set`` files.

    A clip for which no scene draw passes the visibility checks is skipped with a warning (it never
    happened in a 60-seed sweep); the returned summaries list the clips that were written.
    """
    if num_clips < 0:
        raise ValueError(f"num_clips must be >= 0. Got {num_clips}")
    splits = assign_splits(seed, num_clips)
    jobs = [(config, clip_seed(seed, i), str(outdir), clip_id_for(seed, i), splits[i]) for i in range(num_clips)]
    results: dict[int, ClipSummary | None] = {}
    bar = tqdm(total=num_clips, desc="synth clips", unit="clip", disable=not progress)
    if workers <= 1:
        for i, job in enumerate(jobs):
            results[i] = _worker(job)
            bar.update(1)
    else:
        with worker_pool(workers) as pool:  # workers end with this process, even when it is killed
            futures = {pool.submit(_worker, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update(1)
    bar.close()
    summaries = [r for r in (results[i] for i in range(num_clips)) if r is not None]
    if len(summaries) < num_clips:
        _LOG.warning("%d of %d clips could not be generated (see the warnings above)", num_clips - len(summaries),
                     num_clips)
    write_cached_sets(outdir, summaries)
    return summaries
