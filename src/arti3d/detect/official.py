"""The authors' detectron2 checkpoint (``model_final.pth``) -> our ``official`` model (spec 1.9, 1.10, Appendix A).

Key map (detectron2 v0.4 names -> torchvision / ours):

* ``backbone.bottom_up.stem.conv1`` (+ ``.norm``) -> ``backbone.body.conv1`` / ``bn1``;
  ``res{k}.{i}.conv{j}`` (+ ``.norm``) -> ``layer{k-1}.{i}.conv{j}`` / ``bn{j}``; ``res{k}.0.shortcut`` ->
  ``layer{k-1}.0.downsample.0`` / ``.1``.
* ``fpn_lateral{2..5}`` / ``fpn_output{2..5}`` -> ``fpn.inner_blocks.{0..3}.0`` / ``fpn.layer_blocks.{0..3}.0``.
* ``proposal_generator.rpn_head.{conv, objectness_logits, anchor_deltas}`` -> ``rpn.head.{conv.0.0, cls_logits,
  bbox_pred}``; the ``cell_anchors`` buffers are dropped (our generator computes the same unrounded anchors).
* ``box_head.fc1/fc2`` -> ``fc6/fc7``; ``cls_score`` rows (rot, tran, bg) -> (bg, rot, tran), i.e. rows
  [2, 0, 1]; ``bbox_pred`` [8, 1024] -> [12, 1024] with 4 zero rows prepended for the background class.
* ``mask_head.mask_fcn{1..4}`` -> ``mask_head.{0..3}.0``; ``deconv`` -> ``mask_predictor.conv5_mask``;
  ``predictor`` -> ``mask_predictor.mask_fcn_logits`` (our mask predictor is class-agnostic, one channel).
* ``plane_head``, ``axis_head`` and ``depth_head`` keep their names.

The behavioural fixes of spec 1.10 (stride in the 1x1 conv, BGR mean with std 1, unrounded anchors, p6
stride 64, aligned box pooling, detectron2 mask pasting) live in the ``official`` preset itself.
"""

from __future__ import annotations

import pickle
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from arti3d.detect.config import PRESETS
from arti3d.detect.model import ArtiRCNN, build_model, model_from_state_dict
from arti3d.detect.weights import save_weights
from arti3d.errors import Arti3dError, InputError

__all__ = ["ConversionError", "convert_official_file", "convert_official_state_dict", "official_key_shapes"]

_BN = ("weight", "bias", "running_mean", "running_var")
_ANCHORS = re.compile(r"^proposal_generator\.anchor_generator\.cell_anchors\.\d$")
_RULES: tuple[tuple[re.Pattern[str], str], ...] = tuple((re.compile(p), r) for p, r in (
    (r"^backbone\.bottom_up\.stem\.conv1\.weight$", "backbone.body.conv1.weight"),
    (r"^backbone\.bottom_up\.stem\.conv1\.norm\.(\w+)$", r"backbone.body.bn1.\1"),
    (r"^backbone\.bottom_up\.res(\d)\.(\d+)\.shortcut\.weight$", "L{0}.{1}.downsample.0.weight"),
    (r"^backbone\.bottom_up\.res(\d)\.(\d+)\.shortcut\.norm\.(\w+)$", "L{0}.{1}.downsample.1.{2}"),
    (r"^backbone\.bottom_up\.res(\d)\.(\d+)\.conv(\d)\.weight$", "L{0}.{1}.conv{2}.weight"),
    (r"^backbone\.bottom_up\.res(\d)\.(\d+)\.conv(\d)\.norm\.(\w+)$", "L{0}.{1}.bn{2}.{3}"),
    (r"^backbone\.fpn_lateral(\d)\.(weight|bias)$", "F.inner_blocks"),
    (r"^backbone\.fpn_output(\d)\.(weight|bias)$", "F.layer_blocks"),
    (r"^proposal_generator\.rpn_head\.conv\.(weight|bias)$", r"rpn.head.conv.0.0.\1"),
    (r"^proposal_generator\.rpn_head\.objectness_logits\.(weight|bias)$", r"rpn.head.cls_logits.\1"),
    (r"^proposal_generator\.rpn_head\.anchor_deltas\.(weight|bias)$", r"rpn.head.bbox_pred.\1"),
    (r"^roi_heads\.box_head\.fc1\.(weight|bias)$", r"roi_heads.box_head.fc6.\1"),
    (r"^roi_heads\.box_head\.fc2\.(weight|bias)$", r"roi_heads.box_head.fc7.\1"),
    (r"^roi_heads\.box_predictor\.(cls_score|bbox_pred)\.(weight|bias)$", r"roi_heads.box_predictor.\1.\2"),
    (r"^roi_heads\.mask_head\.mask_fcn(\d)\.(weight|bias)$", "M"),
    (r"^roi_heads\.mask_head\.deconv\.(weight|bias)$", r"roi_heads.mask_predictor.conv5_mask.\1"),
    (r"^roi_heads\.mask_head\.predictor\.(weight|bias)$", r"roi_heads.mask_predictor.mask_fcn_logits.\1"),
    (r"^(roi_heads\.plane_head\..+|roi_heads\.axis_head\..+|depth_head\..+)$", r"\1"),
))


