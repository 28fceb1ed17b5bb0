"""The official-checkpoint converter on a random state dict with exactly the spec's Appendix A keys and shapes."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import torch

from arti3d.cli.main import main
from arti3d.detect.official import (
    ConversionError,
    _check,
    convert_official_state_dict,
    official_key,
    official_key_shapes,
)
from arti3d.detect.weights import load_model

KEYS_FILE = Path(__file__).parent / "data" / "official_state_dict_keys.txt"


def _appendix_a() -> dict[str, tuple[int, ...]]:
    shapes = {}
    for line in KEYS_FILE.read_text().splitlines():
        key, shape = line.split(" ", 1)
        shapes[key] = tuple(ast.literal_eval(shape)) if shape != "()" else ()
    return shapes


def _random_state(seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    state = {}
    for key, shape in _appendix_a().items():
        if shape == ():
            state[key] = torch.tensor(7, dtype=torch.int64)
        elif key.endswith("running_var"):
            state[key] = torch.rand(shape, generator=g) + 0.5
        else:
            state[key] = torch.randn(shape, generator=g) * 0.02
    return state


@pytest.fixture(scope="module")
def official_state() -> dict[str, torch.Tensor]:
    return _random_state()


@pytest.fixture(scope="module")
def converted(official_state):
    return convert_official_state_dict({"model": official_state, "iteration": 37000})


def test_expected_layout_is_appendix_a():
    assert official_key_shapes() == _appendix_a()
    assert len(_appendix_a()) == 422


def test_key_map_examples():
    assert official_key("backbone.bottom_up.res3.0.conv1.norm.running_var") == "backbone.body.layer2.0.bn1.running_var"
    assert official_key("backbone.bottom_up.res5.0.shortcut.weight") == "backbone.body.layer4.0.downsample.0.weight"
    assert official_key("backbone.fpn_lateral2.bias") == "backbone.fpn.inner_blocks.0.0.bias"
    assert official_key("backbone.fpn_output5.weight") == "backbone.fpn.layer_blocks.3.0.weight"
    assert official_key("roi_heads.mask_head.mask_fcn4.weight") == "roi_heads.mask_head.3.0.weight"
    assert official_key("roi_heads.mask_head.predictor.bias") == "roi_heads.mask_predictor.mask_fcn_logits.bias"
    assert official_key("proposal_generator.anchor_generator.cell_anchors.3") is None
    with pytest.raises(ValueError, match="no mapping"):
        official_key("roi_heads.keypoint_head.fc.weight")


def test_converted_weights_are_the_checkpoint_values(official_state, converted):
    ours = converted.state_dict()
    torch.testing.assert_close(ours["backbone.body.layer3.5.conv2.weight"],
                               official_state["backbone.bottom_up.res4.5.conv2.weight"], rtol=0, atol=0)
    torch.testing.assert_close(ours["depth_head.deconv5.2.running_var"],
                               official_state["depth_head.deconv5.2.running_var"], rtol=0, atol=0)
    # class rows (rot, tran, bg) -> (bg, rot, tran); background box deltas are zeros
    cls = official_state["roi_heads.box_predictor.cls_score.weight"]
    torch.testing.assert_close(ours["roi_heads.box_predictor.cls_score.weight"], cls[[2, 0, 1]], rtol=0, atol=0)
    reg = ours["roi_heads.box_predictor.bbox_pred.weight"]
    assert reg.shape == (12, 1024)
    assert torch.count_nonzero(reg[:4]) == 0
    torch.testing.assert_close(reg[4:], official_state["roi_heads.box_predictor.bbox_pred.weight"], rtol=0, atol=0)


def test_stride_sits_in_the_1x1_conv(converted):
    block = converted.backbone.body.layer2[0]
    assert block.conv1.stride == (2, 2)
    assert block.conv2.stride == (1, 1)


@pytest.mark.parametrize("change", ["missing", "extra", "shape"])
def test_layout_errors_list_the_keys(official_state, change):
    state = dict(official_state)
    if change == "missing":
        del state["roi_heads.axis_head.offset.bias"]
        match = r"1 missing: roi_heads\.axis_head\.offset\.bias"
    elif change == "extra":
        state["refine_head.refinement_net.pred.1.bias"] = torch.zeros(1)
        match = r"1 unexpected: refine_head\.refinement_net\.pred\.1\.bias"
    else:
        state["roi_heads.plane_head.param_pred.weight"] = torch.zeros(4, 1024)
        match = r"1 mis-shaped: roi_heads\.plane_head\.param_pred\.weight \(4, 1024\) != \(3, 1024\)"
    with pytest.raises(ConversionError, match=match):
        convert_official_state_dict({"model": state})


def test_cell_anchor_buffers_are_optional(official_state):
    state = {k: v for k, v in official_state.items() if "cell_anchors" not in k}
    # only the layout check matters here: it must not complain; the expensive build is exercised elsewhere
    _check(state, official_key_shapes(), "test")


def test_cli_conversion_is_deterministic(tmp_path, official_state):
    half = {k: (v.half() if v.is_floating_point() else v) for k, v in official_state.items()}
    src = tmp_path / "model_final.pth"
    torch.save(half, src)  # a bare state dict this time, float16 to keep the test's disk traffic small
    out = tmp_path / "official.pt"
    assert main(["convert-official", str(src), str(out), "--half"]) == 0
    # few proposals and 3 boxes: the official box / plane / axis heads are slow on CPU
    overrides = {"score_threshold": 0.0, "detections_per_image": 3, "rpn_post_nms_top_n_test": 100}
    again = load_model(out, **overrides)
    direct = convert_official_state_dict({"model": half})
    for key, value in direct.state_dict().items():
        assert torch.equal(value, again.state_dict()[key]), key
    direct.roi_heads.score_thresh, direct.roi_heads.detections_per_img = 0.0, 3
    direct.rpn._post_nms_top_n["testing"] = 100
    image = [torch.rand(3, 224, 224, generator=torch.Generator().manual_seed(1))]
    with torch.inference_mode():
        a = direct(image)[0]
        b = again(image)[0]
    assert a.keys() == b.keys()
    assert a["boxes"].shape == (3, 4) and a["mask_probs"].shape == (3, 28, 28)
    assert a["depth"].shape == (224, 224)
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_cli_reports_a_missing_checkpoint(tmp_path, capsys):
    assert main(["convert-official", str(tmp_path / "nope.pth"), str(tmp_path / "out.pt")]) == 2
    assert "checkpoint not found" in capsys.readouterr().err

