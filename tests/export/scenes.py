"""Known-geometry VideoResults for the exporter tests: a door (rotation), a drawer (translation), a negative.

Everything is built from exact 3D geometry at 160x120 with the project's geometry code: the part is a 3D
rectangle in its reference state, each frame shows it moved by the true angle / displacement, and the
detections carry its exact mask, box, plane and 2D axis. Frames are rendered by filling the projected part
with a checkerboard over a gradient background.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arti3d.geometry.axis2d import axis_line_in_image, line_params_from_points
from arti3d.geometry.axis3d import Axis3D
from arti3d.geometry.boxes import mask_to_box
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle, polygon_to_mask
from arti3d.geometry.motion import rotate_points, translate_points
from arti3d.geometry.plane import Plane
from arti3d.results import Articulation, FitStats, FrameDetection, Track, VideoInfo, VideoResult

W, H = 160, 120
N_FRAMES = 12
STRIDE = 2
FPS = 30.0


@dataclass(frozen=True)
class Scene:
    """A result plus the truth it was made from."""

    result: VideoResult
    frames: list[NDArray[np.uint8]]
    corners_ref_m: NDArray[np.float64]  # (4, 3) part corners, reference state
    corners_m: list[NDArray[np.float64]]  # per analysed frame, (4, 3) corners in that frame's state
    gap_positions: tuple[int, ...]  # positions without a detection (interpolated)

    def provider(self, i: int) -> NDArray[np.uint8]:
        return self.frames[i]


def _render(camera: Camera, polygon_px: NDArray[np.float64] | None, seed: int) -> NDArray[np.uint8]:
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    img = np.stack([40 + u * 160 // W, 60 + v * 120 // H, np.full_like(u, 90)], axis=-1).astype(np.uint8)
    if polygon_px is not None:
        m = polygon_to_mask(polygon_px, H, W)
        checker = ((u // 6 + v // 6) % 2).astype(bool)
        img[m & checker] = (240, 230, 200)
        img[m & ~checker] = (200, 120, 40)
    return img


def _axis_line(camera: Camera, axis: Axis3D) -> tuple[float, float, float, float] | None:
    a, b = camera.project(np.stack([axis.p - 0.5 * axis.d, axis.p + 0.5 * axis.d]))
    sin_t, cos_t, p = line_params_from_points(a, b, (0.0, 0.0))
    line = axis_line_in_image(sin_t, cos_t, p, (0.0, 0.0), W, H)
    return None if line is None else tuple(float(x) for x in line)  # type: ignore[return-value]


def _detection(frame: int, camera: Camera, corners: NDArray[np.float64], kind: str, axis: Axis3D,
               normal: NDArray[np.float64]) -> FrameDetection:
    poly = camera.project(corners)
    mask = polygon_to_mask(poly, H, W)
    box = mask_to_box(mask)
    assert box is not None
    center = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    plane = Plane.from_point_normal(corners[0], normal)
    a2, b2 = camera.project(np.stack([axis.p, axis.p + 0.3 * axis.d]))
    sin_t, cos_t, p = line_params_from_points(a2, b2, center)
    return FrameDetection(
        frame_index=frame, box_xyxy_px=box, score=0.9, kind=kind, mask=mask_to_rle(mask),  # type: ignore[arg-type]
        plane_normal=tuple(plane.normal), plane_offset_m=plane.offset_m,
        rotation_axis=(sin_t, cos_t, p) if kind == "rotation" else None,
        translation_axis=(sin_t, cos_t) if kind == "translation" else None)


def _scene(kind: str, values: NDArray[np.float64], corners_ref: NDArray[np.float64], axis: Axis3D,
           plane_ref: Plane, gaps: tuple[int, ...], track_id: int = 7) -> Scene:
    camera = Camera.default(W, H)
    frame_indices = tuple(range(0, N_FRAMES * STRIDE, STRIDE))
    timestamps = tuple(1.5 + f / FPS for f in frame_indices)  # a clip that does not start at t = 0
    if kind == "rotation":
        states = rotate_points(corners_ref, axis.p, axis.d, np.radians(values))
        normals = rotate_points(plane_ref.n[None], np.zeros(3), axis.d, np.radians(values))[:, 0]
    else:
        states = translate_points(corners_ref, axis.d, values)
        normals = np.repeat(plane_ref.n[None], len(values), axis=0)
    dets: list[tuple[FrameDetection, ...]] = []
    frames = []
    for i, f in enumerate(frame_indices):
        frames.append(_render(camera, camera.project(states[i]), i))
        dets.append(() if i in gaps else (_detection(f, camera, states[i], kind, axis, normals[i]),))
    track_frames = tuple(f for i, f in enumerate(frame_indices) if i not in gaps)
    track = Track(track_id=track_id, kind=kind, frames=track_frames, detection_indices=(0,) * len(track_frames))  # type: ignore[arg-type]
    n = len(frame_indices)
    art = Articulation(
        track_id=track_id, kind=kind, axis=axis, plane=plane_ref,  # type: ignore[arg-type]
        reference_frame=frame_indices[0], frames=frame_indices,
        angle_deg=tuple(float(v) for v in values) if kind == "rotation" else None,
        displacement_m=tuple(float(v) for v in values) if kind == "translation" else None,
        interpolated=tuple(i in gaps for i in range(n)), inliers=(True,) * n, iou=(0.9,) * n,
        axis_lines_px=(_axis_line(camera, axis),) * n if kind == "rotation" else tuple(
            _axis_line(camera, Axis3D.from_point_direction(states[i].mean(0), axis.d)) for i in range(n)),
        moving_frames=(frame_indices[1], frame_indices[-1]),
        fit=FitStats(r2=0.99, slope=1.0, slope_unit="deg/s" if kind == "rotation" else "m/s", inlier_fraction=1.0,
                     mean_iou=0.9, score=1.0),
        confidence=0.95)
    video = VideoInfo(source="synthetic.mp4", width=W, height=H, fps=FPS, frame_indices=frame_indices,
                      timestamps_s=timestamps)
    result = VideoResult(video=video, camera=camera, detections=tuple(dets), tracks=(track,), articulations=(art,),
                         config={"scene": kind})
    return Scene(result, frames, corners_ref, list(states), gaps)


def door_scene() -> Scene:
    """A 0.8 x 1.0 m door 2 m away, hinged on its left edge, opening 0 -> 55 degrees towards the camera."""
    corners = np.array([[-0.4, -0.5, 2.0], [0.4, -0.5, 2.0], [0.4, 0.5, 2.0], [-0.4, 0.5, 2.0]])
    axis = Axis3D.from_point_direction([-0.4, 0.0, 2.0], [0.0, 1.0, 0.0])  # +y is down: opens towards the camera
    values = np.linspace(0.0, 55.0, N_FRAMES)
    return _scene("rotation", values, corners, axis, Plane.from_normal_offset([0, 0, 1], 2.0), gaps=(5,))


def drawer_scene(offset_x_m: float = 0.0, track_id: int = 7) -> Scene:
    """A 0.5 x 0.25 m drawer front 1.8 m away sliding 0 -> 0.3 m towards the camera (and a little right)."""
    corners = np.array([[-0.25, 0.0, 1.8], [0.25, 0.0, 1.8], [0.25, 0.25, 1.8], [-0.25, 0.25, 1.8]])
    corners[:, 0] += offset_x_m
    direction = np.array([0.2, 0.0, -1.0]) / np.linalg.norm([0.2, 0.0, -1.0])
    axis = Axis3D.from_point_direction([offset_x_m, 0.125, 1.8], direction)
    values = np.linspace(0.0, 0.3, N_FRAMES)
    return _scene("translation", values, corners, axis, Plane.from_normal_offset([0, 0, 1], 1.8), gaps=(),
                  track_id=track_id)


def two_part_scene() -> tuple[Scene, Scene, VideoResult]:
    """The door (track 7) and a drawer to its right (track 8) in one result; frames are the door's."""
    door, drawer = door_scene(), drawer_scene(offset_x_m=0.45, track_id=8)
    a, b = door.result, drawer.result
    dets = tuple(da + db for da, db in zip(a.detections, b.detections, strict=True))
    drawer_track = dataclasses.replace(b.tracks[0], detection_indices=tuple(
        len(a.detections[a.video.frame_indices.index(f)]) for f in b.tracks[0].frames))
    result = VideoResult(video=a.video, camera=a.camera, detections=dets, tracks=(a.tracks[0], drawer_track),
                         articulations=(a.articulations[0], b.articulations[0]), config={"scene": "two parts"})
    return door, drawer, result


def negative_scene() -> Scene:
    """The door clip's detections without any track or articulation (e.g. a static scene)."""
    door = door_scene()
    r = door.result
    result = VideoResult(video=r.video, camera=r.camera, detections=r.detections, config={"scene": "negative"})
    return Scene(result, door.frames, door.corners_ref_m, door.corners_m, door.gap_positions)
