"""The benchmarks' detection cache (``benchmarks/detection_cache.py``): what ``analyze`` gets from a replay is
what the real detector and segmenter gave it, and the video benchmark exits cleanly without the shared data."""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.pipeline import RunConfig, analyze
from arti3d.results import FrameDetection, VideoResult
from arti3d.synth import SynthConfig, generate_clip

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _module(name: str) -> ModuleType:
    if name not in sys.modules:
        sys.path.insert(0, str(BENCHMARKS))  # bench_video_real imports detection_cache by name
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


class Oracle:
    """The clip's ground-truth parts as detections (float32 scores, as a network gives them), by frame index."""

    run_score_threshold = 0.3

    def __init__(self, gt: VideoResult) -> None:
        self.by_frame = dict(zip(gt.video.frame_indices, gt.detections, strict=True))
        self.calls = 0

    def __call__(self, frames: Sequence[NDArray[np.uint8]],
                 frame_indices: Sequence[int] | None = None, camera: object = None) -> list[list[FrameDetection]]:
        self.calls += 1
        idx = list(frame_indices) if frame_indices is not None else list(range(len(frames)))
        score: float = np.float32(0.9)  # type: ignore[assignment]  # a numpy scalar, as a network gives it
        return [[replace(d, score=score) for d in self.by_frame.get(i, ())] for i in idx]


