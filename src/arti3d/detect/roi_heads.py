"""The one torchvision ``RoIHeads`` subclass: box branch plus class-agnostic mask, plane and axis heads.

Pixels are those of the padded network input. Training follows spec 1.5: GT boxes are appended to the
proposals, matched at IoU 0.5, sampled, and every ``gt_*`` field of the matched GT is copied to each
foreground proposal; the extra heads pool on the *proposal* boxes. At inference they pool on the kept
detections. Which losses are computed is chosen per call with ``tasks`` (the training stages).
"""

from __future__ import annotations

from collections.abc import Collection

import torch
from torch import Tensor, nn
from torchvision.models.detection.roi_heads import RoIHeads, project_masks_on_boxes

from arti3d.detect import losses as L
from arti3d.detect.heads import AxisHead, LevelRoIAlign, PlaneHead

__all__ = ["ALL_TASKS", "ArtiRoIHeads"]

#: Loss groups; a training stage enables a subset.
ALL_TASKS: frozenset[str] = frozenset({"rpn", "box", "mask", "plane", "axis", "depth"})


class ArtiRoIHeads(RoIHeads):
    """Box head + predictor, mask head + predictor (one channel), plane head and axis head.

    Args:
        box_roi_pool, mask_roi_pool, head_roi_pool: poolers for the box, mask and plane/axis branches.
        box_head, box_predictor, mask_head, mask_predictor: torchvision modules (3 box classes, 1 mask class).
        plane_head, axis_head: our heads.
        box_loss_beta: smooth-L1 beta of the box regression (0 = L1).
        Remaining keyword arguments as torchvision's ``RoIHeads``.
    """

    def __init__(self, *, box_roi_pool: LevelRoIAlign, box_head: nn.Module, box_predictor: nn.Module,
                 mask_roi_pool: LevelRoIAlign, mask_head: nn.Module, mask_predictor: nn.Module,
                 head_roi_pool: LevelRoIAlign, plane_head: PlaneHead, axis_head: AxisHead,
                 batch_size_per_image: int, positive_fraction: float, score_thresh: float, nms_thresh: float,
                 detections_per_img: int, box_loss_beta: float = 0.0) -> None:
        super().__init__(box_roi_pool, box_head, box_predictor, 0.5, 0.5, batch_size_per_image, positive_fraction,
                         (10.0, 10.0, 5.0, 5.0), score_thresh, nms_thresh, detections_per_img,
                         mask_roi_pool=mask_roi_pool, mask_head=mask_head, mask_predictor=mask_predictor)
        self.head_roi_pool = head_roi_pool
        self.plane_head = plane_head
        self.axis_head = axis_head
        self.box_loss_beta = box_loss_beta

    # ------------------------------------------------------------------ training
    def _training(self, features: list[Tensor], proposals: list[Tensor], targets: list[dict[str, Tensor]],
                  tasks: Collection[str]) -> dict[str, Tensor]:
        proposals, matched_idxs, labels, regression_targets = self.select_training_samples(proposals, targets)
        losses: dict[str, Tensor] = {}
        if "box" in tasks:
            x = self.box_head(self.box_roi_pool(features, proposals))
            class_logits, box_regression = self.box_predictor(x)
            fg_target = None
            if any("fg_target" in t for t in targets):  # soft class targets of possibly static parts
                # An image without the key, or without parts (matched_idxs all 0 then), keeps targets of 1.
                fg_target = torch.cat([t["fg_target"][idx] if "fg_target" in t and t["fg_target"].numel() else
                                       torch.ones(idx.shape, device=idx.device)
                                       for t, idx in zip(targets, matched_idxs, strict=True)])
            losses["loss_cls"], losses["loss_box_reg"] = L.box_losses(
                class_logits, box_regression, torch.cat(labels), torch.cat(regression_targets), self.box_loss_beta,
                fg_target)
        if not {"mask", "plane", "axis"} & set(tasks):
            return losses
        fg_props, fg_idx, fg_img = [], [], []
        for i, (props, lab, idx) in enumerate(zip(proposals, labels, matched_idxs, strict=True)):
            pos = torch.nonzero(lab > 0).squeeze(1)
            fg_props.append(props[pos])
            fg_idx.append(idx[pos])
            fg_img.append(torch.full_like(pos, i))

        def gather(key: str) -> Tensor:
            return torch.cat([t[key][idx] for t, idx in zip(targets, fg_idx, strict=True)])

        if "mask" in tasks:
            logits = self.mask_predictor(self.mask_head(self.mask_roi_pool(features, fg_props)))
            size = logits.shape[-1]
            mask_targets = [project_masks_on_boxes(t["masks"], p, idx, size) if p.numel() else p.new_zeros((0, size,
                            size)) for t, p, idx in zip(targets, fg_props, fg_idx, strict=True)]
            losses["loss_mask"] = L.mask_loss(logits, torch.cat(mask_targets), gather("mask_valid"))
        if {"plane", "axis"} & set(tasks):
            pooled = self.head_roi_pool(features, fg_props)
            if "plane" in tasks:
                losses["loss_plane"] = L.plane_loss(self.plane_head(pooled), gather("normals"), gather("normal_valid"))
            if "axis" in tasks:
                rot, tran = self.axis_head(pooled)
                losses["loss_rot_axis"] = L.rotation_axis_loss(rot, gather("rot_axis"))
                losses["loss_tran_axis"] = L.translation_axis_loss(tran, gather("tran_axis"))
        return losses

    # ------------------------------------------------------------------ inference
    def _inference(self, features: list[Tensor], proposals: list[Tensor],
                   image_shapes: list[tuple[int, int]]) -> list[dict[str, Tensor]]:
        x = self.box_head(self.box_roi_pool(features, proposals))
        class_logits, box_regression = self.box_predictor(x)
        boxes, scores, labels = self.postprocess_detections(class_logits.float(), box_regression.float(), proposals,
                                                            image_shapes)
        counts = [b.shape[0] for b in boxes]
        mask_probs = self.mask_predictor(self.mask_head(self.mask_roi_pool(features, boxes))).float().sigmoid()
        pooled = self.head_roi_pool(features, boxes)
        normals = self.plane_head(pooled)
        rot, tran = self.axis_head(pooled)
        out = []
        for b, s, lab, m, n, r, t in zip(boxes, scores, labels, mask_probs.split(counts), normals.split(counts),
                                         rot.split(counts), tran.split(counts), strict=True):
            out.append({"boxes": b, "scores": s, "labels": lab, "mask_probs": m[:, 0], "normals": n,
                        "rot_axis": r, "tran_axis": t})
        return out

    def forward(self, features: list[Tensor], proposals: list[Tensor],
                image_shapes: list[tuple[int, int]], targets: list[dict[str, Tensor]] | None = None,
                tasks: Collection[str] = ALL_TASKS) -> tuple[list[dict[str, Tensor]], dict[str, Tensor]]:
        """Training: ({}, losses); inference: (per-image dicts of boxes, scores, labels, mask_probs (N, M, M),
        normals (N, 3), rot_axis (N, 3), tran_axis (N, 2)), {})."""
        if self.training:
            if targets is None:
                raise ValueError("ArtiRoIHeads needs targets in training mode")
            return [], self._training(features, proposals, targets, tasks)
        return self._inference(features, proposals, image_shapes), {}
