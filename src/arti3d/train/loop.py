"""The staged / joint training loop: seeded, resumable, CPU or CUDA, bf16 autocast, tqdm with loss readout.

Every random choice of step k (which images, augmentation, torchvision's proposal sampling) is drawn from
generators seeded with (seed, global step k), so a run resumed from a checkpoint continues exactly as an
uninterrupted one would. Checkpoints (``checkpoint.pt``: model, optimiser, stage, step, config) are
written atomically every ``checkpoint_every`` steps and at the end of each stage; the final weights go to
``model.pt`` in the :mod:`arti3d.detect.weights` format.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from arti3d.detect.config import PRESETS, DetectorConfig, renamed_keys
from arti3d.detect.model import ArtiRCNN, build_model
from arti3d.detect.precision import cpu_runs_bf16
from arti3d.detect.weights import load_model, save_weights
from arti3d.errors import InputError
from arti3d.io.atomic import atomic_write
from arti3d.train.augment import make_example
from arti3d.train.config import StageConfig, TrainConfig
from arti3d.train.data import Sample, read_cached_set
from arti3d.train.distributed import SINGLE, World, barrier, device_for, process_group, world_from_env, wrap_model
from arti3d.train.doordetect import doordetect_samples
from arti3d.train.pretrained import PretrainedSource, check_pretrained_fits, load_pretrained_backbone

__all__ = ["TrainResult", "detector_config", "train"]

_LOG = logging.getLogger(__name__)
CHECKPOINT = "checkpoint.pt"
FINAL = "model.pt"


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainResult:
    """What a finished run produced."""

    weights_path: Path
    steps: int
    wall_s: float
    losses: tuple[dict[str, float], ...]
    """Mean losses of each stage's first and last 10 % of steps: (first, last) per stage, flattened."""


def detector_config(cfg: TrainConfig) -> DetectorConfig:
    """The preset of ``cfg`` with its overrides applied."""
    if cfg.preset not in PRESETS:
        raise InputError(f"preset must be one of {sorted(PRESETS)}. Got {cfg.preset!r}")
    try:
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                  for k, v in renamed_keys(cfg.detector).items()}  # old key names still read
        return dataclasses.replace(PRESETS[cfg.preset], **values)
    except (TypeError, ValueError) as exc:
        raise InputError(f"detector overrides: {exc}") from exc


def _apply_freeze(model: nn.Module, stage: StageConfig) -> None:
    names = dict(model.named_modules())
    for p in model.parameters():
        p.requires_grad_(True)
    for dotted in stage.freeze:
        if dotted not in names:
            raise InputError(f"stage {stage.name!r}: freeze names an unknown module {dotted!r}")
        for p in names[dotted].parameters():
            p.requires_grad_(False)


def _set_train_mode(model: nn.Module, stage: StageConfig) -> None:
    model.train()
    names = dict(model.named_modules())
    for dotted in stage.freeze:
        names[dotted].eval()


