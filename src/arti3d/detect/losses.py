"""Loss functions of the detector (pure functions of tensors). Pixels of the network input, depth in metres.

Which official behaviour is followed (spec 1.4-1.6):
* box regression: L1 (smooth-L1 with ``beta`` = 0, detectron2) summed over foreground GT-class deltas and
  divided by the number of sampled proposals; classification: mean cross entropy.
* the RPN losses are torchvision's (BCE + smooth-L1 beta 1/9 over the sampled anchors), not detectron2's L1:
  a documented difference (spec 1.10 item 7) that only matters when re-training.
* mask: class-agnostic BCE-with-logits over the M x M targets of foreground proposals (mean).
* plane: L1 between unit normals, summed over components, divided by the number of foreground proposals
  (the code's choice; the paper says L2).
* rotation axis: L1 on [sin, cos, p / 100], mean over the valid entries; translation axis: L1 on the
  double-angle map (2 s c, c^2 - s^2), mean over the valid entries.
* depth: masked L1, mask = target > 1e-4, sum / max(#valid, 1).
A loss with no valid target is 0 * (sum of the predictions) so that the graph stays connected.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = [
    "box_losses",
    "depth_loss",
    "double_angle",
    "mask_loss",
    "plane_loss",
    "rotation_axis_loss",
    "translation_axis_loss",
]


def _zero(pred: Tensor) -> Tensor:
    return pred.sum() * 0.0


def box_losses(class_logits: Tensor, box_regression: Tensor, labels: Tensor, regression_targets: Tensor,
               beta: float = 0.0, fg_target: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """(classification, regression) losses of the box head.

    Args:
        class_logits: (N, K) logits incl. background column 0.
        box_regression: (N, 4 K) class-specific deltas.
        labels: (N,) int64 class per sampled proposal (0 background).
        regression_targets: (N, 4) encoded targets of the matched GT.
        beta: smooth-L1 beta (0 = L1).
        fg_target: (N,) target probability of the label's class for foreground proposals (the rest of the
            target goes to background); None = 1 everywhere, plain cross entropy.
    """
    if fg_target is None:
        loss_cls = F.cross_entropy(class_logits.float(), labels)
    else:
        logp = F.log_softmax(class_logits.float(), dim=1)
        q = torch.where(labels > 0, fg_target.to(logp.dtype), torch.ones_like(logp[:, 0]))
        picked = logp.gather(1, labels[:, None])[:, 0]
        loss_cls = -(q * picked + (1.0 - q) * logp[:, 0]).mean()
    pos = torch.nonzero(labels > 0).squeeze(1)
    deltas = box_regression.float().reshape(box_regression.shape[0], -1, 4)[pos, labels[pos]]
    if beta > 0:
        reg = F.smooth_l1_loss(deltas, regression_targets[pos], beta=beta, reduction="sum")
    else:
        reg = F.l1_loss(deltas, regression_targets[pos], reduction="sum")
    return loss_cls, reg / max(labels.numel(), 1)


def mask_loss(mask_logits: Tensor, mask_targets: Tensor, valid: Tensor) -> Tensor:
    """Class-agnostic mask BCE. ``mask_logits`` (N, 1, M, M), ``mask_targets`` (N, M, M) in [0, 1], ``valid`` (N,)."""
    keep = valid.bool()
    if not bool(keep.any()):
        return _zero(mask_logits)
    return F.binary_cross_entropy_with_logits(mask_logits[keep, 0].float(), mask_targets[keep].float())


def plane_loss(pred_normals: Tensor, gt_normals: Tensor, valid: Tensor) -> Tensor:
    """L1 between unit normals (N, 3), summed over components, / number of foreground proposals."""
    keep = valid.bool()
    if not bool(keep.any()):
        return _zero(pred_normals)
    gt = F.normalize(gt_normals[keep].float(), dim=1)
    return F.l1_loss(pred_normals[keep], gt, reduction="sum") / max(pred_normals.shape[0], 1)


def rotation_axis_loss(pred: Tensor, target: Tensor) -> Tensor:
    """L1 on [sin, cos, p / 100]; ``pred`` (N, 3), ``target`` (N, 4) with column 3 the validity flag."""
    keep = target[:, 3] > 0.5
    if not bool(keep.any()):
        return _zero(pred)
    return F.l1_loss(pred[keep], target[keep, :3].to(pred.dtype))


def double_angle(sin_cos: Tensor) -> Tensor:
    """(s, c) -> (sin 2t, cos 2t) = (2 s c, c^2 - s^2) for (N, 2) inputs."""
    s, c = sin_cos[:, 0], sin_cos[:, 1]
    return torch.stack([2 * s * c, c * c - s * s], dim=1)


def translation_axis_loss(pred: Tensor, target: Tensor) -> Tensor:
    """L1 on doubled angles; ``pred`` (N, 2) [sin, cos], ``target`` (N, 4) with column 3 the validity flag."""
    keep = target[:, 3] > 0.5
    if not bool(keep.any()):
        return _zero(pred)
    return F.l1_loss(double_angle(pred[keep]), double_angle(target[keep, :2].to(pred.dtype)))


def depth_loss(pred_m: Tensor, target_m: Tensor) -> Tensor:
    """Masked L1 between (B, H, W) depth maps in metres; pixels with target <= 1e-4 are ignored."""
    valid = (target_m > 1e-4).to(pred_m.dtype)
    return ((pred_m - target_m).abs() * valid).sum() / valid.sum().clamp(min=1.0)
