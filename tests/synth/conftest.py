"""Small generated clips shared by the synth tests (160x120, 12 frames; generated once per session)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from arti3d.results import VideoResult
from arti3d.synth import SynthConfig, generate_clip
from arti3d.synth.writer import write_cached_sets

#: (name, categories, negative fraction, seed): one clip of each hinge kind, a translation and a negative.
CASES = (
    ("cabinet", ("cabinet",), 0.0, 11),
    ("oven", ("oven",), 0.0, 12),
    ("laptop", ("laptop",), 0.0, 13),
    ("drawer", ("drawer",), 0.0, 14),
    ("sliding", ("sliding_door",), 0.0, 15),
    ("negative", ("cabinet", "door"), 1.0, 16),
)


def small_config(categories: tuple[str, ...], negative_fraction: float) -> SynthConfig:
    """The test configuration: 160x120, 12 frames, key frames 3, 9, every depth map stored."""
    return SynthConfig(width=160, height=120, num_frames=12, keyframe_step=6, categories=categories,
                       negative_fraction=negative_fraction, depth_frames="all")


@dataclass(frozen=True)
class GeneratedClip:
    """One generated clip: its folder, ground truth and extra arrays."""

    name: str
    folder: Path
    result: VideoResult
    extra: dict[str, np.ndarray]


@pytest.fixture(scope="session")
def synth_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, GeneratedClip]]:
    """A dataset folder with the clips of :data:`CASES` and its cached_set files."""
    root = tmp_path_factory.mktemp("synth")
    clips: dict[str, GeneratedClip] = {}
    summaries = []
    for k, (name, cats, neg, seed) in enumerate(CASES):
        summary = generate_clip(small_config(cats, neg), seed, root, clip_id=f"t{k:010d}_{k:05d}_0",
                                split="test" if name in ("drawer", "negative") else "train")
        summaries.append(summary)
        with np.load(summary.path / "extra.npz") as data:
            extra = {key: data[key] for key in data.files}
        clips[name] = GeneratedClip(name, summary.path, VideoResult.load(summary.path / "gt.json"), extra)
    write_cached_sets(root, summaries)
    return root, clips
