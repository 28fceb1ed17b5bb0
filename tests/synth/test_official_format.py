"""The official cached_set files, negatives, distractors, the video and determinism (also across processes)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jsonschema
import numpy as np
import pytest

from arti3d.datasets.cached_set import cached_set_schema
from arti3d.results import VideoResult
from arti3d.synth import generate_clip
from arti3d.synth.clip import simulate_clip
from arti3d.synth.shapes import LABEL_DISTRACTOR

from .conftest import small_config

_INT_AXIS = {"oneOf": [{"type": "null"}, {"type": "array", "items": {"type": "integer"}}]}
#: What our synthetic files add to the packaged schema: key-frame names, one part per record, integer axes
#: and the 3D fields on every annotation.
SYNTH_EXTRAS = {
    "properties": {"data": {"items": {
        "properties": {
            "file_name": {"pattern": r"^keyframes/.+_\d+_\d+_\d+\.jpg$"},
            "annotations": {"maxItems": 1, "items": {
                "required": ["normal", "plane_offset_m"],
                "properties": {"bbox_mode": {"const": 0}, "rot_axis": _INT_AXIS, "tran_axis": _INT_AXIS},
            }},
        },
    }}},
}


@pytest.mark.parametrize("split", ["train", "val", "test"])
def test_cached_set_follows_official_layout(synth_dir, split):
    root, _ = synth_dir
    doc = json.loads((root / f"cached_set_{split}.json").read_text())
    jsonschema.validate(doc, cached_set_schema())
    jsonschema.validate(doc, SYNTH_EXTRAS)
    data = doc["data"]
    assert [r["image_id"] for r in data] == list(range(len(data)))
    labelled = [bool(r["annotations"]) for r in data]
    assert labelled == sorted(labelled, reverse=True), "positives must come first"
    for rec in data:
        assert (root / rec["file_name"]).is_file()
        for ann in rec["annotations"]:
            x1, y1, x2, y2 = ann["bbox"]
            assert 0 <= x1 < x2 <= rec["width"] and 0 <= y1 < y2 <= rec["height"]
            assert (ann["rot_axis"] is None) or ann["category_id"] == 0
            assert (ann["tran_axis"] is None) or ann["category_id"] == 1
            assert abs(np.linalg.norm(ann["normal"]) - 1.0) < 1e-9


def test_cached_set_annotation_matches_gt_json(synth_dir):
    root, clips = synth_dir
    data = json.loads((root / "cached_set_train.json").read_text())["data"]
    clip = clips["cabinet"]
    for rec in (r for r in data if clip.folder.name in r["file_name"]):
        k = int(rec["file_name"].rsplit("_", 1)[1].split(".")[0])
        det = clip.result.detections[k][0]
        ann = rec["annotations"][0]
        assert tuple(ann["bbox"]) == det.box_xyxy_px
        assert tuple(ann["normal"]) == det.plane_normal and ann["plane_offset_m"] == det.plane_offset_m
        assert ann["segmentation"] == det.mask.to_dict()


def test_negative_clip_has_no_labels(synth_dir):
    root, clips = synth_dir
    clip = clips["negative"]
    res = clip.result
    assert all(len(frame) == 0 for frame in res.detections)
    assert res.tracks == () and res.articulations == ()
    assert res.config["positive"] is False
    assert not clip.extra["visible"].any() and not clip.extra["amodal"].any()
    data = json.loads((root / "cached_set_test.json").read_text())["data"]
    recs = [r for r in data if clip.folder.name in r["file_name"]]
    assert len(recs) == 2 and all(r["annotations"] == [] for r in recs)


@pytest.mark.parametrize(("categories", "seed"), [(("cabinet",), 11), (("drawer",), 14)])
def test_closed_distractors_are_visible_but_not_labelled(categories, seed):
    clip = simulate_clip(small_config(categories, 0.0), seed)
    seen = clip.label_pixels[:, LABEL_DISTRACTOR]
    assert seen.min() > 0, "closed distractor fronts are in view in every frame"
    face = clip.label_pixels[np.arange(len(seen)), clip.face_label]
    assert np.array_equal(clip.visible.sum(axis=(1, 2)), face), "only the moving face is labelled"
    assert not np.any(clip.visible & ~clip.amodal)


def test_video_decodes_with_all_frames(synth_dir):
    import av

    _, clips = synth_dir
    clip = clips["drawer"]
    with av.open(str(clip.folder / "clip.mp4")) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 12 and frames[0].shape == (120, 160, 3)
    jpg = (clip.folder / "frames" / "000000.jpg").read_bytes()
    assert jpg[:2] == b"\xff\xd8"


def test_same_seed_gives_same_bytes(tmp_path, synth_dir):
    _, clips = synth_dir
    config = small_config(("drawer",), 0.0)
    a = generate_clip(config, 14, tmp_path / "a", clip_id="t0000000003_00003_0", split="test")
    assert (a.path / "gt.json").read_bytes() == (clips["drawer"].folder / "gt.json").read_bytes()
    b = generate_clip(config, 15, tmp_path / "b", clip_id="t0000000003_00003_0", split="test")
    assert (b.path / "gt.json").read_bytes() != (a.path / "gt.json").read_bytes()
    assert VideoResult.load(a.path / "gt.json").config["seed"] == 14


def test_keyframes_only_mode_writes_aligned_records(tmp_path):
    from dataclasses import replace

    config = replace(small_config(("cabinet",), 0.0), render_frames="keyframes", depth_frames="keyframes")
    summary = generate_clip(config, 11, tmp_path, clip_id="t0000000009_00009_0")
    res = VideoResult.load(summary.path / "gt.json")
    assert res.video.frame_indices == config.keyframes == (3, 9)
    assert [frame[0].frame_index for frame in res.detections] == [3, 9]
    assert res.articulations[0].frames == (3, 9)
    assert not (summary.path / "clip.mp4").exists()
    assert sorted(p.name for p in (summary.path / "frames").iterdir()) == ["000003.jpg", "000009.jpg"]
    with np.load(summary.path / "extra.npz") as data:
        assert data["depth_m"].shape == (2, 120, 160) and data["visible"].shape == (2, 120, 160)
        assert data["frame_indices"].tolist() == [3, 9]
    # Same seed: the key frames' ground truth equals the one of the full render.
    full = VideoResult.load(generate_clip(replace(config, render_frames="all"), 11, tmp_path / "full").path /
                            "gt.json")
    for pos, f in enumerate(res.video.frame_indices):
        assert res.detections[pos][0] == full.detections[f][0]


@pytest.mark.parametrize("category", ["door", "refrigerator", "dishwasher", "microwave", "washing_machine", "box"])
def test_every_category_generates(category):
    from dataclasses import replace

    config = replace(small_config((category,), 0.0), num_frames=8, keyframe_step=4)
    clip = simulate_clip(config, 3)
    assert clip.positive and clip.part.category == category
    assert clip.visible.any(axis=(1, 2)).all()


def test_dataset_is_identical_with_one_or_two_processes(tmp_path):
    from dataclasses import replace

    from arti3d.synth import generate_dataset

    config = replace(small_config(("drawer", "oven"), 0.5), num_frames=6, keyframe_step=6, write_video=False)
    one = generate_dataset(config, tmp_path / "one", 3, seed=9, workers=1, progress=False)
    two = generate_dataset(config, tmp_path / "two", 3, seed=9, workers=2, progress=False)
    for a, b in zip(one, two, strict=True):
        assert a.clip_id == b.clip_id and a.split == b.split
        assert (a.path / "gt.json").read_bytes() == (b.path / "gt.json").read_bytes()
    for split in ("train", "val", "test"):
        da = json.loads((tmp_path / "one" / f"cached_set_{split}.json").read_text())["data"]
        db = json.loads((tmp_path / "two" / f"cached_set_{split}.json").read_text())["data"]
        assert da == db


def test_user_texture_folder_is_used(tmp_path):
    from dataclasses import replace

    import cv2

    folder = tmp_path / "tex"
    folder.mkdir()
    pattern = (np.indices((64, 64)).sum(axis=0) % 16 < 8).astype(np.uint8) * 255
    cv2.imwrite(str(folder / "stripes.png"), np.dstack([pattern, 255 - pattern, pattern]))
    config = replace(small_config(("cabinet",), 0.0), textures_dir=str(folder), num_frames=4, keyframe_step=4)
    used = [simulate_clip(config, seed).plan["textures"] for seed in range(4)]
    assert any(t["name"] == str(folder / "stripes.png") for names in used for t in names)


def test_bad_texture_folder_is_an_input_error(tmp_path):
    from dataclasses import replace

    from arti3d.errors import InputError

    with pytest.raises(InputError, match="not a folder"):
        simulate_clip(replace(small_config(("cabinet",), 0.0), textures_dir=str(tmp_path / "missing")), 1)


def _synth_in_new_process(out, env_changes):
    env = {k: v for k, v in os.environ.items() if k != "SOURCE_DATE_EPOCH"} | env_changes
    args = ["synth", "--out", str(out), "--clips", "2", "--seed", "3", "--frames", "6", "--size", "96x72",
            "--no-video", "--negatives", "0.5"]
    code = "import sys; from arti3d.cli.main import main; sys.exit(main(sys.argv[1:]))"
    subprocess.run([sys.executable, "-c", code, *args], env=env, check=True, capture_output=True, timeout=300)
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*.json"))}


def test_same_seed_gives_same_bytes_in_two_processes(tmp_path):
    first = _synth_in_new_process(tmp_path / "a", {})
    second = _synth_in_new_process(tmp_path / "b", {})
    assert {"cached_set_train.json", "cached_set_val.json", "cached_set_test.json"} <= first.keys()
    assert first == second  # cached_set_*.json (date_created included) and every gt.json
    info = json.loads(first["cached_set_train.json"])["info"]
    assert info["date_created"] == "01/01/1970 00:00:00"


def test_source_date_epoch_sets_date_created(tmp_path, monkeypatch):
    from arti3d.synth.writer import write_cached_sets

    summary = generate_clip(small_config(("drawer",), 0.0), 14, tmp_path, clip_id="t0000000003_00003_0")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1767225600")
    write_cached_sets(tmp_path, [summary])
    assert json.loads((tmp_path / "cached_set_train.json").read_text())["info"]["date_created"] == \
        "01/01/2026 00:00:00"
