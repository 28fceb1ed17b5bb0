"""The lite model and the Detector at 224 px: shapes, frame-pixel mapping, plane offsets, weights files, errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from arti3d.detect import DEFAULT_MODEL, PRESETS, Detector, build_model, resolve_weights, save_weights
from arti3d.detect.config import DetectorConfig
from arti3d.detect.detector import paste_mask
from arti3d.detect.roi_heads import ALL_TASKS
from arti3d.errors import InputError
from arti3d.geometry.axis2d import rescale_line
from arti3d.geometry.camera import Camera

SMALL = dataclasses.replace(PRESETS["lite"], input_max_size_px=(224, 224), score_threshold=0.0, detections_per_image=5)


@pytest.fixture(scope="module")
def lite_model():
    torch.manual_seed(0)
    return build_model(SMALL).eval()


def _targets(h: int, w: int) -> list[dict[str, torch.Tensor]]:
    mask = torch.zeros(1, h, w, dtype=torch.uint8)
    mask[0, 30:150, 20:120] = 1
    return [{"boxes": torch.tensor([[20.0, 30.0, 120.0, 150.0]]), "labels": torch.tensor([1]), "masks": mask,
             "mask_valid": torch.ones(1), "normals": torch.tensor([[0.0, 0.0, 1.0]]), "normal_valid": torch.ones(1),
             "rot_axis": torch.tensor([[0.0, 1.0, 0.4, 1.0]]), "tran_axis": torch.zeros(1, 4),
             "depth": torch.full((h, w), 2.0)}]


def test_model_outputs_at_224(lite_model):
    with torch.inference_mode():
        out = lite_model([torch.rand(3, 224, 224), torch.rand(3, 160, 200)])
    assert len(out) == 2
    for o, (h, w) in zip(out, [(224, 224), (160, 200)], strict=True):
        n = o["boxes"].shape[0]
        assert 0 < n <= 5
        assert o["mask_probs"].shape == (n, 28, 28)
        assert o["normals"].shape == (n, 3) and o["rot_axis"].shape == (n, 3) and o["tran_axis"].shape == (n, 2)
        assert o["depth"].shape == (h, w)
        assert set(o["labels"].tolist()) <= {1, 2}


def test_training_losses_per_task(lite_model):
    lite_model.train()
    try:
        losses = lite_model([torch.rand(3, 224, 224)], _targets(224, 224))
        assert set(losses) == {"loss_objectness", "loss_rpn_box_reg", "loss_cls", "loss_box_reg", "loss_mask",
                               "loss_plane", "loss_rot_axis", "loss_tran_axis", "loss_depth"}
        assert all(torch.isfinite(v) for v in losses.values())
        axis_only = lite_model([torch.rand(3, 224, 224)], _targets(224, 224), tasks={"axis"})
        assert set(axis_only) == {"loss_rot_axis", "loss_tran_axis"}
        assert ALL_TASKS >= {"rpn", "box", "mask", "plane", "axis", "depth"}
    finally:
        lite_model.eval()


def test_detector_maps_back_to_frame_pixels(lite_model):
    det = Detector(lite_model)
    frames = [np.random.default_rng(1).integers(0, 255, size=(300, 500, 3), dtype=np.uint8),
              np.zeros((90, 60, 3), np.uint8)]
    assert det.network_size(500, 300) == (224, 134)
    result = det(frames, frame_indices=[10, 20])
    assert [len(r) for r in result] == [5, 5]
    for dets, (h, w), idx in zip(result, [(300, 500), (90, 60)], [10, 20], strict=True):
        for d in dets:
            assert d.frame_index == idx
            x1, y1, x2, y2 = d.box_xyxy_px
            assert 0 <= x1 <= x2 <= w and 0 <= y1 <= y2 <= h
            assert (d.mask.height, d.mask.width) == (h, w)
            assert abs(np.linalg.norm(d.plane_normal) - 1) < 1e-9
            assert d.rotation_axis[2] >= 0 and abs(math.hypot(*d.rotation_axis[:2]) - 1) < 1e-6
            assert d.kind in ("rotation", "translation")
    # The boxes are the network's boxes mapped from its 224x134 input to the 500x300 frame (x 500/224, x 300/134),
    # so they reach beyond the network size; without the mapping they would stay inside 224x134.
    with torch.inference_mode(), det._autocast():
        raw, _ = det.model([det._prepare(f, i) for i, f in enumerate(frames)])  # the same batch as above
    scale = np.array([500 / 224, 300 / 134] * 2)
    expected = np.clip(raw["boxes"].float().numpy().astype(np.float64) * scale, 0.0, [500, 300, 500, 300])
    np.testing.assert_allclose([d.box_xyxy_px for d in result[0]], expected, atol=1e-3)
    assert max(d.box_xyxy_px[2] for d in result[0]) > 224 or max(d.box_xyxy_px[3] for d in result[0]) > 134
    for d in result[0]:  # each mask is pasted inside its own (mapped) box
        ys, xs = np.nonzero(d.mask.decode())
        if xs.size:
            x1, y1, x2, y2 = d.box_xyxy_px
            assert x1 - 1 <= xs.min() and xs.max() <= x2 + 1 and y1 - 1 <= ys.min() and ys.max() <= y2 + 1


def test_plane_offset_from_the_depth_head_at_network_size(lite_model):
    """A fronto-parallel plane 2.5 m away: d = 2.5 whatever the frame size, in both head frames."""
    det = Detector(lite_model)
    h_net, w_net = 112, 150
    out = {"boxes": torch.tensor([[10.0, 10.0, 100.0, 90.0]]), "scores": torch.tensor([0.9]),
           "labels": torch.tensor([2]), "mask_probs": torch.ones(1, 28, 28), "normals": torch.tensor([[0.0, 0.0, 1.0]]),
           "rot_axis": torch.tensor([[0.0, 1.0, 0.3]]), "tran_axis": torch.tensor([[1.0, 0.0]]),
           "depth": torch.full((h_net, w_net), 2.5)}
    (d,) = det._detections(out, 600, 448, 7, Camera.default(600, 448))
    assert d.plane_offset_m == pytest.approx(2.5)
    assert d.plane_normal == pytest.approx((0.0, 0.0, 1.0))
    assert d.kind == "translation" and d.frame_index == 7
    sx, sy = w_net / 600, h_net / 448
    assert d.box_xyxy_px == pytest.approx((10 / sx, 10 / sy, 100 / sx, 90 / sy))
    # offset 30 px at network size along x (normal (1, 0)) -> 30 / sx frame pixels
    assert d.rotation_axis == pytest.approx((0.0, 1.0, 30.0 / sx))
    official = Detector(build_model(dataclasses.replace(SMALL, plane_frame="official", backbone="resnet10")))
    out["normals"] = torch.tensor([[0.0, -1.0, 0.0]])  # S-frame "towards the camera" -> flipped to d > 0
    (d2,) = official._detections(out, 600, 448, 0, Camera.default(600, 448))
    assert d2.plane_normal == pytest.approx((0.0, 0.0, 1.0)) and d2.plane_offset_m == pytest.approx(2.5)


@pytest.mark.parametrize("scale", [0.8, 1.25])
def test_depth_follows_the_focal_length_of_the_given_camera(lite_model, scale: float):
    """The depth head reads depth under the default camera: a camera with a focal length ``scale`` times the
    default's puts the same-looking fronto-parallel plane ``scale`` times as far (and the default camera leaves
    it where the head says)."""
    det = Detector(lite_model)
    out = {"boxes": torch.tensor([[10.0, 10.0, 100.0, 90.0]]), "scores": torch.tensor([0.9]),
           "labels": torch.tensor([1]), "mask_probs": torch.ones(1, 28, 28), "normals": torch.tensor([[0.0, 0.0, 1.0]]),
           "rot_axis": torch.tensor([[0.0, 1.0, 0.3]]), "tran_axis": torch.tensor([[1.0, 0.0]]),
           "depth": torch.full((112, 150), 2.0)}
    base = Camera.default(600, 448)
    cam = dataclasses.replace(base, fx=base.fx * scale, fy=base.fy * scale)
    assert cam.focal_ratio_to_default() == pytest.approx(scale)
    (d,) = det._detections(out, 600, 448, 0, cam)
    assert d.plane_offset_m == pytest.approx(2.0 * scale)
    (d0,) = det._detections(out, 600, 448, 0, base)
    assert d0.plane_offset_m == pytest.approx(2.0)


def test_paste_mask_matches_a_loop():
    prob = torch.rand(28, 28, generator=torch.Generator().manual_seed(3))
    box = (10.3, 5.7, 40.2, 30.9)
    out = paste_mask(prob, box, 40, 50)
    ref = np.zeros((40, 50), bool)
    p = prob.numpy()
    for v in range(40):
        for u in range(50):
            # grid_sample(align_corners=False): sample position in map pixels = normalised * M - 0.5
            x = (u + 0.5 - box[0]) / (box[2] - box[0]) * 28 - 0.5
            y = (v + 0.5 - box[1]) / (box[3] - box[1]) * 28 - 0.5
            x0, y0 = math.floor(x), math.floor(y)
            val = 0.0
            for yy, wy in ((y0, 1 - (y - y0)), (y0 + 1, y - y0)):
                for xx, wx in ((x0, 1 - (x - x0)), (x0 + 1, x - x0)):
                    if 0 <= yy < 28 and 0 <= xx < 28:
                        val += wy * wx * p[yy, xx]
            ref[v, u] = val >= 0.5
    assert (out == ref).mean() > 0.999  # float rounding at the threshold may flip a pixel


@settings(max_examples=50, deadline=None)
@given(st.floats(0, 2 * math.pi), st.floats(0, 300), st.floats(0.2, 5), st.floats(0.2, 5))
def test_rescale_line_round_trip(theta, p, sx, sy):
    s, c, q = rescale_line(math.sin(theta), math.cos(theta), p, sx, sy)
    back = rescale_line(s, c, q, 1 / sx, 1 / sy)
    line_a = np.array([math.cos(theta), math.sin(theta), p])
    line_b = np.array([back[1], back[0], back[2]])
    assert np.allclose(line_a, line_b, atol=1e-6) or (p < 1e-9 and np.allclose(line_a, -line_b, atol=1e-6))


def test_weights_round_trip_and_errors(tmp_path, lite_model):
    path = save_weights(lite_model, tmp_path / "lite.pt", meta={"note": "test"}, half=True)
    det = Detector.load(path, score_threshold=0.3)
    assert det.config.score_threshold == 0.3 and det.config.backbone == SMALL.backbone
    for key, value in lite_model.state_dict().items():
        loaded = det.model.state_dict()[key]
        if value.is_floating_point():
            torch.testing.assert_close(loaded, value.half().float(), rtol=0, atol=0)
        else:
            assert torch.equal(loaded, value)
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="junk.pt"):
        Detector.load(tmp_path / "junk.pt")
    with pytest.raises(InputError, match="no such weights file nor shipped model"):
        resolve_weights("no-such-model")
    other = build_model(dataclasses.replace(SMALL, fpn_channels=32))
    bad = save_weights(other, tmp_path / "bad.pt")
    payload = torch.load(bad, weights_only=True)
    payload["config"] = dataclasses.asdict(SMALL)
    torch.save(payload, bad)
    with pytest.raises(InputError, match="do not fit"):
        Detector.load(bad)


def test_bad_frames_are_input_errors(lite_model):
    det = Detector(lite_model)
    with pytest.raises(InputError, match="frame 1: expected an RGB uint8"):
        det([np.zeros((20, 20, 3), np.uint8), np.zeros((20, 20), np.uint8)])
    with pytest.raises(InputError, match="frame_indices"):
        det([np.zeros((20, 20, 3), np.uint8)], frame_indices=[1, 2])


def test_config_validation_and_round_trip():
    for cfg in PRESETS.values():
        assert DetectorConfig.from_dict(dataclasses.asdict(cfg)) == cfg
    with pytest.raises(ValueError, match="fpn_channels"):
        dataclasses.replace(PRESETS["lite"], fpn_channels=0)
    with pytest.raises(ValueError, match="unknown keys"):
        DetectorConfig.from_dict({"fpn_chanels": 3})
    assert isinstance(DEFAULT_MODEL, str) and DEFAULT_MODEL


def test_old_score_thresh_name_still_works(tmp_path, lite_model):
    # A weights file of an earlier release stores the config key "score_thresh" (the shipped models do).
    payload = torch.load(save_weights(lite_model, tmp_path / "new.pt"), weights_only=True)
    payload["config"]["score_thresh"] = payload["config"].pop("score_threshold")
    torch.save(payload, tmp_path / "old.pt")
    assert Detector.load(tmp_path / "old.pt").config.score_threshold == SMALL.score_threshold
    with pytest.warns(DeprecationWarning, match="score_threshold"):
        det = Detector.load(tmp_path / "old.pt", score_thresh=0.25)
    assert det.config.score_threshold == 0.25
    with pytest.warns(DeprecationWarning, match="score_threshold"):
        assert det.config.score_thresh == 0.25


def test_shipped_models_carry_their_run_threshold():
    """lite-real-v2 was trained with soft 0.3 targets for static real parts: runs track from 0.3 by default."""
    from arti3d.pipeline import RunConfig

    assert Detector.load("lite-real-v2").run_score_threshold == pytest.approx(0.3)
    assert Detector.load("lite-synth-v1").run_score_threshold is None
    assert RunConfig().score_threshold is None


@pytest.mark.parametrize("native", [True, False])
def test_bf16_autocast_only_where_the_cpu_runs_bf16(lite_model, native: bool, monkeypatch: pytest.MonkeyPatch):
    """The lite preset asks for bf16 autocast; it is used on a CPU with native bf16 and not on one that would
    emulate it (~10x slower than fp32 on an AVX2-only CPU)."""
    from arti3d.detect import detector as detector_module

    det = Detector(lite_model)
    assert det.config.autocast_cpu_bf16
    monkeypatch.setattr(detector_module, "cpu_runs_bf16", lambda: native)
    with torch.inference_mode(), det._autocast():
        out = torch.nn.functional.linear(torch.ones(1, 4), torch.ones(2, 4))
    assert out.dtype == (torch.bfloat16 if native else torch.float32)
    assert det.uses_bf16 is native
    # fp32 asked for (RunConfig.precision "fp32"): never bf16, the same detections on every CPU
    forced = Detector(lite_model, fp32=True)
    with torch.inference_mode(), forced._autocast():
        out = torch.nn.functional.linear(torch.ones(1, 4), torch.ones(2, 4))
    assert out.dtype == torch.float32 and not forced.uses_bf16


def test_cpu_runs_bf16_follows_the_cpu_probes(monkeypatch: pytest.MonkeyPatch):
    from arti3d.detect import precision

    for avx512_bf16, amx, expected in ((False, False, False), (True, False, True), (False, True, True)):
        precision.cpu_runs_bf16.cache_clear()
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda v=avx512_bf16: v, raising=False)
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda v=amx: v, raising=False)
        assert precision.cpu_runs_bf16() is expected
    precision.cpu_runs_bf16.cache_clear()