class ConversionError(Arti3dError):
    """The checkpoint does not have the official model's keys and shapes (the message lists the differences)."""


def official_key(d2_key: str) -> str | None:
    """Our state-dict key for a detectron2 key (None for the dropped anchor buffers); ValueError if unknown."""
    if _ANCHORS.match(d2_key):
        return None
    for pattern, repl in _RULES:
        m = pattern.match(d2_key)
        if m is None:
            continue
        g = m.groups()
        if repl.startswith("L"):
            return "backbone.body.layer" + repl[1:].format(int(g[0]) - 1, *g[1:])
        if repl.startswith("F."):
            return f"backbone.fpn.{repl[2:]}.{int(g[0]) - 2}.0.{g[1]}"
        if repl == "M":
            return f"roi_heads.mask_head.{int(g[0]) - 1}.0.{g[1]}"
        return m.expand(repl)
    raise ValueError(f"no mapping for {d2_key!r}")


def official_key_shapes(model: ArtiRCNN | None = None) -> dict[str, tuple[int, ...]]:
    """The detectron2 keys and shapes the converter expects (spec Appendix A), derived from our model."""
    if model is None:
        with torch.device("meta"):  # shapes only: no memory, no initialisation cost
            model = build_model(PRESETS["official"])
    ours = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    inverse: dict[str, str] = {}
    for key in ours:
        inverse[_to_d2(key)] = key
    shapes = {d2: ours[k] for d2, k in inverse.items()}
    shapes["roi_heads.box_predictor.bbox_pred.weight"] = (8, ours["roi_heads.box_predictor.bbox_pred.weight"][1])
    shapes["roi_heads.box_predictor.bbox_pred.bias"] = (8,)
    for i in range(5):
        shapes[f"proposal_generator.anchor_generator.cell_anchors.{i}"] = (len(model.cfg.anchor_aspect_ratios), 4)
    return shapes


def _to_d2(key: str) -> str:
    rules = (
        (r"^backbone\.body\.conv1\.weight$", lambda m: "backbone.bottom_up.stem.conv1.weight"),
        (r"^backbone\.body\.bn1\.(\w+)$", lambda m: f"backbone.bottom_up.stem.conv1.norm.{m[1]}"),
        (r"^backbone\.body\.layer(\d)\.(\d+)\.downsample\.0\.weight$",
         lambda m: f"backbone.bottom_up.res{int(m[1]) + 1}.{m[2]}.shortcut.weight"),
        (r"^backbone\.body\.layer(\d)\.(\d+)\.downsample\.1\.(\w+)$",
         lambda m: f"backbone.bottom_up.res{int(m[1]) + 1}.{m[2]}.shortcut.norm.{m[3]}"),
        (r"^backbone\.body\.layer(\d)\.(\d+)\.conv(\d)\.weight$",
         lambda m: f"backbone.bottom_up.res{int(m[1]) + 1}.{m[2]}.conv{m[3]}.weight"),
        (r"^backbone\.body\.layer(\d)\.(\d+)\.bn(\d)\.(\w+)$",
         lambda m: f"backbone.bottom_up.res{int(m[1]) + 1}.{m[2]}.conv{m[3]}.norm.{m[4]}"),
        (r"^backbone\.fpn\.inner_blocks\.(\d)\.0\.(\w+)$", lambda m: f"backbone.fpn_lateral{int(m[1]) + 2}.{m[2]}"),
        (r"^backbone\.fpn\.layer_blocks\.(\d)\.0\.(\w+)$", lambda m: f"backbone.fpn_output{int(m[1]) + 2}.{m[2]}"),
        (r"^rpn\.head\.conv\.0\.0\.(\w+)$", lambda m: f"proposal_generator.rpn_head.conv.{m[1]}"),
        (r"^rpn\.head\.cls_logits\.(\w+)$", lambda m: f"proposal_generator.rpn_head.objectness_logits.{m[1]}"),
        (r"^rpn\.head\.bbox_pred\.(\w+)$", lambda m: f"proposal_generator.rpn_head.anchor_deltas.{m[1]}"),
        (r"^roi_heads\.box_head\.fc6\.(\w+)$", lambda m: f"roi_heads.box_head.fc1.{m[1]}"),
        (r"^roi_heads\.box_head\.fc7\.(\w+)$", lambda m: f"roi_heads.box_head.fc2.{m[1]}"),
        (r"^roi_heads\.mask_head\.(\d)\.0\.(\w+)$", lambda m: f"roi_heads.mask_head.mask_fcn{int(m[1]) + 1}.{m[2]}"),
        (r"^roi_heads\.mask_predictor\.conv5_mask\.(\w+)$", lambda m: f"roi_heads.mask_head.deconv.{m[1]}"),
        (r"^roi_heads\.mask_predictor\.mask_fcn_logits\.(\w+)$", lambda m: f"roi_heads.mask_head.predictor.{m[1]}"),
    )
    for pattern, fn in rules:
        m = re.match(pattern, key)
        if m is not None:
            return fn(m)
    return key


