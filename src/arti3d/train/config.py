"""Training configuration: frozen dataclasses read from TOML or JSON. Units: steps, images, pixels.

The paper's three stages (spec 1.1.3 / 1.11) are :data:`STAGED` (box/RPN -> axis heads with the detector
frozen -> mask/plane/depth with everything else frozen); :data:`JOINT` trains every head at once, which
our synthetic data allows because it labels everything.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field, fields, is_dataclass
from difflib import get_close_matches
from pathlib import Path
from typing import Any, Literal, get_type_hints

from arti3d.detect.roi_heads import ALL_TASKS
from arti3d.errors import InputError

__all__ = ["AugmentConfig", "DataConfig", "JOINT", "STAGED", "StageConfig", "TrainConfig", "load_train_config"]

_DETECTOR_FROZEN = ("backbone", "rpn", "roi_heads.box_head", "roi_heads.box_predictor")


@dataclass(frozen=True, slots=True, kw_only=True)
class StageConfig:
    """One training stage."""

    name: str
    """Label shown in the progress bar and stored in checkpoints."""
    steps: int
    """Optimiser steps of this stage."""
    tasks: tuple[str, ...] = tuple(sorted(ALL_TASKS))
    """Loss groups computed: rpn, box, mask, plane, axis, depth."""
    freeze: tuple[str, ...] = ()
    """Dotted sub-module names whose parameters get no gradient (and whose BatchNorms stay in eval mode)."""
    lr: float = 5e-4
    """Peak learning rate."""

    def __post_init__(self) -> None:
        if not isinstance(self.steps, int) or self.steps < 0:
            raise ValueError(f"StageConfig.steps must be a non-negative integer. Got {self.steps!r}")
        unknown = sorted(set(self.tasks) - ALL_TASKS)
        if unknown or not self.tasks:
            raise ValueError(f"StageConfig.tasks must be a non-empty subset of {sorted(ALL_TASKS)}. Got {unknown}")
        if not self.lr > 0:
            raise ValueError(f"StageConfig.lr must be positive. Got {self.lr}")


#: The official three stages (the authors' iteration counts were 9k / ~28k / open-ended at batch 16 / 8).
STAGED: tuple[StageConfig, ...] = (
    StageConfig(name="box", steps=1000, tasks=("rpn", "box")),
    StageConfig(name="axis", steps=500, tasks=("axis",), freeze=_DETECTOR_FROZEN),
    StageConfig(name="plane", steps=500, tasks=("mask", "plane", "depth"),
                freeze=(*_DETECTOR_FROZEN, "roi_heads.axis_head")),
)
#: Every head at once.
JOINT: tuple[StageConfig, ...] = (StageConfig(name="joint", steps=2000),)


@dataclass(frozen=True, slots=True, kw_only=True)
class DataConfig:
    """Where the training images and labels are."""

    train_json: str
    """A ``cached_set_<split>.json`` (official spec 7.2 or our synthetic one; paths relative to the JSON)."""
    image_root: str | None = None
    """Folder replacing the directory of absolute ``file_name`` entries that do not exist (official JSON)."""
    keep_negatives: bool = True
    """Train on frames without annotations too (the official code drops them)."""
    max_images: int | None = None
    """Use only the first N images (debugging)."""
    doordetect_root: str | None = None
    """A DoorDetect folder (real photos, :mod:`arti3d.train.doordetect`) mixed into training; None = synthetic only."""
    doordetect_split: str = "train"
    """Which DoorDetect id list to train on (never ``dev``, which is the benchmark)."""
    real_fraction: float = 0.5
    """Probability that a batch slot is a DoorDetect photo rather than a ``train_json`` image."""
    real_fg_target: float = 1.0
    """Class-target probability of DoorDetect parts (the rest is background): below 1 they teach "a part"
    more than "an articulating part", since most are closed and static."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.real_fraction <= 1.0:
            raise ValueError(f"DataConfig.real_fraction must be in [0, 1]. Got {self.real_fraction}")
        if not 0.0 < self.real_fg_target <= 1.0:
            raise ValueError(f"DataConfig.real_fg_target must be in (0, 1]. Got {self.real_fg_target}")


