"""Turn a :class:`Sample` into a network-size image tensor and its target dict, with augmentation.

Pixels: the image is resized (aspect kept) into ``DetectorConfig.input_max_size_px`` times a random scale;
every label is mapped exactly through that resize. A horizontal flip mirrors image, boxes, masks and depth,
maps a 2D line normal (cos t, sin t) to (-cos t, sin t) (so (sin, cos, p) -> (sin, -cos, p)) and a camera-frame
normal (x, y, z) to (-x, y, z) (exact for a principal point at the image centre, which our synthetic
cameras and the ScanNet camera have). Colour jitter changes brightness, contrast, saturation and
per-channel gains. Normals are handed to the model in its head frame (S-frame for the official preset).
"""

from __future__ import annotations

from typing import cast

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from arti3d.conventions import camera_to_official
from arti3d.detect.config import DetectorConfig
from arti3d.geometry.axis2d import rescale_line
from arti3d.train.config import AugmentConfig
from arti3d.train.data import Sample, load_image_rgb, load_sample_extras

__all__ = ["jitter_colour", "make_example"]


def jitter_colour(image: NDArray[np.uint8], strength: float, rng: np.random.Generator) -> NDArray[np.uint8]:
    """Random brightness, contrast, saturation and channel gains of strength in [0, 1]."""
    if strength <= 0:
        return image
    x = image.astype(np.float32)
    gray = x.mean(axis=2, keepdims=True)
    x = gray + (x - gray) * (1.0 + rng.uniform(-strength, strength))  # saturation
    x = x * (1.0 + rng.uniform(-strength, strength, size=3) * 0.5)  # channel gains
    mean = x.mean()
    x = mean + (x - mean) * (1.0 + rng.uniform(-strength, strength))  # contrast
    x = x + 255.0 * rng.uniform(-strength, strength) * 0.5  # brightness
    return np.clip(x, 0, 255).astype(np.uint8)


def _network_size(width: int, height: int, cfg: DetectorConfig, scale: float) -> tuple[int, int]:
    max_w, max_h = cfg.input_max_size_px
    s = min(max_w / width, max_h / height) * scale
    return max(8, round(width * s)), max(8, round(height * s))


def _labels(sample: Sample, masks: list[NDArray[np.bool_] | None], size: tuple[int, int], scale: tuple[float, float],
            flip: bool) -> dict[str, NDArray[np.float32] | NDArray[np.uint8]]:
    """Per-annotation label arrays at the network size ``(w, h)``, mirrored when ``flip``."""
    (w, h), (sx, sy) = size, scale
    n = len(sample.annotations)
    out: dict[str, NDArray[np.float32] | NDArray[np.uint8]] = {
        "boxes": np.zeros((n, 4), np.float32), "rot_axis": np.zeros((n, 4), np.float32),
        "tran_axis": np.zeros((n, 4), np.float32), "normals": np.zeros((n, 3), np.float32),
        "normal_valid": np.zeros(n, np.float32), "masks": np.zeros((n, h, w), np.uint8),
        "mask_valid": np.zeros(n, np.float32)}
    if any(a.fg_target != 1.0 for a in sample.annotations):  # only then: plain cross entropy stays bit-exact
        out["fg_target"] = np.array([a.fg_target for a in sample.annotations], np.float32)
    for k, ann in enumerate(sample.annotations):
        x1, y1, x2, y2 = ann.box_xyxy_px
        out["boxes"][k] = (w - x2 * sx, y1 * sy, w - x1 * sx, y2 * sy) if flip else (x1 * sx, y1 * sy, x2 * sx, y2 * sy)
        if ann.rot_axis is not None:
            s, c, p = rescale_line(*ann.rot_axis, 1.0 / sx, 1.0 / sy)
            out["rot_axis"][k] = (s, -c if flip else c, p / 100.0, 1.0)
        if ann.tran_axis is not None:
            s, c, _ = rescale_line(ann.tran_axis[0], ann.tran_axis[1], 0.0, 1.0 / sx, 1.0 / sy)
            out["tran_axis"][k] = (s, -c if flip else c, 0.0, 1.0)
        if ann.normal is not None:
            nx, ny, nz = ann.normal
            out["normals"][k] = (-nx if flip else nx, ny, nz)
            out["normal_valid"][k] = 1.0
        mask = masks[k]
        if mask is not None:
            m = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
            out["masks"][k] = m[:, ::-1] if flip else m
            out["mask_valid"][k] = 1.0
    out["boxes"][:, [0, 2]] = np.clip(out["boxes"][:, [0, 2]], 0, w)
    out["boxes"][:, [1, 3]] = np.clip(out["boxes"][:, [1, 3]], 0, h)
    return out


def make_example(sample: Sample, cfg: DetectorConfig, aug: AugmentConfig | None,
                 rng: np.random.Generator) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(image (3, h, w) float RGB in [0, 1], target dict) for ``ArtiRCNN`` training; ``aug`` None = no augmentation."""
    image = load_image_rgb(sample.image_path)
    h0, w0 = image.shape[:2]
    masks, depth = load_sample_extras(sample, h0, w0)
    scale = 1.0 if aug is None else float(rng.uniform(aug.scale_min, aug.scale_max))
    w, h = _network_size(w0, h0, cfg, scale)
    flip = aug is not None and rng.random() < aug.hflip_prob
    image = cast("NDArray[np.uint8]", cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if w < w0
                                                 else cv2.INTER_LINEAR))
    if aug is not None:
        image = jitter_colour(image, aug.color, rng)
    if flip:
        image = image[:, ::-1]
    labels = _labels(sample, masks, (w, h), (w / w0, h / h0), flip)
    if cfg.plane_frame == "official" and len(sample.annotations):
        labels["normals"] = camera_to_official(labels["normals"]).astype(np.float32)
    target = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in labels.items()}
    target["labels"] = torch.tensor([a.label for a in sample.annotations], dtype=torch.int64)
    if depth is not None:
        d = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
        target["depth"] = torch.from_numpy(np.ascontiguousarray(d[:, ::-1] if flip else d))
    boxes = labels["boxes"]
    keep = (boxes[:, 2] - boxes[:, 0] >= 1.0) & (boxes[:, 3] - boxes[:, 1] >= 1.0)
    if not keep.all():
        idx = torch.from_numpy(np.flatnonzero(keep))
        target = {k: (v if k == "depth" else v[idx]) for k, v in target.items()}
    tensor = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).float().div(255.0)
    return tensor, target