def _check(state: Mapping[str, Any], expected: dict[str, tuple[int, ...]], where: str) -> None:
    missing = sorted(k for k in expected if k not in state and not _ANCHORS.match(k))
    extra = sorted(k for k in state if k not in expected)
    wrong = sorted(f"{k} {tuple(state[k].shape)} != {expected[k]}" for k in expected
                   if k in state and tuple(getattr(state[k], "shape", ())) != expected[k])
    problems = []
    for label, items in (("missing", missing), ("unexpected", extra), ("mis-shaped", wrong)):
        if items:
            problems.append(f"{len(items)} {label}: " + ", ".join(items))
    if problems:
        raise ConversionError(f"{where}: not the official 3DADN checkpoint layout (spec Appendix A); "
                              + "; ".join(problems))


def convert_official_state_dict(checkpoint: Mapping[str, Any], where: str = "checkpoint") -> ArtiRCNN:
    """Our ``official`` model holding the weights of a detectron2 state dict (or ``{"model": state_dict}``)."""
    state = checkpoint.get("model", checkpoint) if isinstance(checkpoint, Mapping) else checkpoint
    if not isinstance(state, Mapping):
        raise ConversionError(f"{where}: expected a state dict or {{'model': state_dict}}")
    state = {k: torch.as_tensor(v) for k, v in state.items()}
    _check(state, official_key_shapes(), where)
    cfg = PRESETS["official"]
    with torch.device("meta"):
        shapes_model = build_model(cfg)
    ours: dict[str, torch.Tensor] = {}
    for d2_key, value in state.items():
        key = official_key(d2_key)
        if key is not None:
            ours[key] = value.detach().clone()
    w = ours["roi_heads.box_predictor.cls_score.weight"]
    ours["roi_heads.box_predictor.cls_score.weight"] = w[[2, 0, 1]]
    ours["roi_heads.box_predictor.cls_score.bias"] = ours["roi_heads.box_predictor.cls_score.bias"][[2, 0, 1]]
    bw = ours["roi_heads.box_predictor.bbox_pred.weight"]
    ours["roi_heads.box_predictor.bbox_pred.weight"] = torch.cat([bw.new_zeros((4, bw.shape[1])), bw])
    bb = ours["roi_heads.box_predictor.bbox_pred.bias"]
    ours["roi_heads.box_predictor.bbox_pred.bias"] = torch.cat([bb.new_zeros(4), bb])
    target = shapes_model.state_dict()
    ours = {k: v.to(target[k].dtype).contiguous() for k, v in ours.items()}
    return model_from_state_dict(cfg, ours).eval()


def convert_official_file(src: str | Path, dst: str | Path, *, half: bool = False) -> Path:
    """Convert the authors' ``model_final.pth`` at ``src`` into our weights file ``dst`` (``half``: float16)."""
    p = Path(src)
    if not p.is_file():
        raise InputError(f"{p}: checkpoint not found")
    try:
        checkpoint = torch.load(p, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError) as exc:
        raise InputError(f"{p}: cannot read it as a torch checkpoint with plain tensors ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''})") from exc
    model = convert_official_state_dict(checkpoint, str(p))
    return save_weights(model, dst, half=half,
                        meta={"source": str(p), "converted_from": "Articulation3D detectron2 v0.4"})
