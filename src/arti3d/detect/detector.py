"""``Detector``: RGB frames of any size -> per-frame :class:`arti3d.results.FrameDetection` in the frames' pixels.

Each frame is resized (aspect ratio kept) to fit the config's ``input_max_size_px``, run through the
network, and every output is mapped back to the frame's own pixels:

* boxes are divided by the per-axis scale (sx, sy) = (net width / W, net height / H);
* masks (28 x 28 probabilities) are pasted at the frame size with detectron2's grid-sample paster and
  thresholded with ``>= mask_threshold`` (spec 1.10 item 5), then stored as COCO RLE;
* 2D axes (line normal (cos t, sin t) and offset p relative to the box centre) are mapped exactly
  through the scale: n' ~ (sx cos t, sy sin t), p' = p / |(sx cos t, sy sin t)|, offset in frame pixels;
* plane normals are converted from the head's frame (official S-frame for ``official``) to the camera
  frame; the offset d follows spec 3.2 *at the depth map's resolution*: the depth head's output is cropped
  to the un-padded network input (h_net x w_net, metres), the mask is pasted at that size, and the frame's
  camera (``Camera.default(W, H)`` unless given) is scaled to it with :meth:`Camera.scaled`. For a
  640 x 480 frame in the ``official`` preset this is exactly the official computation (480 x 640 depth,
  f 571.623718, c (319.5, 239.5)). If d < 0, (n, d) is flipped so that d > 0.
* the depth head gives depth under the camera it was trained with (``Camera.default``); for frames of another
  camera it is scaled by :meth:`Camera.focal_ratio_to_default` before the offset is computed (a part that
  looks the same size lies farther under a longer focal length). 1 for the default camera, so the official
  computation above is unchanged.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray

from arti3d.conventions import official_to_camera
from arti3d.detect.config import LABEL_TO_KIND, DetectorConfig
from arti3d.detect.model import ArtiRCNN
from arti3d.detect.precision import cpu_runs_bf16
from arti3d.detect.weights import model_from_payload, read_weights
from arti3d.errors import InputError
from arti3d.geometry.axis2d import rescale_line
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle
from arti3d.geometry.plane import plane_offset_from_depth
from arti3d.results import FrameDetection

__all__ = ["DEFAULT_MODEL", "MODELS_DIR", "Detector", "paste_mask", "rescale_line", "resolve_weights"]

#: The shipped model's name: ``src/arti3d/models/<DEFAULT_MODEL>.pt``.
DEFAULT_MODEL = "lite-real-v2"
#: Folder of the shipped weights.
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


def resolve_weights(path_or_name: str | Path) -> Path:
    """A weights file path, or the shipped model of that name; InputError listing the known names otherwise."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    shipped = MODELS_DIR / f"{path_or_name}.pt"
    if shipped.is_file():
        return shipped
    names = sorted(f.stem for f in MODELS_DIR.glob("*.pt")) if MODELS_DIR.is_dir() else []
    raise InputError(f"{path_or_name}: no such weights file nor shipped model (shipped: {names or 'none'})")


def paste_mask(prob: torch.Tensor, box_xyxy_px: Sequence[float] | NDArray[np.float64], height: int, width: int,
               threshold: float = 0.5) -> NDArray[np.bool_]:
    """Paste an (M, M) probability map into an (height, width) bool mask inside ``box_xyxy_px`` (pixel edges).

    Pixel (u, v) samples the map at ((u + 0.5 - x1) / (x2 - x1), (v + 0.5 - y1) / (y2 - y1)) with bilinear
    ``grid_sample(align_corners=False)`` and zeros outside, as detectron2's paster; kept where >= threshold.
    """
    x1, y1, x2, y2 = (float(b) for b in box_xyxy_px)
    out = np.zeros((height, width), dtype=bool)
    u0, u1 = max(int(math.floor(x1)), 0), min(int(math.ceil(x2)), width)
    v0, v1 = max(int(math.floor(y1)), 0), min(int(math.ceil(y2)), height)
    if u1 <= u0 or v1 <= v0:
        return out
    xs = (torch.arange(u0, u1, dtype=torch.float32) + 0.5 - x1) / max(x2 - x1, 1e-6) * 2 - 1
    ys = (torch.arange(v0, v1, dtype=torch.float32) + 0.5 - y1) / max(y2 - y1, 1e-6) * 2 - 1
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    grid = torch.stack([gx, gy], dim=-1)[None]
    sampled = F.grid_sample(prob.float()[None, None].cpu(), grid, align_corners=False)[0, 0]
    out[v0:v1, u0:u1] = (sampled >= threshold).numpy()
    return out