def _top_left(rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """A stand-in person mask that depends on the frame (its darkest quarter of the rows)."""
    mask = np.zeros(rgb.shape[:2], dtype=bool)
    rows = np.argsort(rgb.mean(axis=(1, 2)))[: rgb.shape[0] // 4]
    mask[rows, : rgb.shape[1] // 3] = True
    return mask


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, VideoResult]:
    root = tmp_path_factory.mktemp("synth")
    cfg = SynthConfig(width=320, height=240, num_frames=30, negative_fraction=0.0, write_frames=False)
    summary = generate_clip(cfg, seed=1, outdir=root)
    return summary.path / "clip.mp4", VideoResult.load(summary.path / "gt.json")


def test_replay_gives_analyze_the_recorded_detections_and_masks(clip, tmp_path) -> None:
    cache_mod = _module("detection_cache")
    video, gt = clip
    model_file = tmp_path / "model.pt"
    model_file.write_bytes(b"weights")
    cfg = RunConfig(formats=(), video_score=None, threads=1)
    oracle = Oracle(gt)
    rec = cache_mod.Recorder(oracle, _top_left)
    direct = analyze(video, None, cfg, progress=False, detector=rec.detector, segmenter=rec.segmenter)
    cache = cache_mod.DetectionCache(tmp_path / "cache")
    assert cache.find(model_file, video, 1) is None
    folder = cache.store(model_file, video, 1, rec)
    assert folder.parent.name.startswith("model-") and folder.name.startswith("clip-") and folder.name.endswith("-s1")

    entry = cache.find(model_file, video, 2)  # the stride-1 entry serves stride 2 too
    assert entry is not None and entry.meta["score_floor"] == 0.3 and entry.meta["frames"] == 30
    assert sorted(entry.occluders) == list(range(30))
    replay = cache_mod.Replay(entry)
    again = analyze(video, None, cfg, progress=False, detector=replay.detector, segmenter=replay.segmenter)
    assert oracle.calls > 0 and again.articulations
    assert again.to_dict() == direct.to_dict()

    replay = cache_mod.Replay(entry)  # a replay's detector and segmenter go together (one frame queue)
    strided = analyze(video, None, replace(cfg, stride=2), progress=False, detector=replay.detector,
                      segmenter=replay.segmenter)
    assert strided.video.frame_indices == tuple(range(0, 30, 2))

    with pytest.raises(cache_mod.CacheMismatch, match="only from 0.3"):
        analyze(video, None, replace(cfg, score_threshold=0.2), progress=False, detector=replay.detector)


def test_changed_video_or_model_misses_the_cache(clip, tmp_path) -> None:
    cache_mod = _module("detection_cache")
    video, gt = clip
    model_file = tmp_path / "model.pt"
    model_file.write_bytes(b"weights")
    rec = cache_mod.Recorder(Oracle(gt), None)
    analyze(video, None, RunConfig(formats=(), video_score=None, person_mask=False, end=4), progress=False,
            detector=rec.detector)
    cache = cache_mod.DetectionCache(tmp_path / "cache")
    cache.store(model_file, video, 1, rec)
    assert cache.find(model_file, video, 1).occluders is None  # no segmenter ran
    # the detector's plane offsets depend on the camera: other intrinsics are another entry
    assert cache.find(model_file, video, 1, (500.0, 500.0, 31.5, 23.5)) is None
    cache.store(model_file, video, 1, rec, (500.0, 500.0, 31.5, 23.5))
    entry = cache.find(model_file, video, 1, (500.0, 500.0, 31.5, 23.5))
    assert entry is not None and entry.meta["intrinsics"] == [500.0, 500.0, 31.5, 23.5]
    assert cache.find(model_file, video, 1).meta["intrinsics"] is None
    # ... and so does the precision: bf16 detections are another entry
    assert cache.find(model_file, video, 1, None, True) is None
    cache.store(model_file, video, 1, rec, None, True)
    assert cache.find(model_file, video, 1, None, True).meta["precision"] == "bf16"
    assert cache.find(model_file, video, 1).meta["precision"] == "fp32"
    model_file.write_bytes(b"other weights")
    assert cache_mod.DetectionCache(tmp_path / "cache").find(model_file, video, 1) is None


def test_video_benchmark_exits_cleanly_without_the_annotations(tmp_path, capsys) -> None:
    bench = _module("bench_video_real")
    assert bench.main(["--annotations", str(tmp_path / "absent.json")]) == 0
    assert "absent" in capsys.readouterr().out


def test_the_floor_recorded_is_the_lowest_score_kept(clip, tmp_path) -> None:
    """A model whose own threshold is under the run's keeps those scores too: the entry replays lower floors."""
    cache_mod = _module("detection_cache")
    video, gt = clip
    model_file = tmp_path / "model.pt"
    model_file.write_bytes(b"weights")
    oracle = Oracle(gt)
    oracle.config = SimpleNamespace(score_threshold=0.05)  # type: ignore[attr-defined]
    rec = cache_mod.Recorder(oracle, None)
    cfg = RunConfig(formats=(), video_score=None, person_mask=False, end=4)
    analyze(video, None, cfg, progress=False, detector=rec.detector)
    cache = cache_mod.DetectionCache(tmp_path / "cache")
    cache.store(model_file, video, 1, rec)
    entry = cache.find(model_file, video, 1)
    assert entry is not None and entry.meta["score_floor"] == 0.05
    replay = cache_mod.Replay(entry)
    assert analyze(video, None, replace(cfg, score_threshold=0.2), progress=False, detector=replay.detector)


def test_a_mirrored_entry_is_the_detections_of_the_flipped_frame() -> None:
    cache_mod = _module("detection_cache")
    from arti3d.geometry.masks import mask_to_rle

    width, height = 40, 30
    mask = np.zeros((height, width), dtype=bool)
    mask[5:20, 3:12] = True  # columns 3-11: box (2.5, 4.5, 11.5, 19.5) in continuous pixels
    t = math.radians(30.0)
    det = FrameDetection(frame_index=0, box_xyxy_px=(2.5, 4.5, 11.5, 19.5), score=0.5, kind="rotation",
                         mask=mask_to_rle(mask), plane_normal=(0.3, -0.2, 0.93), plane_offset_m=1.5,
                         rotation_axis=(math.sin(t), math.cos(t), 4.0), translation_axis=(math.sin(t), math.cos(t)))
    person = np.zeros((height, width), dtype=bool)
    person[:, :5] = True
    entry = cache_mod.CachedDetections(meta={"shape": [height, width], "intrinsics": None},
                                       detections={0: [det]}, occluders={0: person})
    (m,) = cache_mod.mirrored_entry(entry).detections[0]
    assert m.box_xyxy_px == (27.5, 4.5, 36.5, 19.5)  # u -> 39 - u
    assert np.array_equal(m.mask.decode(), mask[:, ::-1])
    assert m.plane_normal == (-0.3, -0.2, 0.93) and m.plane_offset_m == 1.5 and m.score == 0.5
    assert np.array_equal(cache_mod.mirrored_entry(entry).occluders[0], person[:, ::-1])

    def foot_and_direction(d: FrameDetection) -> tuple[np.ndarray, np.ndarray]:
        # the axis line x . (cos t, sin t) = p relative to the box centre: foot point and direction
        s, c, p = d.rotation_axis
        centre = np.array([(d.box_xyxy_px[0] + d.box_xyxy_px[2]) / 2, (d.box_xyxy_px[1] + d.box_xyxy_px[3]) / 2])
        return centre + p * np.array([c, s]), np.array([-s, c])

    (f0, d0), (f1, d1) = foot_and_direction(det), foot_and_direction(m)
    assert np.allclose(f1, [width - 1 - f0[0], f0[1]])  # the mirrored line is the line mirrored
    assert abs(abs(float(np.dot(d1, [-d0[0], d0[1]]))) - 1.0) < 1e-12
    assert cache_mod.mirrored_entry(cache_mod.mirrored_entry(entry)).detections[0] == [det]  # an involution
    with pytest.raises(cache_mod.CacheMismatch, match="intrinsics"):
        cache_mod.mirrored_entry(cache_mod.CachedDetections(meta={"shape": [height, width], "intrinsics": [1, 1, 0, 0]},
                                                            detections={}, occluders=None))
