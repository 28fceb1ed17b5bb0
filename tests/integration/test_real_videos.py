"""``arti3d run`` with the shipped model on every real video of ../shared/data/video (skipped when absent).

Only a short stretch of each video is analysed here (the suite's time budget); full-length runs are
``benchmarks/run_shared_videos.py``. What is checked: the run completes and every output is valid.
"""

from __future__ import annotations

import json
from pathlib import Path

import av
import pygltflib
import pytest

from arti3d.detect import DEFAULT_MODEL, Detector
from arti3d.pipeline import RunConfig, analyze
from arti3d.results import VideoResult, validate_result_dict


@pytest.fixture(scope="module")
def detector() -> Detector:
    return Detector.load(DEFAULT_MODEL)


def _videos(root: Path) -> list[Path]:
    return sorted(p for p in (root / "video").iterdir() if p.suffix.lower() in {".mp4", ".avi", ".mov", ".mkv"})


def test_every_shared_video_gives_valid_outputs(shared_data: Path, detector: Detector, tmp_path: Path) -> None:
    videos = _videos(shared_data)
    assert videos, "no videos in shared data"
    for video in videos:
        out = tmp_path / video.stem
        cfg = RunConfig(start=0, end=12, stride=3, person_mask=False)
        result = analyze(video, out, cfg, detector=detector, progress=False)
        validate_result_dict(json.loads((out / "result.json").read_text()))
        assert VideoResult.load(out / "result.json") == result
        with av.open(str(out / "overlay.mp4")) as container:
            n = sum(1 for _ in container.decode(container.streams.video[0]))
        assert n == len(result.video.frame_indices) == 4
        with av.open(str(video)) as container:
            stream = container.streams.video[0]
            native = (stream.codec_context.width, stream.codec_context.height)
        assert (result.video.width, result.video.height) in (native, native[::-1])  # results in the video's pixels
        if result.articulations:
            assert pygltflib.GLTF2().load(str(out / "articulation.glb")).animations
            assert (out / "articulation.urdf").is_file()
        assert (out / "viewer.html").is_file()
