"""A tiny synthetic dataset in the contract-3 layout: coloured quads on noise, written by the tests themselves."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.masks import mask_to_rle, polygon_to_mask


def write_toy_dataset(root: Path, *, num_images: int = 4, width: int = 160, height: int = 120,
                      seed: int = 0) -> Path:
    """Write ``root/cached_set_train.json`` + keyframes + clips/<id>/{gt.json, extra.npz}; returns the JSON path."""
    rng = np.random.default_rng(seed)
    (root / "keyframes").mkdir(parents=True, exist_ok=True)
    records = []
    for i in range(num_images):
        clip_id = f"toy{i:03d}"
        offset = 5
        image = (rng.uniform(0, 60, size=(height, width, 3))).astype(np.uint8)
        cx, cy = rng.uniform(0.35, 0.65) * width, rng.uniform(0.35, 0.65) * height
        hw, hh = rng.uniform(0.15, 0.3) * width, rng.uniform(0.2, 0.3) * height
        quad = np.array([[cx - hw, cy - hh], [cx + hw, cy - hh * 0.8], [cx + hw, cy + hh * 0.8], [cx - hw, cy + hh]])
        mask = polygon_to_mask(quad, height, width)
        kind = i % 2
        colour = (230, 60, 40) if kind == 0 else (40, 200, 230)
        image[mask] = colour
        box = mask_to_box(mask)
        name = f"keyframes/{clip_id}_{offset}.jpg"
        cv2.imwrite(str(root / name), cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
        x1, y1, x2, y2 = box
        if kind == 0:
            axis = {"rot_axis": [int(x1), int(y1), int(x1) + 1, int(y2)], "tran_axis": None}
        else:
            mid_y = int((y1 + y2) / 2)
            axis = {"rot_axis": None, "tran_axis": [int((x1 + x2) / 2), mid_y, int(x2), mid_y]}
        normal = [0.0, 0.0, 1.0] if kind == 0 else [0.0, -0.6, 0.8]
        ann = {"bbox": list(box), "bbox_mode": 0, "category_id": kind, **axis, "normal": normal,
               "plane_offset_m": 2.0}
        records.append({"file_name": name, "image_id": i, "height": height, "width": width, "annotations": [ann]})
        clip = root / "clips" / clip_id
        clip.mkdir(parents=True, exist_ok=True)
        det = {"frame_index": offset, "box_xyxy_px": list(box), "score": 1.0,
               "type": "rotation" if kind == 0 else "translation", "mask_rle": mask_to_rle(mask).to_dict()}
        (clip / "gt.json").write_text(json.dumps({"detections": [[det]]}))
        depth = np.full((height, width), 3.0, np.float32)
        depth[mask] = 2.0
        np.savez_compressed(clip / "extra.npz", depth=depth[None], depth_frames=np.array([offset]))
    path = root / "cached_set_train.json"
    path.write_text(json.dumps({"info": {}, "categories": [{"id": 0, "name": "arti_rot"},
                                                           {"id": 1, "name": "arti_tran"}], "data": records}))
    return path
