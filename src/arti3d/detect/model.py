"""``build_model(cfg)``: 3DADN (the authors' ``PlaneRCNN``) assembled from torchvision parts and our heads.

Input: a list of RGB float tensors (3, H, W) in [0, 1], already resized by the caller (pixels of the
network input). The model normalises them (channel order, mean and std of the config), pads them to a
multiple of ``size_divisibility`` and runs backbone + FPN -> RPN -> RoI heads, plus the depth head.
Outputs are in the same input pixels; depth maps are metres at the padded input size.
"""

from __future__ import annotations

from collections.abc import Collection

import torch
from torch import Tensor, nn
from torchvision.models import resnet
from torchvision.models.detection.backbone_utils import BackboneWithFPN
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.image_list import ImageList
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.models.detection.rpn import RegionProposalNetwork, RPNHead
from torchvision.ops import FrozenBatchNorm2d
from torchvision.ops.feature_pyramid_network import LastLevelMaxPool

from arti3d.detect.config import NUM_CLASSES, DetectorConfig
from arti3d.detect.heads import AxisHead, DepthHead, FixedStrideAnchorGenerator, LevelRoIAlign, PlaneHead
from arti3d.detect.losses import depth_loss
from arti3d.detect.mobilenet import MOBILENET_V2_CHANNELS, MOBILENET_V2_RETURN_LAYERS, mobilenet_v2_features
from arti3d.detect.roi_heads import ALL_TASKS, ArtiRoIHeads

__all__ = ["ArtiRCNN", "build_model", "model_from_state_dict"]

_FEATURES = ("0", "1", "2", "3", "pool")


