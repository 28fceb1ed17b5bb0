"""Simulate one clip: scene, motion, person, camera, rendering. Frames: world -> camera of each frame.

:func:`simulate_clip` draws everything from the clip seed, renders every frame with the analytic
renderer and returns the images with their exact per-pixel ground truth (depth, labelled-face masks,
amodal masks, person masks) and the part's state. The reference camera is frame 0's; the hand-held
motion of frame f is ``T_cam_ref[f]`` (camera of frame f from camera of frame 0).

A draw is rejected and redrawn (new attempt seed) when, in some frame, the labelled face turns away
from the camera, leaves the image, or is less than a quarter visible.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arti3d.errors import Arti3dError
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import polygon_to_mask
from arti3d.synth.config import GENERATOR_VERSION, SynthConfig
from arti3d.synth.effects import Effects, apply_effects, sample_effects
from arti3d.synth.motion import Timeline, camera_shake, sample_timeline, static_timeline
from arti3d.synth.parts import Part
from arti3d.synth.person import Person, sample_person
from arti3d.synth.render import Light, MipTexture, Surface, clip_near, render_surfaces, shade, transform
from arti3d.synth.scene import Scene, build_scene
from arti3d.synth.shapes import LABEL_BACK, LABEL_FRONT, LABEL_PART, LABEL_PERSON, Sampler
from arti3d.synth.textures import TextureBank, user_photo_paths
from arti3d.synth.viewpoint import sample_intrinsics, sample_pose

__all__ = ["SimulatedClip", "SynthError", "simulate_clip"]

_LOG = logging.getLogger(__name__)
_EXACT = frozenset({LABEL_FRONT, LABEL_BACK})


class SynthError(Arti3dError):
    """The generator could not make a valid clip (e.g. every draw failed the visibility checks)."""


@dataclass
class SimulatedClip:
    """One rendered clip with exact ground truth (arrays per rendered frame, frame f in camera f).

    Attributes:
        camera: intrinsics (all frames).
        rgb: (N, H, W, 3) uint8 frames (before compression).
        depth_m: (N, H, W) float32 z-depth.
        visible: (N, H, W) bool mask of the labelled face's visible pixels (all False for negatives).
        amodal: (N, H, W) bool mask of the whole labelled face, occluders ignored.
        person: (N, H, W) bool person mask.
        T_cam_ref: (N, 4, 4) camera of frame f from camera of frame 0.
        T_ref_world: (4, 4) camera of frame 0 from the world.
        part: the articulated part; ``positive`` says whether it moves.
        values: (N,) opening per frame (radians or metres).
        face_label: LABEL_FRONT or LABEL_BACK: which face is labelled.
        plan: every random parameter (JSON-ready).
        effects: the camera effects (JPEG quality and H.264 CRF included).
        label_pixels: (N, 6) visible pixels per surface label (``arti3d.synth.shapes`` LABEL_*) per frame.
        frame_indices: (N,) the rendered frames' indices in the clip (all of them, or the key frames).
        all_values: (F,) the opening at every frame of the clip, rendered or not.
    """

    camera: Camera
    rgb: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    visible: NDArray[np.bool_]
    amodal: NDArray[np.bool_]
    person: NDArray[np.bool_]
    T_cam_ref: NDArray[np.float64]
    T_ref_world: NDArray[np.float64]
    part: Part
    positive: bool
    values: NDArray[np.float64]
    face_label: int
    plan: dict[str, Any]
    effects: Effects
    label_pixels: NDArray[np.int64]
    frame_indices: NDArray[np.int64]
    all_values: NDArray[np.float64]


def _hom(rot: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = t
    return out


def _face_world(part: Part, label: int, value: float) -> NDArray[np.float64]:
    rot, t = part.world_pose(value)
    return part.faces[label] @ rot.T + t


def _choose_face(part: Part, values: NDArray[np.float64], cams: NDArray[np.float64], camera: Camera) -> int | None:
    """The panel face that faces the camera (cosine > 0.12) and stays in the image in every frame, or None."""
    small = camera.scaled(max(8, camera.width // 4), max(8, camera.height // 4))
    for label in (LABEL_FRONT, LABEL_BACK):
        ok = True
        for value, cam in zip(values, cams, strict=True):
            verts = _face_world(part, label, float(value)) @ cam[:3, :3].T + cam[:3, 3]
            centre = verts.mean(axis=0)
            n = np.cross(verts[1] - verts[0], verts[2] - verts[0])
            n /= np.linalg.norm(n)
            cosine = abs(float(n @ centre)) / float(np.linalg.norm(centre))
            # The face is seen from its outer side when the camera is on the side its outward normal points to.
            rot, _ = part.world_pose(float(value))
            outward = cam[:3, :3] @ rot @ (np.array([0.0, 0.0, 1.0]) if label == LABEL_FRONT else
                                           np.array([0.0, 0.0, -1.0]))
            if float(outward @ -centre) <= 0.0 or cosine < 0.12 or verts[:, 2].min() < 0.1:
                ok = False
                break
            mask = polygon_to_mask(small.project(verts), small.height, small.width)  # in-image area, 1/4 res
            if mask.sum() < 0.004 * small.width * small.height:
                ok = False
                break
        if ok:
            return label
    return None


def _light(sampler: Sampler, scene: Scene) -> tuple[NDArray[np.float64], Light]:
    x0, x1, z1, hgt = scene.bounds
    pos = np.array([sampler.uniform("light_x_m", x0 + 0.3, x1 - 0.3), hgt - 0.05,
                    sampler.uniform("light_z_m", 0.5, z1 - 0.3)])
    warm = sampler.uniform("light_warmth", -0.12, 0.15)
    color = np.array([1.0 + warm, 1.0, 1.0 - warm])
    sun = np.array([sampler.uniform("sun_x", -1.0, 1.0), -sampler.uniform("sun_down", 0.2, 1.0),
                    -sampler.uniform("sun_back", 0.2, 1.0)])
    light = Light(position_m=pos, intensity=sampler.uniform("light_intensity", 0.6, 1.6),
                  ambient=sampler.uniform("ambient", 0.2, 0.5), color=color,
                  falloff_m=sampler.uniform("light_falloff_m", 1.5, 4.0), sun_dir=sun / np.linalg.norm(sun),
                  sun_intensity=sampler.uniform("sun_intensity", 0.0, 0.5) if sampler.chance("window", 0.6) else 0.0)
    return pos, light


def _draw(config: SynthConfig, sampler: Sampler, user_paths: tuple[str, ...], negative: bool,
          category: str, allow_person: bool = True) -> dict[str, Any] | None:
    """One attempt at a clip's plan; None when it fails the analytic checks.

    ``allow_person=False`` (late attempts) leaves the person out, so a clip whose camera must stand close
    to a small object still finds a valid draw.
    """
    sampler.record["negative"] = negative
    sampler.record["category"] = category
    bank = TextureBank(sampler.rng, user_paths)
    scene = build_scene(sampler, bank, category)
    part = scene.part
    n = config.num_frames
    lid = part.kind == "rotation" and category in ("laptop", "box")
    timeline = static_timeline(sampler, n) if negative else \
        sample_timeline(sampler, n, part.max_value, min_low=0.3 if lid else 0.0)
    camera = sample_intrinsics(sampler, config.width, config.height)
    mid = float(np.median(timeline.values))
    target = _face_world(part, LABEL_FRONT, mid).mean(axis=0)
    rot_cw, t_cw = sample_pose(sampler, camera, target, max(part.width_m, part.height_m), scene.bounds)
    shake_r, shake_t = camera_shake(sampler, n, config.fps, config.shake)
    T_ref_world = _hom(rot_cw, t_cw)
    cams = np.stack([_hom(shake_r[i], shake_t[i]) @ T_ref_world for i in range(n)])
    face = _choose_face(part, timeline.values, cams, camera)
    if face is None and not negative:
        return None
    present = sampler.chance("person_present", 1.0 if negative else 0.85) and allow_person
    walk = None
    if negative and (not timeline.reach.any() or sampler.chance("walks_by", 0.5)):
        eye = -T_ref_world[:3, :3].T @ T_ref_world[:3, 3]
        room = max(0.35, float(eye[2] - part.t_wl[2]) - 1.3)
        z = sampler.uniform("walk_z_m", 0.3, room) + part.t_wl[2]
        xs = sorted((sampler.uniform("walk_x0_m", -2.0, -0.5), sampler.uniform("walk_x1_m", 0.5, 2.0)))
        if sampler.chance("walk_leftwards", 0.5):
            xs = xs[::-1]
        walk = (np.array([xs[0], 0.0, z]), np.array([xs[1], 0.0, z]))
        timeline = Timeline(values=timeline.values, holding=np.zeros(n, bool), reach=np.zeros(n),
                            pattern="static")
    hint = None
    if part.kind == "rotation" and abs(part.axis_dir_l[1]) > 0.5:  # vertical hinge: stay out of the sweep
        grip_w = part.rot_wl @ part.grip_l + part.t_wl
        hinge_w = part.world_axis()[0]
        hint = float(np.sign(grip_w[0] - hinge_w[0])) or None
    folds_down = part.kind == "rotation" and abs(part.axis_dir_l[0]) > 0.5 and category not in ("laptop", "box")
    clear = part.width_m / 2 if folds_down or category == "drawer" else 0.0
    person = sample_person(sampler, bank, walk, side_hint=hint, clear_m=clear) if present else None
    return {"negative": negative, "category": category, "bank": bank, "scene": scene, "timeline": timeline,
            "camera": camera, "T_ref_world": T_ref_world, "cams": cams, "face": face or LABEL_FRONT,
            "person": person, "light": _light(sampler, scene)}


def _person_frames(person: Person | None, part: Part, timeline: Timeline, cams: NDArray[np.float64]
                   ) -> tuple[list[list[Surface]], NDArray[np.float64] | None]:
    """Per frame, the person's surfaces (world frame); and the feet positions (N, 3), None without a person."""
    n = len(timeline.values)
    if person is None:
        return [[] for _ in range(n)], None
    grips = np.stack([part.world_pose(float(v))[0] @ part.grip_l + part.world_pose(float(v))[1]
                      for v in timeline.values])
    outward = np.stack([part.world_pose(float(v))[0] @ np.array([0.0, 0.0, 1.0]) for v in timeline.values])
    hands = grips + 0.02 * outward
    rest = grips[0] + person.offset + np.array([0.0, 0.0, 0.25])
    roots = person.roots(grips, timeline.reach, rest)
    out = []
    for i in range(n):
        eye = -cams[i][:3, :3].T @ cams[i][:3, 3]
        facing = grips[i] - roots[i] if person.walk is None else (person.walk[1] - person.walk[0])
        out.append(person.surfaces(roots[i], facing, hands[i], float(timeline.reach[i]), eye, phase=i * 0.35))
    return out, roots


