"""Self-consistency of the synthetic ground truth: axes, planes, depth, boxes, masks, per-frame angles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arti3d.articulate.config import ArticulationConfig
from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.motion import rotation_matrices
from arti3d.geometry.plane import Plane

POSITIVE = ("cabinet", "oven", "laptop", "drawer", "sliding")
ROTATION = ("cabinet", "oven", "laptop")

#: Depth maps are float32: 2^-24 relative error at <= 6 m is < 1e-6 m; allow 1e-5 m.
DEPTH_ATOL_M = 1e-5


def _to_frame(extra: dict, i: int, point: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = extra["T_cam_ref"][i]
    return T[:3, :3] @ point + T[:3, 3], T[:3, :3] @ direction


@pytest.mark.parametrize("name", ROTATION)
def test_3d_axis_projects_onto_2d_axis(synth_dir, name):
    _, clips = synth_dir
    clip = clips[name]
    art = clip.result.articulations[0]
    cam = clip.result.camera
    for i, frame in enumerate(clip.result.detections):
        det = frame[0]
        p, d = _to_frame(clip.extra, i, art.axis.p, art.axis.d)
        ends = np.stack([p + s * d for s in (-0.3, 0.0, 0.3)])
        uv = cam.project(ends)
        s, c, off = det.rotation_axis
        dist = (uv - det.center_px) @ np.array([c, s]) - off
        assert np.max(np.abs(dist)) <= 1.0, f"{name} frame {i}: 3D axis is {np.max(np.abs(dist)):.3f} px off"
        assert np.max(np.abs(dist)) <= 1e-6  # exact up to float64 rounding


@pytest.mark.parametrize("name", ROTATION)
def test_official_rot_axis_segment_lies_on_projected_hinge(synth_dir, name):
    import json

    root, clips = synth_dir
    clip = clips[name]
    split = "test" if name in ("drawer", "negative") else "train"
    data = json.loads((root / f"cached_set_{split}.json").read_text())["data"]
    recs = [r for r in data if r["file_name"].startswith(f"keyframes/{clip.folder.name}_")]
    assert len(recs) == 2
    art = clip.result.articulations[0]
    cam = clip.result.camera
    for rec in recs:
        k = int(rec["file_name"].rsplit("_", 1)[1].split(".")[0])
        seg = rec["annotations"][0]["rot_axis"]
        assert seg is not None
        p, d = _to_frame(clip.extra, k, art.axis.p, art.axis.d)
        uv = cam.project(np.stack([p, p + 0.3 * d]))
        normal = np.array([uv[0, 1] - uv[1, 1], uv[1, 0] - uv[0, 0]])
        normal /= np.linalg.norm(normal)
        for x, y in ((seg[0], seg[1]), (seg[2], seg[3])):
            assert abs((np.array([x, y]) - uv[0]) @ normal) <= 1.0  # integer endpoints: rounding <= 0.71 px
            assert -0.5 <= x <= cam.width - 0.5 and -0.5 <= y <= cam.height - 0.5


@pytest.mark.parametrize("name", ("drawer", "sliding"))
def test_translation_axis_is_projected_motion_direction(synth_dir, name):
    _, clips = synth_dir
    clip = clips[name]
    art = clip.result.articulations[0]
    cam = clip.result.camera
    for i, frame in enumerate(clip.result.detections):
        det = frame[0]
        plane = det.plane
        p, d = _to_frame(clip.extra, i, art.axis.p, art.axis.d)
        x = plane.intersect_rays(cam.rays(det.center_px))
        uv = cam.project(np.stack([x, x + 0.01 * d]))
        motion = (uv[1] - uv[0]) / np.linalg.norm(uv[1] - uv[0])
        gt = det.translation_direction()
        assert abs(abs(float(motion @ gt)) - 1.0) < 1e-9, f"{name} frame {i}"


@pytest.mark.parametrize("name", POSITIVE)
def test_depth_of_visible_pixels_lies_on_plane(synth_dir, name):
    _, clips = synth_dir
    clip = clips[name]
    cam = clip.result.camera
    position = {f: p for p, f in enumerate(clip.result.video.frame_indices)}
    for pos, i in enumerate(clip.extra["depth_frames"]):
        det = clip.result.detections[position[int(i)]][0]
        mask = det.mask.decode()
        v, u = np.nonzero(mask)
        pts = cam.unproject(np.stack([u, v], axis=-1).astype(float), clip.extra["depth_m"][pos][v, u])
        resid = pts @ np.asarray(det.plane_normal) - det.plane_offset_m
        assert np.max(np.abs(resid)) < DEPTH_ATOL_M, f"{name} frame {i}: {np.max(np.abs(resid))} m off the plane"


@pytest.mark.parametrize("name", POSITIVE)
def test_box_is_visible_mask_extent_and_masks_agree(synth_dir, name):
    _, clips = synth_dir
    clip = clips[name]
    for i, frame in enumerate(clip.result.detections):
        det = frame[0]
        mask = det.mask.decode()
        assert np.array_equal(mask, clip.extra["visible"][i])
        assert det.box_xyxy_px == mask_to_box(mask)
        assert not np.any(mask & ~clip.extra["amodal"][i]), "visible pixels outside the amodal mask"
        assert not np.any(mask & clip.extra["person"][i]), "a pixel is both part and person"
        assert mask.sum() >= 0.25 * clip.extra["amodal"][i].sum()


@pytest.mark.parametrize("name", POSITIVE)
def test_per_frame_value_reproduces_part_pose(synth_dir, name):
    _, clips = synth_dir
    clip = clips[name]
    art = clip.result.articulations[0]
    ref = art.plane
    for i, frame in enumerate(clip.result.detections):
        det = frame[0]
        if art.kind == "rotation":
            R = rotation_matrices(art.axis.d, [math.radians(art.angle_deg[i])])[0]
            n = R @ ref.n
            point = art.axis.p + R @ (ref.n * ref.offset_m - art.axis.p)
        else:
            n = ref.n
            point = ref.n * ref.offset_m + art.displacement_m[i] * art.axis.d
        p_f, n_f = _to_frame(clip.extra, i, point, n)
        expected = Plane.from_point_normal(p_f, n_f)
        assert np.allclose(expected.n, det.plane_normal, atol=1e-9), f"{name} frame {i}"
        assert abs(expected.offset_m - det.plane_offset_m) < 1e-9


@pytest.mark.parametrize("name", POSITIVE)
def test_articulation_record_is_complete(synth_dir, name):
    _, clips = synth_dir
    clip = clips[name]
    res = clip.result
    assert len(res.tracks) == 1 and len(res.articulations) == 1
    art = res.articulations[0]
    n = len(res.video.frame_indices)
    assert art.frames == tuple(range(n)) and art.confidence == 1.0
    assert art.moving_frames is not None
    first, last = art.moving_frames
    values = np.asarray(art.values_deg_or_m)
    # The moving span follows the fitted articulations' rule: outside it the part is within max(2 deg or 1 cm, 5 % of
    # its range) of where it starts (ends), and the frame after its first is past that.
    rules = ArticulationConfig()
    tol = max(rules.moving_tolerance_deg if art.kind == "rotation" else rules.moving_tolerance_m,
              rules.moving_range_fraction * float(np.ptp(values)))
    start, end = float(np.median(values[:3])), float(np.median(values[-3:]))
    assert np.ptp(values) > tol and abs(values[first + 1] - start) > tol
    assert np.all(np.abs(values[:first + 1] - start) <= tol) and np.all(np.abs(values[last:] - end) <= tol)
    assert min(values) >= -1e-12  # opening is measured from the closed state
    assert res.config["positive"] is True and res.config["plan"]["draws"]["category"] == res.config["category"]
    assert all(len(frame) == 1 and frame[0].score == 1.0 for frame in res.detections)