def _optimizer(model: nn.Module, cfg: TrainConfig, lr: float) -> torch.optim.Optimizer:
    decay: list[nn.Parameter] = []
    no_decay: list[nn.Parameter] = []
    for name, p in model.named_parameters():
        if p.requires_grad:
            (no_decay if p.ndim <= 1 and not name.endswith("bias") else decay).append(p)
    groups = [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(groups, lr=lr, momentum=0.9)
    return torch.optim.AdamW(groups, lr=lr)


def _lr_at(step: int, stage: StageConfig, warmup: int) -> float:
    if step < warmup:
        return stage.lr * (0.001 + 0.999 * step / max(warmup, 1))
    progress = (step - warmup) / max(stage.steps - warmup, 1)
    return stage.lr * (0.1 + 0.45 * (1.0 + math.cos(math.pi * min(progress, 1.0))))


def _save_checkpoint(path: Path, model: nn.Module, opt: torch.optim.Optimizer, stage_idx: int, step: int,
                     cfg: TrainConfig) -> None:
    payload = {"model": model.state_dict(), "optimizer": opt.state_dict(), "stage": stage_idx, "step": step,
               "config": dataclasses.asdict(cfg)}
    with atomic_write(path) as tmp:
        torch.save(payload, tmp)


def _autocast(device: torch.device, enabled: bool) -> contextlib.AbstractContextManager[object]:
    if not enabled or (device.type == "cpu" and not cpu_runs_bf16()):  # emulated bf16 is ~10x slower than fp32
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def _batch(samples: Sequence[Sample], cfg: TrainConfig, dcfg: DetectorConfig, global_step: int,
           device: torch.device, real: Sequence[Sample] = (), world: World = SINGLE,
           ) -> tuple[list[torch.Tensor], list[dict[str, torch.Tensor]]]:
    rng = np.random.default_rng([cfg.seed, global_step, world.rank] if world.distributed else [cfg.seed, global_step])
    picks = rng.integers(0, len(samples), size=cfg.batch_size)
    chosen = [samples[int(i)] for i in picks]
    if real:
        from_real = rng.random(cfg.batch_size) < cfg.data.real_fraction
        real_picks = rng.integers(0, len(real), size=cfg.batch_size)
        chosen = [real[int(j)] if r else s for s, r, j in zip(chosen, from_real, real_picks, strict=True)]
    images, targets = [], []
    for sample in chosen:
        im, tgt = make_example(sample, dcfg, cfg.augment, rng)
        images.append(im.to(device))
        targets.append({k: v.to(device) for k, v in tgt.items()})
    return images, targets


def train(cfg: TrainConfig, *, resume: bool = True, progress: bool = True,
          on_step: Callable[[int, dict[str, float]], None] | None = None) -> TrainResult:
    """Run every stage of ``cfg``; resumes from ``out_dir/checkpoint.pt`` when present and ``resume``.

    Under torchrun (``WORLD_SIZE`` > 1) the processes train data-parallel (:mod:`arti3d.train.distributed`).
    """
    world = world_from_env()
    device = device_for(world, torch.device(cfg.device))
    with process_group(world, device):
        return _train(cfg, world, device, resume=resume, progress=progress and world.is_main, on_step=on_step)


def _train(cfg: TrainConfig, world: World, device: torch.device, *, resume: bool, progress: bool,
           on_step: Callable[[int, dict[str, float]], None] | None) -> TrainResult:
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.num_threads is not None:
        torch.set_num_threads(cfg.num_threads)
    dcfg = detector_config(cfg)
    samples = read_cached_set(cfg.data.train_json, image_root=cfg.data.image_root,
                              keep_negatives=cfg.data.keep_negatives, max_images=cfg.data.max_images)
    _LOG.info("training %s on %d images from %s (process %d of %d)", dcfg.name, len(samples), cfg.data.train_json,
              world.rank + 1, world.size)
    real = doordetect_samples(cfg.data.doordetect_root, cfg.data.doordetect_split,
                              fg_target=cfg.data.real_fg_target) if cfg.data.doordetect_root else []
    torch.manual_seed(cfg.seed)
    model: ArtiRCNN = load_model(cfg.init_weights) if cfg.init_weights else build_model(dcfg)
    ckpt_path = out / CHECKPOINT
    if cfg.pretrained and not cfg.init_weights and not (resume and ckpt_path.is_file()):
        check_pretrained_fits(cfg.pretrained, dcfg)
        load_pretrained_backbone(model, cast(PretrainedSource, cfg.pretrained))  # checked by check_pretrained_fits
    if cfg.init_weights and model.cfg != dcfg:
        _LOG.warning("init_weights config differs from preset %r; using the weights' architecture", cfg.preset)
        dcfg = model.cfg
    model.to(device)
    start_stage, start_step, opt_state = 0, 0, None
    if resume and ckpt_path.is_file():
        ckpt = torch.load(ckpt_path, map_location=device, weights_only=True)
        model.load_state_dict(ckpt["model"])
        start_stage, start_step, opt_state = int(ckpt["stage"]), int(ckpt["step"]), ckpt["optimizer"]
        _LOG.info("resumed from %s at stage %d step %d", ckpt_path, start_stage, start_step)
    t0 = time.perf_counter()
    summary: list[dict[str, float]] = []
    offset = sum(s.steps for s in cfg.stages[:start_stage])
    total = sum(s.steps for s in cfg.stages)
    stop = total if cfg.stop_at_step is None else min(cfg.stop_at_step, total)
    for stage_idx in range(start_stage, len(cfg.stages)):
        stage = cfg.stages[stage_idx]
        if offset >= stop:
            break
        first = start_step if stage_idx == start_stage else 0
        summary.extend(_run_stage(model, stage, stage_idx, (first, min(stage.steps, stop - offset)), offset,
                                  (samples, real), cfg, dcfg, device, opt_state if stage_idx == start_stage else None,
                                  progress, on_step, world))
        offset += stage.steps
    total = stop
    weights = out / FINAL
    if world.is_main:
        save_weights(model, weights, half=cfg.half_weights,
                     meta={"steps": total, "train_json": cfg.data.train_json, "seed": cfg.seed,
                           "doordetect": cfg.data.doordetect_root and cfg.data.doordetect_split,
                           "pretrained": cfg.pretrained, "processes": world.size,
                           "stages": [dataclasses.asdict(s) for s in cfg.stages]})
    barrier(world)
    return TrainResult(weights_path=weights, steps=total, wall_s=time.perf_counter() - t0, losses=tuple(summary))


def _run_stage(model: ArtiRCNN, stage: StageConfig, stage_idx: int, steps: tuple[int, int], offset: int,
               pools: tuple[Sequence[Sample], Sequence[Sample]], cfg: TrainConfig, dcfg: DetectorConfig,
               device: torch.device,
               opt_state: dict[str, Any] | None, progress: bool,
               on_step: Callable[[int, dict[str, float]], None] | None, world: World = SINGLE,
               ) -> list[dict[str, float]]:
    _apply_freeze(model, stage)
    net = wrap_model(model, world, device)
    first_step, end_step = steps
    opt = _optimizer(model, cfg, stage.lr)
    if opt_state is not None and first_step > 0:
        opt.load_state_dict(opt_state)
    history: list[dict[str, float]] = []
    bar = tqdm(range(first_step, end_step), desc=f"{stage.name}", disable=not progress, dynamic_ncols=True,
               initial=first_step, total=stage.steps)
    ckpt_path = Path(cfg.out_dir) / CHECKPOINT
    started = time.perf_counter()
    for step in bar:
        global_step = offset + step
        torch.manual_seed(cfg.seed * 1_000_003 + global_step + 7_919 * world.rank)
        _set_train_mode(model, stage)
        images, targets = _batch(pools[0], cfg, dcfg, global_step, device, pools[1], world)
        for group in opt.param_groups:
            group["lr"] = _lr_at(step, stage, cfg.warmup_steps)
        with _autocast(device, cfg.bf16):
            losses = net(images, targets, tasks=stage.tasks)
        if not isinstance(losses, dict):
            raise TypeError("the model returned detections in training mode")
        total = sum(v.float() for v in losses.values())
        opt.zero_grad(set_to_none=True)
        total.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_([p for p in model.parameters() if p.requires_grad], cfg.grad_clip)
        opt.step()
        values = {k: float(v.detach()) for k, v in losses.items()}
        values["total"] = float(total.detach())
        history.append(values)
        shown: dict[str, Any] = {k.removeprefix("loss_"): f"{v:.3f}" for k, v in values.items() if k != "total"}
        bar.set_postfix(total=f"{values['total']:.3f}", **shown)
        if on_step is not None:
            on_step(global_step, values)
        if (step + 1) % cfg.log_every == 0 and world.is_main:
            _LOG.info("%s step %d/%d lr %.2e %.0f s %s", stage.name, step + 1, stage.steps,
                      opt.param_groups[0]["lr"], time.perf_counter() - started,
                      " ".join(f"{k}={v:.4f}" for k, v in values.items()))
        if (step + 1) % cfg.checkpoint_every == 0 or step + 1 in (stage.steps, end_step):
            nxt = (stage_idx, step + 1) if step + 1 < stage.steps else (stage_idx + 1, 0)
            if world.is_main:
                _save_checkpoint(ckpt_path, model, opt, nxt[0], nxt[1], cfg)
            barrier(world)
    bar.close()
    return _first_last(history)


def _first_last(history: list[dict[str, float]]) -> list[dict[str, float]]:
    if not history:
        return []
    n = max(1, len(history) // 10)
    keys = list(dict.fromkeys(k for h in history for k in h))  # a loss may be absent from some steps (depth)
    return [{k: float(np.mean(values)) for k in keys if (values := [h[k] for h in part if k in h])}
            for part in (history[:n], history[-n:])]