class Detector:
    """Run the articulation detector on RGB frames.

    Args:
        model: a built :class:`ArtiRCNN` (put into eval mode here).
        device: torch device.
    """

    def __init__(self, model: ArtiRCNN, device: str | torch.device = "cpu", *,
                 run_score_threshold: float | None = None, fp32: bool = False) -> None:
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.run_score_threshold = run_score_threshold
        """The tracking threshold its training calibrated its scores for (weights ``meta``), or None."""
        self.fp32 = bool(fp32)
        """Run in fp32 even where the model's ``autocast_cpu_bf16`` and the CPU would use bf16: the same
        detections on every CPU (bf16 rounding moves scores and masks a little, and the video results with them)."""

    @classmethod
    def load(cls, path_or_name: str | Path = DEFAULT_MODEL, device: str | torch.device = "cpu", *,
             score_threshold: float | None = None, score_thresh: float | None = None, fp32: bool = False) -> Detector:
        """Load a weights file or a shipped model by name (``DEFAULT_MODEL``); ``score_threshold`` replaces the
        model's own (``DetectorConfig.score_threshold``). ``score_thresh`` is its deprecated name. ``fp32``: see
        :attr:`fp32`."""
        if score_thresh is not None:
            warnings.warn("Detector.load(score_thresh=...) is deprecated; use score_threshold=", DeprecationWarning,
                          stacklevel=2)
            score_threshold = score_thresh if score_threshold is None else score_threshold
        overrides = {} if score_threshold is None else {"score_threshold": float(score_threshold)}
        path = resolve_weights(path_or_name)
        payload = read_weights(path)  # read once: the model and its meta
        run_threshold = payload.get("meta", {}).get("run_score_threshold")
        return cls(model_from_payload(payload, path, device, **overrides), device,
                   run_score_threshold=None if run_threshold is None else float(run_threshold), fp32=fp32)

    @contextlib.contextmanager
    def keeping_scores_from(self, score_threshold: float) -> Iterator[None]:
        """Inside the block the network keeps every candidate scoring above ``score_threshold`` when the
        model's own ``config.score_threshold`` is higher (``arti3d run`` applies its ``--score-threshold`` to
        what comes out; a model's higher threshold would hide the detections it asks for)."""
        heads = self.model.roi_heads
        before = heads.score_thresh
        heads.score_thresh = min(float(before), float(score_threshold))
        try:
            yield
        finally:
            heads.score_thresh = before

    @property
    def config(self) -> DetectorConfig:
        """The model's configuration."""
        return self.model.cfg

    def network_size(self, width: int, height: int) -> tuple[int, int]:
        """(w_net, h_net) of a ``width`` x ``height`` frame after the aspect-keeping resize."""
        max_w, max_h = self.config.input_max_size_px
        s = min(max_w / width, max_h / height)
        return max(1, round(width * s)), max(1, round(height * s))

    @property
    def uses_bf16(self) -> bool:
        """Whether inference runs under bf16 autocast: the model asks for it, the device is a CPU that runs bf16
        natively, and :attr:`fp32` is off."""
        return (self.config.autocast_cpu_bf16 and not self.fp32 and self.device.type == "cpu"
                and cpu_runs_bf16())

    def _autocast(self) -> contextlib.AbstractContextManager[object]:
        return torch.autocast("cpu", dtype=torch.bfloat16) if self.uses_bf16 else contextlib.nullcontext()

    def _prepare(self, frame: NDArray[np.uint8], position: int) -> torch.Tensor:
        if not (isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3
                and frame.shape[2] == 3 and frame.shape[0] > 0 and frame.shape[1] > 0):
            got = (type(frame).__name__, getattr(frame, "shape", None), getattr(frame, "dtype", None))
            raise InputError(f"frame {position}: expected an RGB uint8 (H, W, 3) array. Got {got}")
        h, w = frame.shape[:2]
        w_net, h_net = self.network_size(w, h)
        interp = cv2.INTER_AREA if w_net < w else cv2.INTER_LINEAR
        resized = cv2.resize(frame, (w_net, h_net), interpolation=interp) if (w_net, h_net) != (w, h) else frame
        return torch.from_numpy(np.ascontiguousarray(resized)).permute(2, 0, 1).float().div(255.0)

    def __call__(self, frames: Sequence[NDArray[np.uint8]], frame_indices: Sequence[int] | None = None, *,
                 camera: Camera | None = None, batch_size: int = 4) -> list[list[FrameDetection]]:
        """Detections for each frame (one inner list per frame, best score first).

        Args:
            frames: RGB uint8 (H, W, 3) arrays, any sizes.
            frame_indices: ``frame_index`` of each frame's records (default 0..N-1).
            camera: intrinsics of the frames for the plane offset (default ``Camera.default(W, H)``).
            batch_size: frames per network call.
        """
        indices = list(range(len(frames))) if frame_indices is None else [int(i) for i in frame_indices]
        if len(indices) != len(frames):
            raise InputError(f"frame_indices has {len(indices)} entries for {len(frames)} frames")
        results: list[list[FrameDetection]] = []
        for start in range(0, len(frames), max(1, batch_size)):
            chunk = frames[start:start + batch_size]
            tensors = [self._prepare(f, start + i).to(self.device) for i, f in enumerate(chunk)]
            with torch.inference_mode(), self._autocast():
                outputs = self.model(tensors)
            for j, (frame, out) in enumerate(zip(chunk, outputs, strict=True)):
                h, w = frame.shape[:2]
                cam = camera if camera is not None else Camera.default(w, h)
                results.append(list(self._detections(out, w, h, indices[start + j], cam)))
        return results

    def _detections(self, out: dict[str, torch.Tensor], width: int, height: int, frame_index: int,
                    camera: Camera) -> Iterator[FrameDetection]:
        cfg = self.config
        depth = out["depth"].float().cpu().numpy().astype(np.float64) * camera.focal_ratio_to_default()
        h_net, w_net = depth.shape
        sx, sy = w_net / width, h_net / height
        cam_net = camera.scaled(w_net, h_net)
        scale = np.array([sx, sy, sx, sy])
        normals = out["normals"].float().cpu().numpy().astype(np.float64)
        if cfg.plane_frame == "official":
            normals = official_to_camera(normals)
        for k in range(out["boxes"].shape[0]):
            box_net = out["boxes"][k].float().cpu().numpy().astype(np.float64)
            box = np.clip(box_net / scale, 0.0, [width, height, width, height])
            prob = out["mask_probs"][k]
            mask = paste_mask(prob, box, height, width, cfg.mask_threshold)
            n = normals[k] / max(float(np.linalg.norm(normals[k])), 1e-8)
            d = plane_offset_from_depth(depth, paste_mask(prob, box_net, h_net, w_net, cfg.mask_threshold), n,
                                        cam_net)
            offset = None
            if d is not None and math.isfinite(d) and abs(d) > 1e-9:
                n, offset = (-n, -d) if d < 0 else (n, d)
            rs, rc, rq = (float(x) for x in out["rot_axis"][k].float().cpu())
            ts, tc = (float(x) for x in out["tran_axis"][k].float().cpu())
            tsin, tcos, _ = rescale_line(ts, tc, 0.0, sx, sy)
            yield FrameDetection(
                frame_index=frame_index, box_xyxy_px=tuple(float(x) for x in box),  # type: ignore[arg-type]
                score=min(max(float(out["scores"][k]), 0.0), 1.0), kind=LABEL_TO_KIND[int(out["labels"][k])],
                mask=mask_to_rle(mask), plane_normal=tuple(float(x) for x in n),  # type: ignore[arg-type]
                plane_offset_m=offset, rotation_axis=rescale_line(rs, rc, 100.0 * rq, sx, sy),
                translation_axis=(tsin, tcos))

