"""Network heads added to torchvision's Mask R-CNN parts: plane normal, rotation / translation axis, depth.

Also the two detectron2 behaviours torchvision lacks (spec 1.10): a multi-level RoIAlign pooler with a
choice of ``aligned`` and ``sampling_ratio``, and an anchor generator with unrounded cell anchors and fixed
strides. Pixels are those of the (padded) network input; depth is in metres. Sub-module names follow the
official detectron2 model (spec Appendix A) so that the released checkpoint loads by name.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.image_list import ImageList
from torchvision.ops import roi_align

__all__ = ["AxisHead", "DepthHead", "FixedStrideAnchorGenerator", "LevelRoIAlign", "PlaneHead"]


class LevelRoIAlign(nn.Module):
    """RoIAlign over FPN levels p2..p5, each box pooled from one level (detectron2 ``ROIPooler``).

    Level k = clamp(floor(4 + log2(sqrt(area) / 224 + 1e-8)), 2, 5) (spec 1.5), scale 1 / stride.
    """

    def __init__(self, output_px: int, *, sampling_ratio: int, aligned: bool,
                 strides_px: tuple[int, ...] = (4, 8, 16, 32)) -> None:
        super().__init__()
        self.output_px = output_px
        self.sampling_ratio = sampling_ratio
        self.aligned = aligned
        self.strides_px = strides_px
        self.min_level = round(math.log2(strides_px[0]))

    def levels(self, boxes: Tensor) -> Tensor:
        """Index into ``strides_px`` of the level each (N, 4) box is pooled from."""
        size = torch.sqrt(((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])).clamp(min=0))
        level = torch.floor(4 + torch.log2(size / 224 + 1e-8))
        return (level.clamp(self.min_level, self.min_level + len(self.strides_px) - 1) - self.min_level).long()

    def forward(self, features: list[Tensor], boxes: list[Tensor]) -> Tensor:
        """Pool (sum N_i, C, P, P) features for the boxes of every image (list of (N_i, 4) xyxy)."""
        rois = torch.cat([torch.cat([torch.full_like(b[:, :1], i), b], dim=1) for i, b in enumerate(boxes)])
        channels = features[0].shape[1]
        out = features[0].new_zeros((rois.shape[0], channels, self.output_px, self.output_px))
        if rois.shape[0] == 0:
            return out
        levels = self.levels(rois[:, 1:])
        for k, stride in enumerate(self.strides_px):
            idx = torch.nonzero(levels == k).squeeze(1)
            if idx.numel() == 0:
                continue
            pooled = roi_align(features[k], rois[idx].to(features[k].dtype), self.output_px,
                               spatial_scale=1.0 / stride, sampling_ratio=self.sampling_ratio, aligned=self.aligned)
            out = out.to(pooled.dtype)
            out[idx] = pooled
        return out


class FixedStrideAnchorGenerator(AnchorGenerator):
    """torchvision's anchor grid with detectron2's unrounded cell anchors and fixed per-level strides.

    Cell anchor for size s and ratio a (h / w): w = s / sqrt(a), h = s * sqrt(a), box (-w/2, -h/2, w/2, h/2),
    centres at (i * stride, j * stride) (offset 0), location-major then anchor order (spec 1.4).
    """

    def __init__(self, sizes_px: tuple[int, ...], aspect_ratios: tuple[float, ...], strides_px: tuple[int, ...]):
        super().__init__(sizes=tuple((s,) for s in sizes_px), aspect_ratios=(tuple(aspect_ratios),) * len(sizes_px))
        self.strides_px = tuple(strides_px)
        self.cell_anchors = [self.unrounded_cell_anchors(s, aspect_ratios) for s in sizes_px]

    @staticmethod
    def unrounded_cell_anchors(size_px: float, aspect_ratios: tuple[float, ...],
                               device: torch.device | str = "cpu") -> Tensor:
        """(A, 4) zero-centred anchors of one size, float32."""
        ratios = torch.as_tensor(aspect_ratios, dtype=torch.float64, device=device)
        w = torch.sqrt(size_px * size_px / ratios)
        h = ratios * w
        return (torch.stack([-w, -h, w, h], dim=1) / 2).to(torch.float32)

    def forward(self, image_list: ImageList, feature_maps: list[Tensor]) -> list[Tensor]:
        grid_sizes = [list(fm.shape[-2:]) for fm in feature_maps]
        device = feature_maps[0].device
        self.set_cell_anchors(torch.float32, device)
        strides = [[torch.tensor(s, device=device), torch.tensor(s, device=device)] for s in self.strides_px]
        per_level = self.grid_anchors(grid_sizes, strides)
        all_anchors = torch.cat(per_level)
        return [all_anchors for _ in image_list.image_sizes]


def _msra(conv: nn.Conv2d) -> None:
    nn.init.kaiming_normal_(conv.weight, mode="fan_out", nonlinearity="relu")
    if conv.bias is not None:
        nn.init.zeros_(conv.bias)


def _xavier(fc: nn.Linear) -> None:
    nn.init.kaiming_uniform_(fc.weight, a=1)  # detectron2 c2_xavier_fill
    nn.init.zeros_(fc.bias)


class _Towers(nn.Module):
    """Shared helpers: named conv stacks followed by one FC (detectron2 ``PlaneRCNNConvFCHead`` layout)."""

    def _tower(self, prefix: str, in_channels: int, num_conv: int, conv_dim: int, pool_px: int, fc_dim: int) -> None:
        channels = in_channels
        for i in range(1, num_conv + 1):
            conv = nn.Conv2d(channels, conv_dim, 3, padding=1)
            _msra(conv)
            setattr(self, f"{prefix}_conv{i}", conv)
            channels = conv_dim
        fc = nn.Linear(channels * pool_px * pool_px, fc_dim)
        _xavier(fc)
        setattr(self, f"{prefix}_fc1", fc)

    def _run(self, prefix: str, num_conv: int, x: Tensor) -> Tensor:
        for i in range(1, num_conv + 1):
            x = F.relu(getattr(self, f"{prefix}_conv{i}")(x))
        return F.relu(getattr(self, f"{prefix}_fc1")(torch.flatten(x, 1)))


class PlaneHead(_Towers):
    """Plane-normal head: convs -> FC -> 3 numbers -> L2-normalised unit normal (spec 1.5.3)."""

    def __init__(self, in_channels: int, *, num_conv: int, conv_dim: int, pool_px: int, fc_dim: int) -> None:
        super().__init__()
        self.num_conv = num_conv
        self._tower("plane", in_channels, num_conv, conv_dim, pool_px, fc_dim)
        self.param_pred = nn.Linear(fc_dim, 3)

    def forward(self, x: Tensor) -> Tensor:
        """(N, C, P, P) pooled features -> (N, 3) unit normals in the head's frame."""
        return F.normalize(self.param_pred(self._run("plane", self.num_conv, x)).float(), dim=1)