@dataclass(frozen=True, slots=True, kw_only=True)
class AugmentConfig:
    """Data augmentation (the official code has none, spec 1.11)."""

    hflip_prob: float = 0.5
    """Probability of a horizontal flip (axes and normals flipped consistently)."""
    scale_min: float = 0.7
    """Smallest random rescale of the network-size image."""
    scale_max: float = 1.0
    """Largest random rescale."""
    color: float = 0.25
    """Strength of the brightness / contrast / saturation / per-channel gain jitter (0 = off)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.hflip_prob <= 1.0:
            raise ValueError(f"AugmentConfig.hflip_prob must be in [0, 1]. Got {self.hflip_prob}")
        if not 0.1 <= self.scale_min <= self.scale_max <= 2.0:
            raise ValueError(f"AugmentConfig needs 0.1 <= scale_min <= scale_max <= 2. Got "
                             f"{self.scale_min}, {self.scale_max}")
        if not 0.0 <= self.color <= 1.0:
            raise ValueError(f"AugmentConfig.color must be in [0, 1]. Got {self.color}")


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainConfig:
    """A whole training run."""

    data: DataConfig
    """Training data."""
    out_dir: str
    """Checkpoints, final weights and the log go here."""
    preset: str = "lite"
    """Detector preset (``arti3d.detect.PRESETS``)."""
    detector: dict[str, Any] = field(default_factory=dict)
    """Overrides of the preset's DetectorConfig fields."""
    init_weights: str | None = None
    """Optional weights file to start from (e.g. a converted official checkpoint)."""
    pretrained: str | None = None
    """Backbone weights pretrained on real photos, from a package (``arti3d.train.pretrained.PRETRAINED_SOURCES``),
    copied into a freshly built model; ignored with ``init_weights`` and when resuming."""
    stages: tuple[StageConfig, ...] = JOINT
    """Stages run in order."""
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    """Augmentation."""
    batch_size: int = 2
    """Images per step."""
    optimizer: Literal["adamw", "sgd"] = "adamw"
    """AdamW for training from scratch; SGD (momentum 0.9) is the official solver."""
    weight_decay: float = 1e-4
    """Weight decay (spec 1.11: 1e-4)."""
    warmup_steps: int = 100
    """Linear warm-up steps at the start of each stage; the rest decays with a cosine to 10 %."""
    grad_clip: float = 10.0
    """Gradient-norm clip (0 = off; the official code does not clip)."""
    seed: int = 0
    """Seed of every random choice (sampling order, augmentation, torch)."""
    device: str = "cpu"
    """``cpu``, ``cuda`` or ``cuda:N``."""
    bf16: bool = True
    """bfloat16 autocast for the forward pass: on CUDA, and on CPUs that run bf16 natively
    (:func:`arti3d.detect.precision.cpu_runs_bf16`); other CPUs train in fp32."""
    num_threads: int | None = None
    """CPU threads for torch (None: torch's default). 1 is much faster on an oversubscribed machine."""
    checkpoint_every: int = 100
    """Steps between checkpoints (resumable)."""
    log_every: int = 10
    """Steps between loss lines in the log."""
    half_weights: bool = False
    """Store the final weights as float16 (half the file size)."""
    stop_at_step: int | None = None
    """End the run after this many steps in all (checkpoint and final weights written) although the stages'
    learning-rate schedules are longer: reproduces a run that was stopped early. None = run every stage."""

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ValueError(f"TrainConfig.batch_size must be >= 1. Got {self.batch_size}")
        if not self.stages:
            raise ValueError("TrainConfig.stages must not be empty")
        if self.stop_at_step is not None and self.stop_at_step < 0:
            raise ValueError(f"TrainConfig.stop_at_step must be >= 0. Got {self.stop_at_step}")
        if self.checkpoint_every < 1 or self.log_every < 1:
            raise ValueError("TrainConfig.checkpoint_every and log_every must be >= 1")


def _build(cls: type, data: dict[str, Any], where: str) -> Any:
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a table/object. Got {type(data).__name__}")
    names = [f.name for f in fields(cls)]
    hints = get_type_hints(cls)
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key not in names:
            close = get_close_matches(key, names, n=3)
            raise InputError(f"{where}: unknown key {key!r}" + (f"; did you mean {close}?" if close else
                                                                 f"; valid keys: {names}"))
        hint = hints[key]
        if key == "stages":
            value = tuple(_build(StageConfig, v, f"{where}.stages[{i}]") for i, v in enumerate(value))
        elif isinstance(hint, type) and is_dataclass(hint):
            value = _build(hint, value, f"{where}.{key}")
        elif isinstance(value, list):
            value = tuple(value)
        values[key] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: {exc}") from exc


def load_train_config(path: str | Path) -> TrainConfig:
    """Read a TrainConfig from a ``.toml`` or ``.json`` file; relative paths resolve against its folder."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: training config not found")
    text = p.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text) if p.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: not valid {p.suffix.lstrip('.') or 'JSON'}: {exc}") from exc
    if isinstance(data.get("stages"), str):
        named = {"staged": STAGED, "joint": JOINT}
        if data["stages"] not in named:
            raise InputError(f"{p}: stages must be a list of tables or one of {sorted(named)}")
        data["stages"] = [{f.name: getattr(s, f.name) for f in fields(StageConfig)} for s in named[data["stages"]]]
    base = p.resolve().parent
    for section, key in (("data", "train_json"), ("data", "image_root"), ("data", "doordetect_root"), (None, "out_dir"),
                         (None, "init_weights")):
        holder = data.get(section, {}) if section else data
        if isinstance(holder, dict) and isinstance(holder.get(key), str) and not Path(holder[key]).is_absolute():
            holder[key] = str(base / holder[key])
    return _build(TrainConfig, data, str(p))