class ArtiRCNN(nn.Module):
    """Backbone + FPN, RPN, RoI heads and depth head (spec 1.2), each passed in.

    Args:
        cfg: the configuration (normalisation and padding are read from it).
        backbone: module returning an ordered dict of 5 feature maps (p2..p6).
        rpn: torchvision ``RegionProposalNetwork``.
        roi_heads: :class:`ArtiRoIHeads`.
        depth_head: :class:`DepthHead`.
    """

    def __init__(self, cfg: DetectorConfig, backbone: nn.Module, rpn: RegionProposalNetwork,
                 roi_heads: ArtiRoIHeads, depth_head: DepthHead) -> None:
        super().__init__()
        self.cfg = cfg
        self.backbone = backbone
        self.rpn = rpn
        self.roi_heads = roi_heads
        self.depth_head = depth_head
        self.reset_constants()

    channel_order: torch.Tensor  # buffers made by reset_constants
    pixel_mean: torch.Tensor
    pixel_std: torch.Tensor

    def reset_constants(self, device: torch.device | str = "cpu") -> None:
        """(Re)create the tensors that are not in the state dict: normalisation constants, cell anchors."""
        cfg = self.cfg
        order = [2, 1, 0] if cfg.input_format == "bgr" else [0, 1, 2]
        self.register_buffer("channel_order", torch.tensor(order, device=device), persistent=False)
        self.register_buffer("pixel_mean", torch.tensor(cfg.pixel_mean, device=device).view(3, 1, 1), persistent=False)
        self.register_buffer("pixel_std", torch.tensor(cfg.pixel_std, device=device).view(3, 1, 1), persistent=False)
        gen = self.rpn.anchor_generator
        gen.cell_anchors = [FixedStrideAnchorGenerator.unrounded_cell_anchors(size, cfg.anchor_aspect_ratios, device)
                            for size in cfg.anchor_sizes_px]

    def preprocess(self, images: list[Tensor]) -> ImageList:
        """Normalise and pad RGB [0, 1] images into one batch."""
        sizes = [(int(im.shape[-2]), int(im.shape[-1])) for im in images]
        div = self.cfg.size_divisibility
        h = max(s[0] for s in sizes)
        w = max(s[1] for s in sizes)
        h, w = -(-h // div) * div, -(-w // div) * div
        batch = images[0].new_zeros((len(images), 3, h, w))
        for i, im in enumerate(images):
            x = (im[self.channel_order] * 255.0 - self.pixel_mean) / self.pixel_std
            batch[i, :, : x.shape[1], : x.shape[2]] = x
        return ImageList(batch, sizes)

    def forward(self, images: list[Tensor], targets: list[dict[str, Tensor]] | None = None,
                tasks: Collection[str] = ALL_TASKS) -> dict[str, Tensor] | list[dict[str, Tensor]]:
        """Training: dict of losses for ``tasks``. Inference: per-image dicts (see ``ArtiRoIHeads``) + ``depth``."""
        batch = self.preprocess(images)
        feats = self.backbone(batch.tensors)
        levels = [feats[k] for k in _FEATURES]
        if self.training:
            if targets is None:
                raise ValueError("ArtiRCNN needs targets in training mode")
            proposals, rpn_losses = self.rpn(batch, dict(zip(_FEATURES, levels, strict=True)), targets)
            losses = dict(rpn_losses) if "rpn" in tasks else {}
            _, roi_losses = self.roi_heads(levels[:4], proposals, batch.image_sizes, targets, tasks)
            losses.update(roi_losses)
            if "depth" in tasks and any("depth" in t for t in targets):
                # Images without a depth map (real photos) keep an all-zero target: ignored by the loss.
                pred = self.depth_head(levels, tuple(batch.tensors.shape[-2:]))
                gt = pred.new_zeros(pred.shape)
                for i, t in enumerate(targets):
                    if "depth" in t:
                        gt[i, : t["depth"].shape[0], : t["depth"].shape[1]] = t["depth"]
                losses["loss_depth"] = depth_loss(pred.float(), gt)
            return losses
        proposals, _ = self.rpn(batch, dict(zip(_FEATURES, levels, strict=True)))
        detections, _ = self.roi_heads(levels[:4], proposals, batch.image_sizes)
        depth = self.depth_head(levels, tuple(batch.tensors.shape[-2:]))
        for det, d, (h, w) in zip(detections, depth, batch.image_sizes, strict=True):
            det["depth"] = d[:h, :w].float()
        return detections


def _norm_layer(cfg: DetectorConfig) -> type[nn.Module] | object:
    match cfg.norm:
        case "frozen_bn":
            return FrozenBatchNorm2d
        case "bn":
            return nn.BatchNorm2d
        case "gn":
            return lambda channels: nn.GroupNorm(min(32, channels // 4), channels)
    raise ValueError(f"DetectorConfig.norm: unknown {cfg.norm!r}")


def _bottom_up(cfg: DetectorConfig) -> tuple[resnet.ResNet, list[int]]:
    norm = _norm_layer(cfg)
    match cfg.backbone:
        case "resnet50":
            net = resnet.resnet50(weights=None, norm_layer=norm)
            channels = [256, 512, 1024, 2048]
        case "resnet18":
            net = resnet.resnet18(weights=None, norm_layer=norm)
            channels = [64, 128, 256, 512]
        case "resnet10":
            net = resnet.ResNet(resnet.BasicBlock, [1, 1, 1, 1], norm_layer=norm)
            channels = [64, 128, 256, 512]
        case _:
            raise ValueError(f"DetectorConfig.backbone: unknown {cfg.backbone!r}")
    if cfg.stride_in_1x1 and cfg.backbone == "resnet50":
        for layer in (net.layer2, net.layer3, net.layer4):
            block = layer[0]
            block.conv1.stride = (2, 2)
            block.conv2.stride = (1, 1)
    return net, channels


def build_backbone(cfg: DetectorConfig) -> BackboneWithFPN:
    """Bottom-up network (ResNet or MobileNetV2) + FPN (p2..p5) + max-pool p6 (spec 1.3)."""
    if cfg.backbone == "mobilenet_v2":
        features = mobilenet_v2_features(frozen_bn=cfg.norm == "frozen_bn", bn_eps=cfg.bn_eps,
                                         tf_same_padding=cfg.tf_same_padding)
        if cfg.norm == "gn":
            raise ValueError("DetectorConfig.norm 'gn' is not available for the mobilenet_v2 backbone")
        return BackboneWithFPN(features, MOBILENET_V2_RETURN_LAYERS, MOBILENET_V2_CHANNELS, cfg.fpn_channels,
                               extra_blocks=LastLevelMaxPool())
    net, channels = _bottom_up(cfg)
    return BackboneWithFPN(net, {f"layer{i + 1}": str(i) for i in range(4)}, channels, cfg.fpn_channels,
                           extra_blocks=LastLevelMaxPool())


def build_model(cfg: DetectorConfig) -> ArtiRCNN:
    """The full detector for ``cfg`` with freshly initialised weights (never downloads anything)."""
    c = cfg.fpn_channels
    anchors = FixedStrideAnchorGenerator(cfg.anchor_sizes_px, cfg.anchor_aspect_ratios, cfg.anchor_strides_px)
    rpn = RegionProposalNetwork(
        anchors, RPNHead(c, len(cfg.anchor_aspect_ratios)), fg_iou_thresh=0.7, bg_iou_thresh=0.3,
        batch_size_per_image=cfg.rpn_batch_size_per_image, positive_fraction=0.5,
        pre_nms_top_n={"training": cfg.rpn_pre_nms_top_n_train, "testing": cfg.rpn_pre_nms_top_n_test},
        post_nms_top_n={"training": cfg.rpn_post_nms_top_n_train, "testing": cfg.rpn_post_nms_top_n_test},
        nms_thresh=cfg.rpn_nms_iou, score_thresh=0.0)
    roi_heads = ArtiRoIHeads(
        box_roi_pool=LevelRoIAlign(cfg.box_pool_px, sampling_ratio=0, aligned=cfg.box_pool_aligned),
        box_head=TwoMLPHead(c * cfg.box_pool_px**2, cfg.box_fc_dim),
        box_predictor=FastRCNNPredictor(cfg.box_fc_dim, NUM_CLASSES),
        mask_roi_pool=LevelRoIAlign(cfg.mask_pool_px, sampling_ratio=2, aligned=False),
        mask_head=MaskRCNNHeads(c, [cfg.mask_conv_dim] * cfg.mask_num_conv, 1),
        mask_predictor=MaskRCNNPredictor(cfg.mask_conv_dim if cfg.mask_num_conv else c, cfg.mask_conv_dim, 1),
        head_roi_pool=LevelRoIAlign(cfg.head_pool_px, sampling_ratio=0, aligned=False),
        plane_head=PlaneHead(c, num_conv=cfg.head_num_conv, conv_dim=cfg.head_conv_dim, pool_px=cfg.head_pool_px,
                             fc_dim=cfg.head_fc_dim),
        axis_head=AxisHead(c, num_conv=cfg.head_num_conv, conv_dim=cfg.head_conv_dim, pool_px=cfg.head_pool_px,
                           fc_dim=cfg.head_fc_dim),
        batch_size_per_image=cfg.roi_batch_size_per_image, positive_fraction=cfg.roi_positive_fraction,
        score_thresh=cfg.score_threshold, nms_thresh=cfg.nms_iou, detections_per_img=cfg.detections_per_image,
        box_loss_beta=cfg.box_loss_beta)
    logits = roi_heads.mask_predictor.mask_fcn_logits
    nn.init.normal_(logits.weight, std=0.001)  # detectron2's mask predictor init (spec 1.5.2)
    nn.init.zeros_(logits.bias)
    depth_head = DepthHead(c, dim=cfg.depth_dim, out_dim=cfg.depth_out_dim)
    return ArtiRCNN(cfg, build_backbone(cfg), rpn, roi_heads, depth_head)


def model_from_state_dict(cfg: DetectorConfig, state: dict[str, Tensor]) -> ArtiRCNN:
    """The model of ``cfg`` holding ``state`` (strict), built without initialising weights first (fast).

    The modules are created on the meta device, the state dict's tensors are assigned to them, and the
    constants outside the state dict are recreated; RuntimeError if keys or shapes do not match.
    """
    with torch.device("meta"):
        model = build_model(cfg)
    model.load_state_dict(state, strict=True, assign=True)
    model.reset_constants()
    leftover = [n for n, t in [*model.named_parameters(), *model.named_buffers()] if t.is_meta]
    if leftover:
        raise RuntimeError(f"tensors not provided by the state dict: {leftover}")
    return model
