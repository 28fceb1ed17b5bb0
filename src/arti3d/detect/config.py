"""Detector configuration: one frozen dataclass and the two presets ``official`` and ``lite``.

Units: pixels of the network input (after the aspect-keeping resize done by :class:`arti3d.detect.Detector`),
pixel values on the 0-255 scale for the normalisation constants. "spec N" is section N of
``docs/official-code.md`` (the authors' detectron2 configuration: section 1.1).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, fields
from typing import Any, Literal

from arti3d.results import MotionType

__all__ = ["PRESETS", "RENAMED_KEYS", "DetectorConfig", "NUM_CLASSES", "LABEL_TO_KIND", "renamed_keys"]

#: Box classes including background: 0 background, 1 rotation, 2 translation (torchvision's convention).
NUM_CLASSES = 3
#: Config keys renamed since, old -> new: weights files, checkpoints and train.toml overrides may use the old ones.
RENAMED_KEYS = {"score_thresh": "score_threshold"}
#: Box label -> FrameDetection.kind.
LABEL_TO_KIND: dict[int, MotionType] = {1: "rotation", 2: "translation"}

Backbone = Literal["resnet50", "resnet18", "resnet10", "mobilenet_v2"]
Norm = Literal["frozen_bn", "bn", "gn"]


@dataclass(frozen=True, slots=True, kw_only=True)
class DetectorConfig:
    """Architecture and inference settings of the articulation detector (3DADN on torchvision)."""

    name: str = "custom"
    """A label saved with checkpoints."""
    backbone: Backbone = "resnet50"
    """Bottom-up network: a ResNet depth (spec 1.3: ResNet-50) or MobileNetV2 (:mod:`arti3d.detect.mobilenet`)."""
    norm: Norm = "frozen_bn"
    """Normalisation layers of the backbone: frozen BN (official), trainable BN or GroupNorm (from scratch)."""
    bn_eps: float = 1e-5
    """BatchNorm epsilon of the backbone (1e-3 for TensorFlow-trained MobileNetV2 weights)."""
    tf_same_padding: bool = False
    """TensorFlow "SAME" padding on the strided MobileNetV2 convolutions (TensorFlow-trained weights)."""
    stride_in_1x1: bool = True
    """Put the stage stride in the first 1x1 conv (detectron2 / official) instead of the 3x3 (torchvision)."""
    fpn_channels: int = 256
    """FPN output channels (spec 1.3: 256)."""
    input_format: Literal["rgb", "bgr"] = "bgr"
    """Channel order the network expects (official: BGR)."""
    pixel_mean: tuple[float, float, float] = (103.53, 116.28, 123.675)
    """Mean subtracted per channel in ``input_format`` order, 0-255 scale (spec 1.1.2)."""
    pixel_std: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Std divided per channel, 0-255 scale (official: 1, input stays 0-255)."""
    input_max_size_px: tuple[int, int] = (640, 480)
    """(width, height) box that frames are resized into, aspect ratio kept (official: 640x480)."""
    size_divisibility: int = 32
    """Padded batch size multiple in pixels."""
    anchor_sizes_px: tuple[int, ...] = (32, 64, 128, 256, 512)
    """One anchor size per level p2..p6 (spec 1.4)."""
    anchor_aspect_ratios: tuple[float, ...] = (0.5, 1.0, 2.0)
    """Anchor height / width ratios, in this order (spec 1.4)."""
    anchor_strides_px: tuple[int, ...] = (4, 8, 16, 32, 64)
    """Anchor grid strides per level (spec 1.10 item 3: p6 is 64, not image_size // feature_size)."""
    rpn_pre_nms_top_n_train: int = 2000
    """Proposals kept per level before NMS, training (spec 1.1.2)."""
    rpn_pre_nms_top_n_test: int = 1000
    """Proposals kept per level before NMS, inference."""
    rpn_post_nms_top_n_train: int = 1000
    """Proposals kept per image after NMS, training."""
    rpn_post_nms_top_n_test: int = 1000
    """Proposals kept per image after NMS, inference."""
    rpn_nms_iou: float = 0.7
    """RPN NMS IoU threshold."""
    rpn_batch_size_per_image: int = 256
    """Anchors sampled per image for the RPN loss."""
    roi_batch_size_per_image: int = 512
    """Proposals sampled per image for the box loss (spec 1.1.2)."""
    roi_positive_fraction: float = 0.25
    """Maximum foreground fraction of the sampled proposals."""
    box_pool_px: int = 7
    """Box RoIAlign output size (spec 1.5.1)."""
    box_pool_aligned: bool = True
    """Box RoIAlign half-pixel alignment (ROIAlignV2 in the official model)."""
    box_fc_dim: int = 1024
    """Width of the two box-head FC layers."""
    mask_pool_px: int = 14
    """Mask RoIAlign output size (spec 1.5.2)."""
    mask_num_conv: int = 4
    """Mask-head 3x3 convs."""
    mask_conv_dim: int = 256
    """Mask-head channels."""
    head_pool_px: int = 14
    """RoIAlign output size of the plane and axis heads (spec 1.5.3-1.5.4)."""
    head_num_conv: int = 4
    """3x3 convs in each plane / axis tower."""
    head_conv_dim: int = 256
    """Channels of the plane / axis towers."""
    head_fc_dim: int = 1024
    """FC width of the plane / axis towers."""
    depth_dim: int = 128
    """Depth-head channels (spec 1.6: 128)."""
    depth_out_dim: int = 64
    """Channels of the last depth-head decoder block (spec 1.6: 64)."""
    plane_frame: Literal["official", "camera"] = "official"
    """Frame of the plane-normal head's output: the official S-frame or our camera frame."""
    score_threshold: float = 0.7
    """Candidates with a class score at or below it are dropped inside the network, before masks and planes are
    computed (the authors' 0.7). ``arti3d run`` sets it to the run's ``--score-threshold``."""
    nms_iou: float = 0.5
    """Per-class NMS IoU threshold at inference."""
    detections_per_image: int = 100
    """Maximum detections per frame."""
    mask_threshold: float = 0.5
    """Mask probability threshold (>=, detectron2 paste)."""
    box_loss_beta: float = 0.0
    """Smooth-L1 beta of the box-regression loss (0 = L1 as detectron2)."""
    autocast_cpu_bf16: bool = False
    """Run inference under bfloat16 autocast on CPU, where the CPU runs bf16 natively
    (:func:`arti3d.detect.precision.cpu_runs_bf16`; elsewhere emulated bf16 is ~10x slower than fp32)."""

    def __post_init__(self) -> None:
        positive_ints = ("fpn_channels", "size_divisibility", "rpn_pre_nms_top_n_train", "rpn_pre_nms_top_n_test",
                         "rpn_post_nms_top_n_train", "rpn_post_nms_top_n_test", "rpn_batch_size_per_image",
                         "roi_batch_size_per_image", "box_pool_px", "box_fc_dim", "mask_pool_px", "mask_conv_dim",
                         "head_pool_px", "head_conv_dim", "head_fc_dim", "depth_dim", "depth_out_dim",
                         "detections_per_image")
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or value <= 0:
                raise ValueError(f"DetectorConfig.{name} must be a positive integer. Got {value!r}")
        for name in ("mask_num_conv", "head_num_conv"):
            if getattr(self, name) < 0:
                raise ValueError(f"DetectorConfig.{name} must be >= 0. Got {getattr(self, name)!r}")
        if len(self.anchor_sizes_px) != 5 or len(self.anchor_strides_px) != 5:
            raise ValueError("DetectorConfig.anchor_sizes_px and anchor_strides_px need one value per level p2..p6")
        if len(self.pixel_mean) != 3 or len(self.pixel_std) != 3 or min(self.pixel_std) <= 0:
            raise ValueError(f"DetectorConfig.pixel_mean/pixel_std must be 3 numbers (std > 0). "
                             f"Got {self.pixel_mean}, {self.pixel_std}")
        w, h = self.input_max_size_px
        if w < 32 or h < 32:
            raise ValueError(f"DetectorConfig.input_max_size_px must be at least 32x32. Got {self.input_max_size_px}")
        for name in ("score_threshold", "nms_iou", "rpn_nms_iou", "mask_threshold", "roi_positive_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"DetectorConfig.{name} must be in [0, 1]. Got {getattr(self, name)!r}")
        if not 0.0 < self.bn_eps < 1.0:
            raise ValueError(f"DetectorConfig.bn_eps must be in (0, 1). Got {self.bn_eps}")
        if self.tf_same_padding and self.backbone != "mobilenet_v2":
            raise ValueError("DetectorConfig.tf_same_padding applies to the mobilenet_v2 backbone only")
        if self.box_loss_beta < 0:
            raise ValueError(f"DetectorConfig.box_loss_beta must be >= 0. Got {self.box_loss_beta}")

    @property
    def score_thresh(self) -> float:
        """Deprecated name of :attr:`score_threshold` (removed in the next release)."""
        warnings.warn("DetectorConfig.score_thresh is deprecated; use score_threshold", DeprecationWarning,
                      stacklevel=2)
        return self.score_threshold

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> DetectorConfig:
        """Inverse of ``dataclasses.asdict``; lists become tuples, unknown keys are an error. Keys renamed since
        (:data:`RENAMED_KEYS`, as in weights files written before) are read under their new name."""
        data = renamed_keys(data)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"DetectorConfig: unknown keys {unknown}; valid keys are {sorted(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**values)  # type: ignore[arg-type]


def renamed_keys(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with the old names of :data:`RENAMED_KEYS` replaced by the new ones."""
    return {RENAMED_KEYS.get(k, k): v for k, v in values.items()}


#: The authors' architecture (spec 1.1.2-1.6), for the released checkpoint.
OFFICIAL = DetectorConfig(name="official")

#: CPU-first variant trained from scratch: ResNet-10 (one BasicBlock per stage) with BatchNorm, 96-channel
#: FPN, 7x7 pooled heads, fewer proposals, RGB input, bf16 autocast on CPU, camera-frame normals.
LITE = DetectorConfig(
    name="lite",
    backbone="resnet10",
    norm="bn",
    stride_in_1x1=False,
    fpn_channels=96,
    input_format="rgb",
    pixel_mean=(123.675, 116.28, 103.53),
    pixel_std=(58.395, 57.12, 57.375),
    input_max_size_px=(448, 336),
    rpn_pre_nms_top_n_train=600,
    rpn_pre_nms_top_n_test=300,
    rpn_post_nms_top_n_train=300,
    rpn_post_nms_top_n_test=100,
    rpn_batch_size_per_image=256,
    roi_batch_size_per_image=128,
    box_fc_dim=256,
    mask_num_conv=2,
    mask_conv_dim=96,
    head_pool_px=7,
    head_num_conv=2,
    head_conv_dim=64,
    head_fc_dim=256,
    depth_dim=48,
    depth_out_dim=32,
    plane_frame="camera",
    score_threshold=0.05,
    box_loss_beta=0.0,
    autocast_cpu_bf16=True,
)

#: ``lite`` on a MobileNetV2 backbone with frozen BatchNorm, for fine-tuning weights pretrained on real photos
#: (:mod:`arti3d.train.pretrained`): ImageNet as is, or the COCO SSD backbone with
#: ``dataclasses.replace(MOBILE, bn_eps=1e-3, tf_same_padding=True)``.
MOBILE = dataclasses.replace(LITE, name="mobile", backbone="mobilenet_v2", norm="frozen_bn")
#: ``mobile`` in the TensorFlow conventions of the COCO SSD MobileNetV2 weights: BatchNorm eps 1e-3, "SAME"
#: padding, inputs scaled to [-1, 1].
MOBILE_TF = dataclasses.replace(MOBILE, name="mobile-tf", bn_eps=1e-3, tf_same_padding=True,
                                pixel_mean=(127.5, 127.5, 127.5), pixel_std=(127.5, 127.5, 127.5))

#: Named presets (nerfstudio-style plain dict; variants via ``dataclasses.replace``).
PRESETS: dict[str, DetectorConfig] = {"official": OFFICIAL, "lite": LITE, "mobile": MOBILE,
                                     "mobile-tf": MOBILE_TF}
