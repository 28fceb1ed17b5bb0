"""Poolers, anchors, heads and losses of the detector (hand-computed values and slow loop references)."""

from __future__ import annotations

import math

import pytest
import torch
from torchvision.models.detection.image_list import ImageList
from torchvision.ops import roi_align

from arti3d.detect import losses as L
from arti3d.detect.heads import AxisHead, DepthHead, FixedStrideAnchorGenerator, LevelRoIAlign, PlaneHead


def test_cell_anchors_are_not_rounded():
    gen = FixedStrideAnchorGenerator((32, 64, 128, 256, 512), (0.5, 1.0, 2.0), (4, 8, 16, 32, 64))
    a = gen.cell_anchors[0]
    # spec 1.10 item 3: size 32 ratio 0.5 -> (-22.63, -11.31, 22.63, 11.31), not torchvision's rounded (-23, -11, ...)
    torch.testing.assert_close(a[0], torch.tensor([-16 * math.sqrt(2), -8 * math.sqrt(2), 16 * math.sqrt(2),
                                                   8 * math.sqrt(2)]), rtol=0, atol=1e-5)
    torch.testing.assert_close(a[1], torch.tensor([-16.0, -16.0, 16.0, 16.0]))


def test_anchor_strides_are_fixed_p6_is_64():
    gen = FixedStrideAnchorGenerator((32, 64, 128, 256, 512), (0.5, 1.0, 2.0), (4, 8, 16, 32, 64))
    images = ImageList(torch.zeros(1, 3, 480, 640), [(480, 640)])
    feats = [torch.zeros(1, 1, 480 // s, 640 // s) for s in (4, 8, 16, 32)] + [torch.zeros(1, 1, 8, 10)]
    anchors = gen(images, feats)[0]
    counts = [f.shape[-2] * f.shape[-1] * 3 for f in feats]
    assert anchors.shape == (sum(counts), 4)
    p6 = anchors[-counts[-1]:]
    centres = (p6[:, :2] + p6[:, 2:]) / 2
    # location-major, anchor-minor: the 4th location (row 0, column 1) is centred at x = 64 (torchvision: 60)
    torch.testing.assert_close(centres[3], torch.tensor([64.0, 0.0]))
    torch.testing.assert_close(centres[-1], torch.tensor([9 * 64.0, 7 * 64.0]))


def test_level_assignment_matches_the_formula():
    pool = LevelRoIAlign(7, sampling_ratio=0, aligned=True)
    sides = torch.tensor([10.0, 111.0, 112.0, 224.0, 447.0, 448.0, 2000.0])
    boxes = torch.stack([torch.zeros_like(sides), torch.zeros_like(sides), sides, sides], dim=1)
    expected = [min(max(math.floor(4 + math.log2(s / 224 + 1e-8)), 2), 5) - 2 for s in sides.tolist()]
    assert pool.levels(boxes).tolist() == expected


def test_pooler_equals_roi_align_on_the_chosen_level(rng):
    feats = [torch.from_numpy(rng.standard_normal((2, 4, 64 // s, 64 // s))).float() for s in (1, 2, 4, 8)]
    pool = LevelRoIAlign(5, sampling_ratio=0, aligned=True, strides_px=(4, 8, 16, 32))
    boxes = [torch.tensor([[1.0, 2.0, 30.0, 40.0], [0.0, 0.0, 250.0, 250.0]]), torch.tensor([[5.0, 5.0, 9.0, 12.0]])]
    out = pool(feats, boxes)
    rois = torch.cat([torch.cat([torch.full((len(b), 1), float(i)), b], 1) for i, b in enumerate(boxes)])
    for r, level in zip(rois, pool.levels(rois[:, 1:]), strict=True):
        stride = (4, 8, 16, 32)[int(level)]
        ref = roi_align(feats[int(level)], r[None], 5, spatial_scale=1 / stride, sampling_ratio=0, aligned=True)
        idx = (rois == r).all(dim=1).nonzero()[0, 0]
        torch.testing.assert_close(out[idx], ref[0])


def test_plane_and_axis_heads_are_unit_vectors():
    x = torch.randn(5, 8, 7, 7)
    n = PlaneHead(8, num_conv=2, conv_dim=8, pool_px=7, fc_dim=16)(x)
    rot, tran = AxisHead(8, num_conv=1, conv_dim=8, pool_px=7, fc_dim=16)(x)
    assert n.shape == (5, 3) and rot.shape == (5, 3) and tran.shape == (5, 2)
    torch.testing.assert_close(n.norm(dim=1), torch.ones(5))
    torch.testing.assert_close(rot[:, :2].norm(dim=1), torch.ones(5))
    torch.testing.assert_close(tran.norm(dim=1), torch.ones(5))


def test_axis_head_keeps_detectron2_names():
    names = set(AxisHead(8, num_conv=4, conv_dim=8, pool_px=2, fc_dim=4).state_dict())
    assert {"axis_R_conv4.weight", "axis_T_fc1.bias", "rotation.weight", "offset.bias", "translation.weight"} <= names


@pytest.mark.parametrize(("h", "w"), [(480, 640), (224, 224), (352, 448)])
def test_depth_head_output_size(h, w):
    feats = [torch.randn(1, 8, math.ceil(h / s), math.ceil(w / s)) for s in (4, 8, 16, 32, 64)]
    depth = DepthHead(8, dim=4, out_dim=4).eval()(feats, (h, w))
    assert depth.shape == (1, h, w)


def test_translation_loss_ignores_the_sign():
    pred = torch.tensor([[0.6, 0.8], [0.0, 1.0]])
    target = torch.tensor([[-0.6, -0.8, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0]])
    assert float(L.translation_axis_loss(pred, target)) == pytest.approx(0.0, abs=1e-7)
    torch.testing.assert_close(L.double_angle(torch.tensor([[math.sin(0.3), math.cos(0.3)]])),
                               torch.tensor([[math.sin(0.6), math.cos(0.6)]]))


def test_rotation_loss_uses_valid_rows_only():
    pred = torch.tensor([[0.0, 1.0, 0.5], [1.0, 0.0, 9.0]], requires_grad=True)
    target = torch.tensor([[0.0, 1.0, 0.2, 1.0], [0.0, 1.0, 0.0, 0.0]])
    loss = L.rotation_axis_loss(pred, target)
    assert float(loss.detach()) == pytest.approx(0.3 / 3)
    none = L.rotation_axis_loss(pred, torch.zeros(2, 4))
    none.backward()
    assert float(none.detach()) == 0.0 and pred.grad is not None


def test_depth_loss_is_masked_l1():
    pred = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])
    gt = torch.tensor([[[1.5, 0.0], [2.0, 4.0]]])
    assert float(L.depth_loss(pred, gt)) == pytest.approx((0.5 + 1.0 + 0.0) / 3)


def test_plane_loss_divides_by_foreground_count():
    pred = torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    gt = torch.tensor([[0.0, 0.0, 2.0], [0.0, 1.0, 0.0]])
    assert float(L.plane_loss(pred, gt, torch.tensor([1.0, 1.0]))) == pytest.approx(2.0 / 2)
    assert float(L.plane_loss(pred, gt, torch.tensor([1.0, 0.0]))) == pytest.approx(0.0)
    # One valid normal of two foreground proposals, off by L1 2: divided by 2 (foreground), not by 1 (valid).
    wrong = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert float(L.plane_loss(wrong, gt, torch.tensor([1.0, 0.0]))) == pytest.approx(2.0 / 2)


def test_box_losses_l1_on_the_gt_class():
    logits = torch.zeros(2, 3)
    reg = torch.zeros(2, 12)
    reg[0, 8:12] = torch.tensor([1.0, -1.0, 0.5, 0.0])
    labels = torch.tensor([2, 0])
    targets = torch.zeros(2, 4)
    cls, box = L.box_losses(logits, reg, labels, targets)
    assert float(cls) == pytest.approx(math.log(3))
    assert float(box) == pytest.approx(2.5 / 2)
