"""MobileNetV2 bottom-up network (torchvision's ``mobilenet_v2().features``) for the detector's FPN.

Pixels: feature strides 4, 8, 16 and 32 of the padded network input. The four FPN inputs are the outputs of
``features[3]`` (24 channels, stride 4), ``features[6]`` (32, stride 8), ``features[13]`` (96, stride 16) and
``features[17]`` (320, stride 32); ``features[18]`` (the 1280-channel classifier conv) is not built.

Two weight families fit this layout one to one (loaded by :mod:`arti3d.train.pretrained`): torchvision-style
ImageNet weights (BatchNorm eps 1e-5, symmetric padding) and the TensorFlow model-zoo SSD MobileNetV2 COCO
backbone, whose outputs match only with BatchNorm eps 1e-3 and TensorFlow "SAME" padding on the stride-2
convolutions (pad 0 before and 1 after on an even input, :class:`SamePadConv2d`).
"""

from __future__ import annotations

import math
from functools import partial

import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models.mobilenetv2 import MobileNetV2
from torchvision.ops import FrozenBatchNorm2d

__all__ = ["MOBILENET_V2_CHANNELS", "MOBILENET_V2_RETURN_LAYERS", "SamePadConv2d", "mobilenet_v2_features"]

#: features index -> FPN input name, and the channels of those outputs.
MOBILENET_V2_RETURN_LAYERS = {"3": "0", "6": "1", "13": "2", "17": "3"}
MOBILENET_V2_CHANNELS = [24, 32, 96, 320]


class SamePadConv2d(nn.Conv2d):
    """A Conv2d with TensorFlow "SAME" padding (computed from the input size; extra pixel after)."""

    def forward(self, input: Tensor) -> Tensor:  # noqa: A002 - nn.Conv2d's own argument name
        pads = []
        for size, k, s, d in zip(input.shape[-2:], self.kernel_size, self.stride, self.dilation, strict=True):
            out = math.ceil(size / s)
            total = max((out - 1) * s + (k - 1) * d + 1 - size, 0)
            pads.append((total // 2, total - total // 2))
        x = F.pad(input, (pads[1][0], pads[1][1], pads[0][0], pads[0][1]))
        return F.conv2d(x, self.weight, self.bias, self.stride, 0, self.dilation, self.groups)


def mobilenet_v2_features(*, frozen_bn: bool = True, bn_eps: float = 1e-5, tf_same_padding: bool = False,
                          ) -> nn.Sequential:
    """``features[0..17]`` of torchvision's MobileNetV2 (width 1.0), freshly initialised.

    Args:
        frozen_bn: FrozenBatchNorm2d (pretrained statistics kept; batch size 2 cannot estimate them) instead of
            trainable BatchNorm.
        bn_eps: BatchNorm epsilon (1e-3 for TensorFlow weights).
        tf_same_padding: TensorFlow "SAME" padding on the strided convolutions.
    """
    norm = partial(FrozenBatchNorm2d if frozen_bn else nn.BatchNorm2d, eps=bn_eps)
    features = MobileNetV2(norm_layer=norm).features[:18]
    if tf_same_padding:
        for module in features.modules():
            if isinstance(module, nn.Conv2d) and module.stride != (1, 1):
                module.__class__ = SamePadConv2d
                module.padding = (0, 0)
    return features