def _shadow_blobs(person: Person | None, roots: NDArray[np.float64] | None, n: int
                  ) -> list[tuple[tuple[NDArray[np.float64], float, float], ...]]:
    """Per frame, world-frame soft-shadow blobs of the person: feet on the floor and the body."""
    if person is None or roots is None:
        return [() for _ in range(n)]
    h = person.height_m
    return [((root + np.array([0.0, 0.0, 0.0]), 0.3 * h / 1.75, 0.45),
             (root + np.array([0.0, 0.55 * h, 0.0]), 0.45 * h / 1.75, 0.3)) for root in roots]


def _person_clear_of_camera(roots: NDArray[np.float64], cams: NDArray[np.float64], min_m: float = 1.2) -> bool:
    """True when the person's feet stay ``min_m`` (horizontally) away from the camera in every frame."""
    eyes = np.stack([-c[:3, :3].T @ c[:3, 3] for c in cams])
    gap = np.hypot(roots[:, 0] - eyes[:, 0], roots[:, 2] - eyes[:, 2])
    return bool(gap.min() >= min_m)


def _visible_enough(config: SynthConfig, plan: dict[str, Any], scale: int = 4) -> bool:
    """Cheap pre-check at 1/``scale`` resolution, untextured, of every frame.

    The labelled face is >= 30 % visible (positive clips), and the person covers <= 40 % of the image
    (a body filling the frame is a camera placed inside the action, not a usable clip).
    """
    camera: Camera = plan["camera"]
    small = camera.scaled(max(8, camera.width // scale), max(8, camera.height // scale))
    part: Part = plan["scene"].part
    timeline: Timeline = plan["timeline"]
    face: int = plan["face"]
    for i in range(config.num_frames):  # every frame, also in key-frame mode: the same seed, the same clip
        cam = plan["cams"][i]
        rot, t = part.world_pose(float(timeline.values[i]))
        world = [transform(s, rot, t) for s in part.moving] + plan["people"][i]
        surfaces = [transform(s, cam[:3, :3], cam[:3, 3]) for s in world]
        frame = render_surfaces(surfaces, [], small, textured=False)
        labels = np.array([s.label for s in surfaces] + [-1], np.int32)[frame.index]
        verts = clip_near(_face_world(part, face, float(timeline.values[i])) @ cam[:3, :3].T + cam[:3, 3])
        full = polygon_to_mask(small.project(verts), small.height, small.width).sum() if len(verts) >= 3 else 0
        if not plan["negative"] and (labels == face).sum() < 0.3 * full:
            return False
        if (labels == LABEL_PERSON).sum() > 0.4 * labels.size:
            return False
    return True


def simulate_clip(config: SynthConfig, seed: int) -> SimulatedClip:
    """Draw and render the clip of ``seed``; raises :class:`SynthError` if no draw passes the checks."""
    user_paths = user_photo_paths(config.textures_dir)
    # The kind of clip is drawn once, so that rejected attempts do not bias the category mix.
    kind = Sampler(np.random.default_rng(np.random.SeedSequence([seed, 2**31 - 1])))
    negative = kind.chance("negative", config.negative_fraction)
    category = kind.choice("category", config.categories)
    for attempt in range(config.max_attempts):
        sampler = Sampler(np.random.default_rng(np.random.SeedSequence([seed, attempt])))
        plan = _draw(config, sampler, user_paths, negative, category,
                     allow_person=attempt < config.max_attempts // 2)
        if plan is None:
            continue
        plan["people"], roots = _person_frames(plan["person"], plan["scene"].part, plan["timeline"], plan["cams"])
        plan["shadows"] = _shadow_blobs(plan["person"], roots, config.num_frames)
        if roots is not None and not _person_clear_of_camera(roots, plan["cams"]):
            _LOG.debug("seed %d attempt %d rejected: the person stands too close to the camera", seed, attempt)
            continue
        if (not plan["negative"] or roots is not None) and not _visible_enough(config, plan):
            _LOG.debug("seed %d attempt %d rejected: part hidden or person too large in some frame", seed, attempt)
            continue
        clip = _render(config, sampler, plan)
        if clip is None:
            continue
        clip.plan = {"seed": seed, "attempt": attempt, "generator": GENERATOR_VERSION, "draws": sampler.record,
                     "textures": plan["bank"].names()}
        return clip
    raise SynthError(f"seed {seed}: no valid clip in {config.max_attempts} attempts (visibility checks failed)")


def _render(config: SynthConfig, sampler: Sampler, plan: dict[str, Any]) -> SimulatedClip | None:
    scene: Scene = plan["scene"]
    part = scene.part
    timeline: Timeline = plan["timeline"]
    camera: Camera = plan["camera"]
    cams: NDArray[np.float64] = plan["cams"]
    light_pos, light = plan["light"]
    textures = [MipTexture(t) for t in plan["bank"].textures]
    people = plan["people"]
    n, h, w = config.num_frames, config.height, config.width
    order = _frames_to_render(config)
    k = len(order)
    rgb = np.empty((k, h, w, 3), np.uint8)
    depth = np.empty((k, h, w), np.float32)
    visible = np.zeros((k, h, w), bool)
    amodal = np.zeros((k, h, w), bool)
    person = np.zeros((k, h, w), bool)
    face: int = plan["face"]
    label_pixels = np.zeros((k, 6), np.int64)
    ao_radius = sampler.uniform("corner_shadow_m", 0.1, 0.35)
    fx: Effects | None = None
    for pos, i in enumerate(order):
        rot, t = part.world_pose(float(timeline.values[i]))
        world = list(scene.static) + [transform(s, rot, t) for s in part.moving] + people[i]
        cam = cams[i]
        surfaces = [transform(s, cam[:3, :3], cam[:3, 3]) for s in world]
        frame = render_surfaces(surfaces, textures, camera, exact_labels=_EXACT)
        surface_labels = np.array([s.label for s in surfaces], np.int64)
        labels = np.append(surface_labels, -1).astype(np.int32)[frame.index]
        blobs = tuple((cam[:3, :3] @ c + cam[:3, 3], r, k) for c, r, k in plan["shadows"][i])
        light_i = Light(position_m=cam[:3, :3] @ light_pos + cam[:3, 3], intensity=light.intensity,
                        ambient=light.ambient, color=light.color, falloff_m=light.falloff_m,
                        sun_dir=cam[:3, :3] @ light.sun_dir, sun_intensity=light.sun_intensity, occluders=blobs,
                        room_ao=(cam[:3, :3].T, -cam[:3, :3].T @ cam[:3, 3], scene.bounds[:2], ao_radius, 0.45))
        linear = shade(frame, camera, light_i, receivers=labels != LABEL_PERSON)
        if fx is None:
            fx = sample_effects(sampler, linear)
        moving_mask = (labels == LABEL_FRONT) | (labels == LABEL_BACK) | (labels == LABEL_PART)
        blur = (_part_shift(part, timeline, cams, i, camera), moving_mask) if i > 0 and moving_mask.any() else None
        rgb[pos] = apply_effects(linear, fx, sampler.rng, _image_shift(cams, i, camera), object_blur=blur)
        depth[pos] = frame.depth_m
        person[pos] = labels == LABEL_PERSON
        per_surface = np.bincount(frame.index.ravel() + 1, minlength=len(surfaces) + 1)[1:]
        np.add.at(label_pixels[pos], surface_labels, per_surface)
        if not plan["negative"]:
            visible[pos] = labels == face
            verts = clip_near(_face_world(part, face, float(timeline.values[i])) @ cam[:3, :3].T + cam[:3, 3])
            amodal[pos] = polygon_to_mask(camera.project(verts), h, w) if len(verts) >= 3 else False
            if visible[pos].sum() < max(0.25 * amodal[pos].sum(), 0.002 * w * h):
                _LOG.debug("attempt rejected: frame %d shows %d of %d face pixels", i, visible[pos].sum(),
                           amodal[pos].sum())
                return None
    if fx is None:
        raise SynthError("clip has no frames")
    T_cam_ref = np.stack([cams[i] @ np.linalg.inv(cams[0]) for i in order])
    values = timeline.values if not plan["negative"] else np.zeros(n)
    return SimulatedClip(camera=camera, rgb=rgb, depth_m=depth, visible=visible, amodal=amodal, person=person,
                         T_cam_ref=T_cam_ref, T_ref_world=plan["T_ref_world"], part=part,
                         positive=not plan["negative"], values=values[order], face_label=face, plan={}, effects=fx,
                         label_pixels=label_pixels, frame_indices=np.asarray(order, np.int64), all_values=values)


def _frames_to_render(config: SynthConfig) -> list[int]:
    """Every frame, or only the key frames when ``config.render_frames == "keyframes"``."""
    return list(config.keyframes) if config.render_frames == "keyframes" else list(range(config.num_frames))


def _part_shift(part: Part, timeline: Timeline, cams: NDArray[np.float64], i: int, camera: Camera
                ) -> NDArray[np.float64]:
    """Image motion (du, dv) in pixels of the part's grip point between frames i-1 and i."""
    pts = []
    for f in (i - 1, i):
        rot, t = part.world_pose(float(timeline.values[f]))
        grip = rot @ part.grip_l + t
        pts.append(cams[f][:3, :3] @ grip + cams[f][:3, 3])
    uv = camera.project(np.stack(pts))
    d = uv[1] - uv[0]
    return d if np.all(np.isfinite(d)) else np.zeros(2)


def _image_shift(cams: NDArray[np.float64], i: int, camera: Camera) -> NDArray[np.float64]:
    """Image motion (du, dv) in pixels of a point 2 m ahead between frames i-1 and i (camera shake)."""
    if i == 0:
        return np.zeros(2)
    point_world = np.linalg.inv(cams[i]) @ np.array([0.0, 0.0, 2.0, 1.0])
    a = camera.project((cams[i - 1] @ point_world)[:3])
    b = camera.project((cams[i] @ point_world)[:3])
    d = b - a
    return d if np.all(np.isfinite(d)) else np.zeros(2)

