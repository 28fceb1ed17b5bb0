"""Data-parallel training under torchrun: 2 CPU processes (gloo) on the toy dataset."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from arti3d.detect.weights import read_weights
from arti3d.errors import InputError
from arti3d.train.distributed import World, world_from_env
from tests.train.toydata import write_toy_dataset


def test_world_from_env(monkeypatch):
    for key in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(key, raising=False)
    assert world_from_env() == World()
    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("RANK", "3")
    monkeypatch.setenv("LOCAL_RANK", "1")
    world = world_from_env()
    assert (world.rank, world.size, world.local_rank, world.is_main, world.distributed) == (3, 4, 1, False, True)
    monkeypatch.setenv("RANK", "4")
    with pytest.raises(InputError, match="inconsistent torchrun environment"):
        world_from_env()


def test_torchrun_two_cpu_processes_train_one_model(tmp_path):
    toy = write_toy_dataset(tmp_path / "toy", num_images=4, width=128, height=96)
    config = {"data": {"train_json": str(toy)}, "out_dir": str(tmp_path / "run"), "preset": "lite",
              "detector": {"input_max_size_px": [128, 96], "rpn_pre_nms_top_n_train": 100,
                           "rpn_post_nms_top_n_train": 50, "roi_batch_size_per_image": 32},
              "batch_size": 1, "num_threads": 1, "warmup_steps": 1, "checkpoint_every": 2, "log_every": 1,
              "stages": [{"name": "joint", "steps": 3, "lr": 1e-3}],
              "augment": {"hflip_prob": 0.0, "scale_min": 1.0, "color": 0.0}}
    path = tmp_path / "ddp.json"
    path.write_text(json.dumps(config))
    arti3d = shutil.which("arti3d", path=str(Path(sys.executable).parent))
    assert arti3d is not None
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                           "--no-python", arti3d, "-v", "train", "--config", str(path), "--no-progress"],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = proc.stdout + proc.stderr
    assert "process 1 of 2" in log and "process 2 of 2" in log
    assert log.count("trained 3 steps") == 2  # both processes finish; only rank 0 wrote the files
    payload = read_weights(tmp_path / "run" / "model.pt")
    assert payload["meta"]["processes"] == 2
    ckpt = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)
    assert (ckpt["stage"], ckpt["step"]) == (1, 0)
