"""Detector weight files: one ``torch.save`` dict holding the config, the state dict and free-form metadata.

Layout: ``{"format": WEIGHTS_FORMAT, "config": asdict(DetectorConfig), "model": state_dict, "meta": {...}}``.
Files are read with ``torch.load(weights_only=True)`` (no pickled code) and written atomically. Float
tensors may be stored as float16 to halve the file (they are cast back to float32 on load).
"""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path
from typing import Any

import torch

from arti3d.detect.config import DetectorConfig, renamed_keys
from arti3d.detect.model import ArtiRCNN, model_from_state_dict
from arti3d.errors import InputError
from arti3d.io.atomic import atomic_write

__all__ = ["WEIGHTS_FORMAT", "load_model", "model_from_payload", "read_weights", "save_weights"]

WEIGHTS_FORMAT = "arti3d-detector-v1"


def save_weights(model: ArtiRCNN, path: str | Path, *, meta: dict[str, Any] | None = None,
                 half: bool = False) -> Path:
    """Write ``model`` (config + state dict + ``meta``) to ``path``; ``half`` stores floats as float16."""
    state = {}
    for key, value in model.state_dict().items():
        value = value.detach().cpu()
        state[key] = value.half() if half and value.is_floating_point() else value.clone()
    payload = {"format": WEIGHTS_FORMAT, "config": dataclasses.asdict(model.cfg), "model": state,
               "meta": dict(meta or {})}
    with atomic_write(path) as tmp:
        torch.save(payload, tmp)
    return Path(path)


def read_weights(path: str | Path) -> dict[str, Any]:
    """The raw payload of a weights file, checked for the expected keys."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: detector weights not found")
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError) as exc:
        raise InputError(f"{p}: not a readable torch file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(payload, dict) or payload.get("format") != WEIGHTS_FORMAT:
        raise InputError(f"{p}: not an arti3d detector file (expected format {WEIGHTS_FORMAT!r}); "
                         "convert official checkpoints with `arti3d convert-official`")
    return payload


def load_model(path: str | Path, device: str | torch.device = "cpu", **overrides: Any) -> ArtiRCNN:
    """Build the model from a weights file (config fields can be overridden, e.g. ``score_threshold``)."""
    return model_from_payload(read_weights(path), path, device, **overrides)


def model_from_payload(payload: dict[str, Any], path: str | Path, device: str | torch.device = "cpu",
                       **overrides: Any) -> ArtiRCNN:
    """:func:`load_model` for a payload already read by :func:`read_weights` (``path`` names it in errors)."""
    try:
        cfg = DetectorConfig.from_dict(payload["config"])
        if overrides:
            cfg = dataclasses.replace(cfg, **renamed_keys(overrides))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: bad detector config: {exc}") from exc
    state = {k: v.float() if v.is_floating_point() else v for k, v in payload["model"].items()}
    try:
        model = model_from_state_dict(cfg, state)
    except RuntimeError as exc:
        raise InputError(f"{path}: weights do not fit the {cfg.name!r} architecture: {exc}") from exc
    return model.to(device).eval()