class AxisHead(_Towers):
    """Two towers: rotation [sin t, cos t] (unit) + offset p / 100, translation [sin t, cos t] (spec 1.5.4)."""

    def __init__(self, in_channels: int, *, num_conv: int, conv_dim: int, pool_px: int, fc_dim: int) -> None:
        super().__init__()
        self.num_conv = num_conv
        self._tower("axis_R", in_channels, num_conv, conv_dim, pool_px, fc_dim)
        self._tower("axis_T", in_channels, num_conv, conv_dim, pool_px, fc_dim)
        self.rotation = nn.Linear(fc_dim, 2)
        self.offset = nn.Linear(fc_dim, 1)
        self.translation = nn.Linear(fc_dim, 2)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """(N, C, P, P) -> rotation (N, 3) [sin, cos, p / 100] and translation (N, 2) [sin, cos]."""
        r = self._run("axis_R", self.num_conv, x)
        t = self._run("axis_T", self.num_conv, x)
        rot = torch.cat([F.normalize(self.rotation(r).float(), dim=1), self.offset(r).float()], dim=1)
        return rot, F.normalize(self.translation(t).float(), dim=1)


def _conv_block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout, eps=1e-3, momentum=0.01),
                         nn.LeakyReLU(0.01))


def _deconv_block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv2d(cin, cout, 3, padding=1),
                         nn.BatchNorm2d(cout, eps=1e-3, momentum=0.01), nn.ReLU())


class DepthHead(nn.Module):
    """FPN decoder to a metric depth map (spec 1.6), generalised from 480x640 to any padded input size.

    The official code resizes the p6 branch to 15x20 and the output to 480x640; here they are resized to
    p5's size and to the padded input size, which is the same thing at 640x480.
    """

    conv1: nn.Sequential  # conv1..conv5 are set by name in __init__

    def __init__(self, in_channels: int, *, dim: int, out_dim: int) -> None:
        super().__init__()
        for i in range(1, 6):
            setattr(self, f"conv{i}", _conv_block(in_channels, dim))
        self.deconv1 = _deconv_block(dim, dim)
        self.deconv2 = _deconv_block(2 * dim, dim)
        self.deconv3 = _deconv_block(2 * dim, dim)
        self.deconv4 = _deconv_block(2 * dim, dim)
        self.deconv5 = _deconv_block(2 * dim, out_dim)
        self.depth_pred = nn.Conv2d(out_dim, 1, 3, padding=1)

    def forward(self, features: list[Tensor], out_hw: tuple[int, int]) -> Tensor:
        """Features [p2, p3, p4, p5, p6] -> (B, H, W) depth in metres at ``out_hw``."""
        p2, p3, p4, p5, p6 = features
        x = self.deconv1(self.conv1(p6))
        x = F.interpolate(x, size=p5.shape[-2:], mode="bilinear", align_corners=False)
        for i, p in ((2, p5), (3, p4), (4, p3), (5, p2)):
            skip = getattr(self, f"conv{i}")(p)
            if x.shape[-2:] != skip.shape[-2:]:
                x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = getattr(self, f"deconv{i}")(torch.cat([skip, x], dim=1))
        depth = self.depth_pred(x)
        depth = F.interpolate(depth.float(), size=out_hw, mode="bilinear", align_corners=False)
        return depth[:, 0]
