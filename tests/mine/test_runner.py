"""The mining run: decisions in the manifest, resumability, failures recorded, processes, dask, real videos."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from arti3d.cli.main import main
from arti3d.mine.clips import ClipConfig
from arti3d.mine.hands import HandConfig
from arti3d.mine.manifest import Manifest
from arti3d.mine.runner import MineConfig, assign_video_ids, run_mining
from tests.io.media import write_video
from tests.mine.scenes import CountBrightSpots, noisy, static_video, texture, write_cut_and_pan

FAST = MineConfig(clips=ClipConfig(max_side_px=160, write_video=False))


def _hand_video(path: Path, rng: np.random.Generator, seconds: float = 4.0) -> Path:
    """A static shot with a white patch (the fake counter's 'hand') from 1 s on."""
    scene = texture(rng, 120, 160)
    frames = []
    for i in range(round(seconds * 30)):
        rgb = noisy(rng, scene)
        if i >= 30:
            cv2.rectangle(rgb, (100, 80), (130, 110), (255, 255, 255), -1)
        frames.append(rgb)
    return write_video(path, frames, fps=30, codec="libx264")


def test_run_records_every_decision_and_resumes(tmp_path: Path, rng: np.random.Generator) -> None:
    videos = [_hand_video(tmp_path / "hands.mp4", rng), static_video(tmp_path / "nohands.mp4", rng, 4.0),
              write_cut_and_pan(tmp_path / "cutpan.mp4", rng)]
    broken = tmp_path / "broken.mp4"
    broken.write_text("not a video\n")
    out = tmp_path / "out"
    summary = run_mining([*videos, broken], out, FAST, workers=1, hand_counter=CountBrightSpots(), progress=False)
    status = {v.video_id: v for v in summary.videos}
    assert status["hands"].status == "done" and status["hands"].clips_written == 1
    assert status["nohands"].status == "done" and status["nohands"].clips_written == 0
    assert status["broken"].status == "failed" and "broken.mp4: not a video" in status["broken"].error
    manifest = Manifest.in_folder(out)
    shots = manifest.current("shot")
    reasons = {(s["video_id"], s["decision"], s["reason"].split(":")[0].split(" (")[0]) for s in shots}
    assert ("hands", "kept", "hands in 3 of 4 frames sampled every 1 s") in reasons
    assert ("nohands", "dropped", "no hands") in reasons
    assert ("cutpan", "dropped", "shorter than one 3 s clip") in reasons  # the 2 s shots
    assert ("cutpan", "dropped", "shorter than 1 s") in reasons  # the pan's fragments
    (clip,) = manifest.written_clips().values()
    assert clip["clip_id"] == "hands_0_0" and len(clip["keyframes"]) == 9
    assert all((out / k).is_file() for k in clip["keyframes"]) and (out / clip["mosaic"]).is_file()
    assert manifest.completed()["hands"]["info"]["fps"] == pytest.approx(30.0)
    # Rerun: complete videos are skipped, the broken one is tried again (and recorded again).
    lines = len(manifest.path.read_text().splitlines())
    again = run_mining([*videos, broken], out, FAST, workers=1, hand_counter=CountBrightSpots(), progress=False)
    assert [v.status for v in again.videos] == ["skipped", "skipped", "skipped", "failed"]
    assert len(manifest.path.read_text().splitlines()) == lines + 1
    assert set(manifest.failed()) == {"broken"}


def test_category_hook_drops_clips(tmp_path: Path, rng: np.random.Generator) -> None:
    video = _hand_video(tmp_path / "v.mp4", rng)
    summary = run_mining([video], tmp_path / "out", FAST, workers=1, hand_counter=CountBrightSpots(),
                         category_scorer=lambda frames: 0.1 if len(frames) == 9 else 1.0, progress=False)
    assert summary.videos[0].clips_written == 0
    (clip,) = Manifest.in_folder(tmp_path / "out").current("clip")
    assert clip["decision"] == "dropped" and clip["reason"] == "category score 0.100 < 0.3"


def test_hand_filter_off_needs_no_counter(tmp_path: Path, rng: np.random.Generator) -> None:
    config = MineConfig(hands=HandConfig(enabled=False), clips=ClipConfig(max_side_px=160, write_video=False))
    summary = run_mining([write_cut_and_pan(tmp_path / "v.mp4", rng)], tmp_path / "out", config, workers=1,
                         progress=False)
    assert summary.videos[0].shots_kept == 0  # shots of 2 s: shorter than a clip
    shots = Manifest.in_folder(tmp_path / "out").current("shot")
    assert {s["reason"].split(" (")[0] for s in shots if s["usable"]} == {"shorter than one 3 s clip"}


def test_process_pool(tmp_path: Path, rng: np.random.Generator) -> None:
    videos = [_hand_video(tmp_path / f"v{i}.mp4", rng, seconds=3.4) for i in range(2)]
    summary = run_mining(videos, tmp_path / "out", FAST, workers=2, hand_counter=CountBrightSpots(), progress=False)
    assert [(v.status, v.clips_written) for v in summary.videos] == [("done", 1), ("done", 1)]


def test_dask_local_cluster(tmp_path: Path, rng: np.random.Generator) -> None:
    distributed = pytest.importorskip("distributed")
    videos = [_hand_video(tmp_path / "d0.mp4", rng, seconds=3.4), tmp_path / "missing.mp4"]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        summary = run_mining(videos, tmp_path / "out", FAST, scheduler=cluster.scheduler_address,
                             hand_counter=CountBrightSpots(), progress=False)
    assert [v.status for v in summary.videos] == ["done", "failed"]
    assert summary.videos[0].clips_written == 1 and "no such file" in summary.videos[1].error


def test_video_ids_are_unique(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    ids = assign_video_ids([tmp_path / "a" / "x y.mp4", tmp_path / "b" / "x y.mp4", tmp_path / "z.avi"])
    assert len(set(ids.values())) == 3 and ids[tmp_path / "z.avi"] == "z"
    assert all(v.startswith("x-y-") for k, v in ids.items() if k.name == "x y.mp4")


def test_cli_mine_and_import(tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]) -> None:
    video = _hand_video(tmp_path / "cli.mp4", rng)
    out = tmp_path / "out"
    assert main(["mine", str(video), "-o", str(out), "--no-hands", "--workers", "1", "--clip-size", "160",
                 "--no-clip-video", "--shots"]) == 0
    printed = capsys.readouterr().out
    assert "cli" in printed and "manifest:" in printed
    assert "kept: hand filter off" in printed  # the --shots table
    annotations = tmp_path / "ann.json"
    annotations.write_text(json.dumps([{"clip_id": "cli_0_0", "articulated": True, "boxes": [
        {"box": [0.4, 0.4, 0.6, 0.6], "type": "rotation", "axis": [0.45, 0.35, 0.45, 0.65]}]}]))
    assert main(["mine", "-o", str(out), "--annotations", str(annotations)]) == 0
    sets = [json.loads((out / f"cached_set_{s}.json").read_text())["data"] for s in ("train", "val", "test")]
    (record,) = [r for data in sets for r in data]
    assert record["file_name"] == "keyframes/cli_0_0_45.jpg" and record["annotations"][0]["rot_axis"] is not None
    assert main(["mine", "-o", str(out)]) == 2  # no videos: a one-line error


@pytest.fixture
def mediapipe_hands() -> None:
    pytest.importorskip("mediapipe.python.solutions", reason="mediapipe (the 'person' extra) is not installed")


def test_real_videos_with_mediapipe_hands(shared_data: Path, tmp_path: Path, mediapipe_hands: None) -> None:
    # rbo_laptop01: a hand closes a laptop lid (kept); rbo_ikeasmall01: a drawer pulled with a stick, no hand.
    videos = [shared_data / "video" / "rbo_laptop01.avi", shared_data / "video" / "rbo_ikeasmall01.avi"]
    summary = run_mining(videos, tmp_path / "out", FAST, workers=1, progress=False)
    laptop, drawer = summary.videos
    assert laptop.status == "done" and laptop.shots_kept == 1 and laptop.clips_written == 2
    assert drawer.status == "done" and drawer.shots_kept == 0
    shots = Manifest.in_folder(tmp_path / "out").current("shot")
    assert any(s["video_id"] == "rbo_ikeasmall01" and s["reason"].startswith("no hands") for s in shots)
