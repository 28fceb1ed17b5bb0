"""Training: dataset readers, augmentation consistency, the tiny-overfit test, checkpoints/resume, config, CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from arti3d.cli.main import main
from arti3d.detect import PRESETS, Detector
from arti3d.errors import InputError, SchemaError
from arti3d.train import AugmentConfig, DataConfig, StageConfig, TrainConfig, load_train_config, train
from arti3d.train.augment import make_example
from arti3d.train.data import load_sample_extras, read_cached_set
from arti3d.train.loop import CHECKPOINT
from tests.train.toydata import write_toy_dataset

TINY = {"input_max_size_px": [128, 96], "rpn_pre_nms_top_n_train": 200, "rpn_post_nms_top_n_train": 100,
        "roi_batch_size_per_image": 64}


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return write_toy_dataset(tmp_path_factory.mktemp("toy"), num_images=4, width=128, height=96)


def _cfg(toy, out, steps, **kw) -> TrainConfig:
    base = {"data": DataConfig(train_json=str(toy)), "out_dir": str(out), "detector": TINY, "batch_size": 2,
            "stages": (StageConfig(name="joint", steps=steps, lr=2e-3),), "warmup_steps": 3, "log_every": 5,
            "checkpoint_every": 3, "augment": AugmentConfig(hflip_prob=0.0, scale_min=1.0, color=0.0)}
    base.update(kw)
    return TrainConfig(**base)


def test_read_cached_set_and_extras(toy):
    samples = read_cached_set(toy)
    assert len(samples) == 4
    s = samples[0]
    assert s.image_path.is_file() and s.frame_index == 5 and s.clip_dir is not None
    (ann,) = s.annotations
    assert ann.label == 1 and ann.rot_axis is not None and ann.tran_axis is None
    assert ann.normal == pytest.approx((0.0, 0.0, 1.0))
    masks, depth = load_sample_extras(s, 96, 128)
    assert masks[0] is not None and masks[0].sum() > 100
    assert depth is not None and depth.shape == (96, 128) and float(depth[masks[0]].mean()) == pytest.approx(2.0)


def test_official_records_merge_and_ignore_their_normals(tmp_path, toy):
    data = json.loads(toy.read_text())
    rec = dict(data["data"][0])
    second = dict(rec, annotations=[{"bbox": [1, 2, 30, 40], "bbox_mode": 0, "category_id": 1, "rot_axis": None,
                                     "tran_axis": [5, 5, 20, 5], "normal": [0.1, 0.2, 0.3]}])
    path = tmp_path / "cached_set_x.json"
    image = toy.parent / rec["file_name"]
    rec["file_name"] = str(image)
    second["file_name"] = str(image)
    path.write_text(json.dumps({"data": [rec, second, {"file_name": "neg.jpg", "annotations": []}]}))
    samples = read_cached_set(path, keep_negatives=False)
    assert len(samples) == 1 and len(samples[0].annotations) == 2
    assert samples[0].annotations[1].normal is None  # no plane_offset_m: the authors' own convention, ignored
    assert samples[0].annotations[1].tran_axis is not None
    path.write_text(json.dumps({"data": [{"file_name": "a.jpg", "annotations": [{"bbox": [1, 2]}]}]}))
    with pytest.raises(SchemaError, match=r"data\[0\]\.annotations\[0\]"):
        read_cached_set(path)
    with pytest.raises(InputError, match="no such file"):
        read_cached_set(tmp_path / "missing.json")


def _line_points(rot, box):
    s, c, q = (float(x) for x in rot[:3])
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    foot = np.array([cx + 100 * q * c, cy + 100 * q * s])
    return foot, np.array([-s, c])


def test_flip_mirrors_every_label(toy):
    (sample,) = [s for s in read_cached_set(toy) if s.annotations[0].label == 1][:1]
    cfg = dataclasses.replace(PRESETS["lite"], input_max_size_px=(320, 240))
    rng = np.random.default_rng(0)
    im_a, ta = make_example(sample, cfg, None, rng)
    im_b, tb = make_example(sample, cfg, AugmentConfig(hflip_prob=1.0, scale_min=1.0, color=0.0), rng)
    w = im_a.shape[2]
    assert w == 320
    torch.testing.assert_close(im_b, im_a.flip(2))
    torch.testing.assert_close(tb["masks"], ta["masks"].flip(2))
    torch.testing.assert_close(tb["depth"], ta["depth"].flip(1))
    torch.testing.assert_close(tb["boxes"][0], torch.tensor([w - ta["boxes"][0, 2], ta["boxes"][0, 1],
                                                             w - ta["boxes"][0, 0], ta["boxes"][0, 3]]))
    torch.testing.assert_close(tb["normals"][0], ta["normals"][0] * torch.tensor([-1.0, 1.0, 1.0]))
    foot_a, dir_a = _line_points(ta["rot_axis"][0], ta["boxes"][0].tolist())
    foot_b, dir_b = _line_points(tb["rot_axis"][0], tb["boxes"][0].tolist())
    mirrored = np.array([w - foot_a[0], foot_a[1]])
    # the mirrored foot point lies on the flipped line, and the directions are mirror images
    off = mirrored - foot_b
    assert abs(dir_b[0] * off[1] - dir_b[1] * off[0]) < 1e-3
    assert abs(abs(np.dot(dir_b, [-dir_a[0], dir_a[1]])) - 1) < 1e-6


def test_scale_keeps_the_axis_on_the_same_pixels(toy):
    sample = [s for s in read_cached_set(toy) if s.annotations[0].label == 1][0]
    rng = np.random.default_rng(1)
    big = dataclasses.replace(PRESETS["lite"], input_max_size_px=(320, 240))
    small = dataclasses.replace(PRESETS["lite"], input_max_size_px=(160, 120))
    _, tb = make_example(sample, big, None, rng)
    _, ts = make_example(sample, small, None, rng)
    assert float(tb["rot_axis"][0, 2]) == pytest.approx(2 * float(ts["rot_axis"][0, 2]), rel=1e-5)
    torch.testing.assert_close(tb["rot_axis"][0, :2], ts["rot_axis"][0, :2])


def test_tiny_overfit_loss_falls_by_80_percent(toy, tmp_path):
    """In fp32: on a CPU with native bf16 the default autocast's rounding left it at 77 % after 25 steps, so the
    test would measure the CPU it runs on rather than the optimisation."""
    losses = []
    two = DataConfig(train_json=str(toy), max_images=2)
    train(_cfg(toy, tmp_path, 25, data=two, batch_size=1, checkpoint_every=1000, bf16=False), progress=False,
          on_step=lambda step, values: losses.append(values["total"]))
    first, last = np.mean(losses[:3]), np.mean(losses[-3:])
    assert last < 0.2 * first, (first, last)


def test_resume_continues_exactly(toy, tmp_path):
    straight = train(_cfg(toy, tmp_path / "a", 4, checkpoint_every=2), progress=False)
    part = _cfg(toy, tmp_path / "b", 4, checkpoint_every=2)
    # stop after 2 steps by running a 2-step copy of the stage, then resume the 4-step run from its checkpoint
    train(dataclasses.replace(part, stages=(dataclasses.replace(part.stages[0], steps=2),)), progress=False)
    ckpt = torch.load(tmp_path / "b" / CHECKPOINT, weights_only=True)
    ckpt["stage"], ckpt["step"] = 0, 2
    torch.save(ckpt, tmp_path / "b" / CHECKPOINT)
    resumed = train(part, progress=False)
    a = torch.load(straight.weights_path, weights_only=True)["model"]
    b = torch.load(resumed.weights_path, weights_only=True)["model"]
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=key)


def test_staged_freezes_the_detector(toy, tmp_path):
    stages = (StageConfig(name="box", steps=1, tasks=("rpn", "box")),
              StageConfig(name="axis", steps=1, tasks=("axis",),
                          freeze=("backbone", "rpn", "roi_heads.box_head", "roi_heads.box_predictor")))
    first = train(_cfg(toy, tmp_path / "s1", 1, stages=stages[:1]), progress=False)
    before = torch.load(first.weights_path, weights_only=True)["model"]
    both = train(_cfg(toy, tmp_path / "s1", 2, stages=stages), progress=False)  # resumes into stage 2
    after = torch.load(both.weights_path, weights_only=True)["model"]
    for key in before:
        if key.startswith(("backbone.", "rpn.", "roi_heads.box_")):
            assert torch.equal(before[key], after[key]), key
    changed = [k for k in before if k.startswith("roi_heads.axis_head.") and not torch.equal(before[k], after[k])]
    assert changed


def test_config_file_and_cli(toy, tmp_path):
    cfg_path = tmp_path / "train.toml"
    cfg_path.write_text(f"""
out_dir = "run"
batch_size = 1
checkpoint_every = 1
half_weights = true
stages = "staged"
[detector]
input_max_size_px = [128, 96]
[data]
train_json = "{toy}"
""")
    cfg = load_train_config(cfg_path)
    assert cfg.out_dir == str(tmp_path / "run") and [s.name for s in cfg.stages] == ["box", "axis", "plane"]
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"out_dir": "run2", "detector": TINY, "data": {"train_json": str(toy)},
                                 "stages": [{"name": "joint", "steps": 1}], "batch_size": 1}))
    assert main(["train", "--config", str(short), "--no-progress"]) == 0
    det = Detector.load(tmp_path / "run2" / "model.pt")
    assert det([np.zeros((96, 128, 3), np.uint8)])  # runs; a list per frame
    bad = tmp_path / "bad.toml"
    bad.write_text('out_dir = "x"\nbatch_sise = 2\n[data]\ntrain_json = "a.json"\n')
    with pytest.raises(InputError, match=r"unknown key 'batch_sise'; did you mean \['batch_size'\]"):
        load_train_config(bad)
    assert math.isfinite(cfg.weight_decay)
