"""Ground-truth records of a simulated clip. Frames: camera of each frame (detections), camera of frame 0
(articulation); pixels per ``arti3d.conventions``; degrees in the JSON records.

Per frame: a :class:`~arti3d.results.FrameDetection` (score 1) of the labelled face's visible mask, with
its box (the mask's extent), the face's exact plane, and the 2D axis in the official convention: the
projected hinge for rotations (spec 2.1-2.2), a segment from the box centre along the projected motion
direction for translations (spec 2.3). Per clip: one Track and one Articulation with the exact 3D axis
in the camera of frame 0, the reference state being the closed part (opening 0), and its moving window by the
rule of every fitted articulation (``articulate.articulation.moving_span``). Also the official ``cached_set``
records of the key frames.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arti3d.articulate.articulation import moving_span
from arti3d.articulate.config import ArticulationConfig
from arti3d.datasets.cached_set import CachedSetAnnotation, CachedSetRecord, keyframe_file_name
from arti3d.geometry.axis2d import axis_line_in_image, encode_translation_axis, line_params_from_points
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.boxes import box_center, mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle
from arti3d.geometry.plane import Plane
from arti3d.results import Articulation, FitStats, FrameDetection, Track, VideoInfo, VideoResult
from arti3d.synth.clip import SimulatedClip

__all__ = ["build_result", "clip_segment", "frame_axis", "frame_plane", "official_records"]


def clip_segment(a: NDArray[np.float64], b: NDArray[np.float64], width: int, height: int
                 ) -> NDArray[np.float64] | None:
    """Liang-Barsky clip of the segment a-b to [0, W-1] x [0, H-1]; (x1, y1, x2, y2) or None if outside."""
    d = b - a
    lo, hi = 0.0, 1.0
    for p, q in ((-d[0], a[0]), (d[0], width - 1 - a[0]), (-d[1], a[1]), (d[1], height - 1 - a[1])):
        if abs(p) < 1e-15:
            if q < 0:
                return None
            continue
        r = q / p
        if p < 0:
            lo = max(lo, r)
        else:
            hi = min(hi, r)
    if lo > hi:
        return None
    return np.concatenate([a + lo * d, a + hi * d])


def _cam(clip: SimulatedClip, i: int) -> NDArray[np.float64]:
    return clip.T_cam_ref[i] @ clip.T_ref_world


def frame_plane(clip: SimulatedClip, i: int) -> Plane:
    """Plane of the labelled face in the camera of frame ``i``."""
    part = clip.part
    rot, t = part.world_pose(float(clip.values[i]))
    cam = _cam(clip, i)
    verts = (part.faces[clip.face_label] @ rot.T + t) @ cam[:3, :3].T + cam[:3, 3]
    normal = np.cross(verts[1] - verts[0], verts[2] - verts[0])
    return Plane.from_point_normal(verts[0], normal)


def frame_axis(clip: SimulatedClip, i: int) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """(point, direction, length_m) of the 3D axis in the camera of frame ``i``.

    For rotations the point is the hinge's first end and ``length_m`` the hinge length; for translations
    the point is the panel centre (closed state) and the length 0.
    """
    part = clip.part
    cam = _cam(clip, i)
    point_w, dir_w = part.world_axis()
    length = 0.0
    if part.kind == "rotation":
        along_x = abs(part.axis_dir_l[0]) > 0.5
        length = part.width_m if along_x else part.height_m
        if part.axis_dir_l @ (np.array([1.0, 0, 0]) if along_x else np.array([0, 1.0, 0])) < 0:
            point_w = point_w + dir_w * -length
    return cam[:3, :3] @ point_w + cam[:3, 3], cam[:3, :3] @ dir_w, length


def _rotation_segment(clip: SimulatedClip, i: int) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """(two image points on the projected hinge line, official segment clipped to the image or None)."""
    point, direction, length = frame_axis(clip, i)
    cam = clip.camera
    ends = np.stack([point, point + length * direction])
    if ends[:, 2].min() <= 0.05:  # keep the projected points finite
        ends = np.stack([point + s * direction for s in (0.0, 0.1)])
    uv = cam.project(ends)
    seg = clip_segment(uv[0], uv[1], cam.width, cam.height)
    if seg is None or math.hypot(seg[2] - seg[0], seg[3] - seg[1]) < 8.0:
        params = line_params_from_points(uv[0], uv[1], np.zeros(2))
        seg = axis_line_in_image(params[0], params[1], params[2], np.zeros(2), cam.width, cam.height)
    return uv, seg


def _translation_direction(clip: SimulatedClip, i: int, plane: Plane, centre: NDArray[np.float64]
                           ) -> NDArray[np.float64]:
    """Unit image direction of the motion of the face point seen at the box centre."""
    _, direction, _ = frame_axis(clip, i)
    cam = clip.camera
    x = plane.intersect_rays(cam.rays(centre))
    if not np.all(np.isfinite(x)):
        x = plane.n * plane.offset_m
    uv = cam.project(np.stack([x, x + 0.05 * direction]))
    d = uv[1] - uv[0]
    norm = float(np.hypot(*d))
    return d / norm if norm > 1e-9 else np.array([0.0, 1.0])


def _detection(clip: SimulatedClip, i: int) -> tuple[FrameDetection, dict[str, Any]]:
    mask = clip.visible[i]
    box = mask_to_box(mask)
    if box is None:
        raise ValueError(f"frame {i}: the labelled face is not visible")
    centre = box_center(box)[0]
    plane = frame_plane(clip, i)
    cam = clip.camera
    extra: dict[str, Any] = {"rot_axis": None, "tran_axis": None}
    if clip.part.kind == "rotation":
        uv, seg = _rotation_segment(clip, i)
        rot = line_params_from_points(uv[0], uv[1], centre)
        det = FrameDetection(frame_index=int(clip.frame_indices[i]), box_xyxy_px=box, score=1.0, kind="rotation",
                             mask=mask_to_rle(mask),
                             plane_normal=plane.normal, plane_offset_m=plane.offset_m, rotation_axis=rot)
        if seg is not None:
            ints = [int(round(v)) for v in seg]
            extra["rot_axis"] = ints if (ints[0], ints[1]) != (ints[2], ints[3]) else None
    else:
        d = _translation_direction(clip, i, plane, centre)
        length = max(10.0, 0.35 * min(box[2] - box[0], box[3] - box[1]))
        end = centre + length * d
        end = np.clip(end, 0, [cam.width - 1, cam.height - 1])
        tra = encode_translation_axis(np.concatenate([centre, centre + d]), centre)
        det = FrameDetection(frame_index=int(clip.frame_indices[i]), box_xyxy_px=box, score=1.0, kind="translation",
                             mask=mask_to_rle(mask),
                             plane_normal=plane.normal, plane_offset_m=plane.offset_m, translation_axis=tra)
        ints = [int(round(centre[0])), int(round(centre[1])), int(round(end[0])), int(round(end[1]))]
        extra["tran_axis"] = ints if (ints[0], ints[1]) != (ints[2], ints[3]) else None
    return det, extra


def _axis_line(clip: SimulatedClip, i: int, det: FrameDetection) -> tuple[float, float, float, float] | None:
    cam = clip.camera
    if det.kind == "rotation" and det.rotation_axis is not None:
        line = det.rotation_axis_line(cam.width, cam.height)
    else:
        s, c = det.translation_axis or (0.0, 1.0)
        line = axis_line_in_image(s, c, 0.0, det.center_px, cam.width, cam.height)
    return None if line is None else (float(line[0]), float(line[1]), float(line[2]), float(line[3]))


def _fit(values: NDArray[np.float64], times: NDArray[np.float64], unit: str) -> FitStats:
    if np.ptp(values) < 1e-12:
        return FitStats(r2=1.0, slope=0.0, slope_unit=unit, inlier_fraction=1.0, mean_iou=1.0, score=1.0)
    slope, icpt = np.polyfit(times, values, 1)
    resid = values - (slope * times + icpt)
    r2 = 1.0 - float(np.sum(resid ** 2)) / float(np.sum((values - values.mean()) ** 2))
    return FitStats(r2=r2, slope=float(slope), slope_unit=unit, inlier_fraction=1.0, mean_iou=1.0, score=1.0)


def _articulation(clip: SimulatedClip, dets: list[FrameDetection], fps: float) -> Articulation:
    part = clip.part
    n = len(dets)
    ref = clip.T_ref_world
    point_w, dir_w = part.world_axis()
    axis = Axis3D.from_point_direction(ref[:3, :3] @ point_w + ref[:3, 3], ref[:3, :3] @ dir_w)
    rot, t = part.world_pose(0.0)
    verts = (part.faces[clip.face_label] @ rot.T + t) @ ref[:3, :3].T + ref[:3, 3]
    plane = Plane.from_point_normal(verts[0], np.cross(verts[1] - verts[0], verts[2] - verts[0]))
    times = clip.frame_indices / fps
    rotation = part.kind == "rotation"
    values = np.degrees(clip.values) if rotation else clip.values
    # the moving window by the rule of every fitted articulation (``Articulation.moving_frames``): from the last
    # frame within max(2 deg or 1 cm, 5 % of the range) of rest to the first frame there at the end, so that a
    # prediction is compared with the truth under one definition (the eased start and end of a stroke creep by
    # hundredths of a degree over a dozen frames no one sees move)
    rules = ArticulationConfig()
    moving = moving_span(np.asarray(values, dtype=np.float64), np.asarray(clip.frame_indices, dtype=np.int64),
                         rules.moving_tolerance_deg if rotation else rules.moving_tolerance_m,
                         rules.moving_range_fraction)
    return Articulation(
        track_id=0, kind=part.kind, axis=axis, plane=plane,
        reference_frame=int(clip.frame_indices[int(np.argmin(np.abs(clip.values)))]),
        frames=tuple(int(f) for f in clip.frame_indices),
        angle_deg=tuple(float(v) for v in values) if rotation else None,
        displacement_m=None if rotation else tuple(float(v) for v in values),
        interpolated=(False,) * n, inliers=(True,) * n, iou=(1.0,) * n,
        axis_lines_px=tuple(_axis_line(clip, i, d) for i, d in enumerate(dets)),
        moving_frames=moving, fit=_fit(values, times, "deg/s" if rotation else "m/s"), confidence=1.0)


def build_result(clip: SimulatedClip, fps: float, config: dict[str, Any]
                 ) -> tuple[VideoResult, list[dict[str, Any]]]:
    """(the clip's ground-truth VideoResult, per-frame official axis fields {rot_axis, tran_axis})."""
    n = len(clip.values)
    cam: Camera = clip.camera
    frames = tuple(int(f) for f in clip.frame_indices)
    info = VideoInfo(source="clip.mp4", width=cam.width, height=cam.height, fps=float(fps),
                     frame_indices=frames, timestamps_s=tuple(f / fps for f in frames))
    if not clip.positive:
        empty: tuple[tuple[FrameDetection, ...], ...] = tuple(() for _ in range(n))
        return VideoResult(video=info, camera=cam, detections=empty, config=config), [{} for _ in range(n)]
    pairs = [_detection(clip, i) for i in range(n)]
    dets = [p[0] for p in pairs]
    track = Track(track_id=0, kind=clip.part.kind, frames=frames, detection_indices=(0,) * n)
    art = _articulation(clip, dets, fps)
    result = VideoResult(video=info, camera=cam, detections=tuple((d,) for d in dets), tracks=(track,),
                         articulations=(art,), config=config)
    return result, [p[1] for p in pairs]


def official_records(result: VideoResult, axes: list[dict[str, Any]], clip_id: str,
                     keyframes: tuple[int, ...]) -> list[CachedSetRecord]:
    """The ``cached_set`` records (:mod:`arti3d.datasets.cached_set`) of the key frames, not yet numbered.

    Each annotation also carries ``normal`` (camera frame, unit, away from the camera), ``plane_offset_m``
    and ``segmentation`` (COCO RLE of the visible mask).
    """
    out = []
    position = {f: p for p, f in enumerate(result.video.frame_indices)}
    for k in keyframes:
        pos = position[k]
        anns = tuple(CachedSetAnnotation(kind=det.kind, box_xyxy_px=det.box_xyxy_px,
                                         rot_axis_px=_segment(axes[pos].get("rot_axis")),
                                         tran_axis_px=_segment(axes[pos].get("tran_axis")),
                                         normal=det.plane_normal, plane_offset_m=det.plane_offset_m,
                                         segmentation=det.mask)
                     for det in result.detections[pos])
        out.append(CachedSetRecord(file_name=f"keyframes/{keyframe_file_name(clip_id, k)}",
                                   width=result.video.width, height=result.video.height, annotations=anns))
    return out


def _segment(points: list[int] | None) -> tuple[float, float, float, float] | None:
    return None if points is None else (points[0], points[1], points[2], points[3])
