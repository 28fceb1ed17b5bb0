"""The flow-consistent fit on exact synthetic flow (no images): points of a moving 3D part projected with the
default camera 3 frames apart (the flow stage's pairs at 30 fps and ``gap_s`` 0.1), plus Gaussian noise."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray

from arti3d.articulate.flow_fit import (
    FlowFitConfig,
    FlowSamples,
    fit_flow,
    flow_gradient,
    flow_hinge,
    hinge_stillness,
    hinges_in_view_plane,
    integrate_increments,
    model_for_axis,
    plane_basis,
    projection_jacobians,
    translation_in_plane,
)
from arti3d.geometry.camera import Camera
from arti3d.geometry.motion import rotate_points, rotation_matrices
from arti3d.geometry.plane import Plane

from ..tolerances import DTYPE_TOL

FRAMES, GAP = 30, 3
#: The flow's noise, pixels: DIS on real video is good to a few tenths of a pixel on textured surfaces.
NOISE_PX = 0.3


@dataclass(frozen=True)
class Part:
    """A part's sampled flow and what the fit is told about it (plane, centroid and size at frame ``reference``)."""

    samples: FlowSamples
    plane: Plane
    centroid_m: NDArray[np.float64]
    radius_m: float
    reference: int


def _observe(points_at: Callable[[int], NDArray[np.float64]], camera: Camera, rng: np.random.Generator,
             reference: int = 0, noise_px: float = NOISE_PX) -> Part:
    """Pairs (t, t + GAP): the projected points at t and their motion to t + GAP, plus noise."""
    sources, points, residuals = [], [], []
    for t in range(FRAMES - GAP):
        a, b = camera.project(points_at(t)), camera.project(points_at(t + GAP))
        sources.append(t)
        points.append(a)
        residuals.append(b - a + rng.normal(0.0, noise_px, a.shape))
    src = np.array(sources, dtype=np.int64)
    samples = FlowSamples(sources=src, targets=src + GAP, points_px=tuple(points), residuals_px=tuple(residuals),
                          noise_px=np.full(src.size, noise_px))
    x = points_at(reference)
    centroid = x.mean(axis=0)
    # the grids below are row-major with 15 columns: x[1] - x[0] runs along a row, x[15] - x[0] down a column
    plane = Plane.from_point_normal(centroid, np.cross(x[1] - x[0], x[15] - x[0]))
    return Part(samples, plane, centroid, float(np.max(np.linalg.norm(x - centroid, axis=1))), reference)


def _yaw(deg: float) -> NDArray[np.float64]:
    return rotation_matrices([0.0, 1.0, 0.0], [math.radians(deg)])[0]


#: The door: 0.6 x 0.8 m, its vertical hinge on its left edge 2 m ahead; positive angles (right-hand rule about
#: the camera's y axis, which points down) bring its free edge towards the camera.
HINGE_POINT = np.array([-0.3, 0.0, 2.0])
HINGE_DIRECTION = np.array([0.0, 1.0, 0.0])
OPENING_DEG = 40.0


def _door(yaw_deg: float) -> tuple[Callable[[int], NDArray[np.float64]], NDArray[np.float64]]:
    """(points at frame t, angles) of the door turned ``yaw_deg`` about its hinge at frame 0, opening 40 degrees."""
    right = _yaw(yaw_deg) @ np.array([1.0, 0.0, 0.0])
    u, v = np.meshgrid(np.linspace(0.02, 0.58, 15), np.linspace(-0.38, 0.38, 20))
    grid = HINGE_POINT + u.ravel()[:, None] * right + v.ravel()[:, None] * HINGE_DIRECTION
    angles = np.radians(np.linspace(0.0, OPENING_DEG, FRAMES))
    return (lambda t: rotate_points(grid, HINGE_POINT, HINGE_DIRECTION, [angles[t]])[0]), angles


#: The drawer: a 0.44 x 0.2 m front facing the camera 1.9 m ahead, below eye level, pulled out by 0.3 m.
TRAVEL_M = 0.3


def _drawer(direction: NDArray[np.float64] | tuple[float, ...]) -> Callable[[int], NDArray[np.float64]]:
    d = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
    u, v = np.meshgrid(np.linspace(-0.22, 0.22, 15), np.linspace(-0.1, 0.1, 10))
    grid = np.stack([0.1 + u.ravel(), 0.3 + v.ravel(), np.full(u.size, 1.9)], axis=1)
    travel = np.linspace(0.0, TRAVEL_M, FRAMES)
    return lambda t: grid + travel[t] * d


def _fit(part: Part, camera: Camera, config: FlowFitConfig | None = None):  # type: ignore[no-untyped-def]
    result = fit_flow(part.samples, part.plane, part.centroid_m, part.radius_m, camera, 0, FRAMES, part.reference,
                      config)
    assert result is not None
    return result


def _sign_free_deg(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    c = abs(float(a @ b)) / float(np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, c)))


def _line_distance_m(point: NDArray[np.float64], direction: NDArray[np.float64], q: NDArray[np.float64]) -> float:
    d = direction / np.linalg.norm(direction)
    r = q - point
    return float(np.linalg.norm(r - (r @ d) * d))


# --------------------------------------------------------------------------------------------- fit_flow
@pytest.mark.parametrize(("yaw_deg", "reference"), [(0.0, 0), (30.0, 0), (30.0, 15)],
                         ids=["frontal", "turned", "turned-mid-reference"])
def test_door_flow_is_a_rotation_about_its_hinge(yaw_deg: float, reference: int, camera: Camera,
                                                 rng: np.random.Generator) -> None:
    points_at, _ = _door(yaw_deg)
    result = _fit(_observe(points_at, camera, rng, reference), camera)
    assert result.kind == "rotation" and result.models[0].kind == "rotation"
    assert result.explained > 0.9 and result.margin > 0.1  # measured: 0.97-1.0 and 0.21-0.27
    assert _sign_free_deg(result.direction, HINGE_DIRECTION) < 3.0
    for end in (-0.4, 0.4):  # the hinge line passes within 3 cm of the door's hinge, top and bottom
        assert _line_distance_m(result.point_m, result.direction, HINGE_POINT + end * HINGE_DIRECTION) < 0.03
    assert result.values.shape == (FRAMES,) and result.values[0] == 0.0
    # the angle turned about the true hinge direction (the fitted direction's sign is free)
    total_deg = math.degrees(float(result.values[-1]) * float(np.sign(result.direction @ HINGE_DIRECTION)))
    # measured: +2.7 % (turned) to +5.7 % (turned, reference mid-way): each 4-degree pair is linearised at its
    # first frame (before the states of the interleaved chains were interpolated: +6 % to +8 %)
    assert total_deg == pytest.approx(OPENING_DEG, rel=0.10)


def test_door_passing_the_frontal_view_turns_by_its_opening(camera: Camera, rng: np.random.Generator) -> None:
    # The pairs (3 frames apart) start at every frame: the chains from frames 1 and 2 start from the part's state
    # interpolated between frames 0 and 3. Lifting them onto the frame-0 plane instead (the nearest earlier known
    # state) gave 30.6 of 40 degrees here (-24 %, noise-free too): where the flow is mostly depth, a lagging
    # plane makes each increment too small and the lag grows. Measured now: 39.4 (-1.6 %).
    points_at, _ = _door(-30.0)  # turned away by 30 degrees, opening through the frontal view to 10 degrees
    result = _fit(_observe(points_at, camera, rng), camera)
    assert result.kind == "rotation" and _sign_free_deg(result.direction, HINGE_DIRECTION) < 3.0
    total_deg = math.degrees(float(result.values[-1]) * float(np.sign(result.direction @ HINGE_DIRECTION)))
    assert total_deg == pytest.approx(OPENING_DEG, rel=0.05)


def _swinging(yaw_deg: float, swing_deg: float) -> Callable[[int], NDArray[np.float64]]:
    """Points at frame t of the door turned ``yaw_deg`` at frame 0, still to frame 10, swung by ``swing_deg`` over
    frames 10-20 (3 frames per pair: 18-27 degrees a pair), then still."""
    right = _yaw(yaw_deg) @ np.array([1.0, 0.0, 0.0])
    u, v = np.meshgrid(np.linspace(0.02, 0.58, 15), np.linspace(-0.38, 0.38, 20))
    grid = HINGE_POINT + u.ravel()[:, None] * right + v.ravel()[:, None] * HINGE_DIRECTION
    angles = np.radians(np.interp(np.arange(FRAMES), [0, 10, 20, FRAMES - 1], [0.0, 0.0, swing_deg, swing_deg]))
    return lambda t: rotate_points(grid, HINGE_POINT, HINGE_DIRECTION, [angles[t]])[0]


@pytest.mark.parametrize(("yaw_deg", "swing_deg"), [(-60.0, 80.0), (30.0, 80.0), (-30.0, 60.0)])
def test_a_fast_swing_turns_by_its_swing(yaw_deg: float, swing_deg: float, camera: Camera,
                                         rng: np.random.Generator) -> None:
    # With FlowFitConfig.exact_steps each pair's value is corrected for its points' exact motion: solved on the
    # first-order flow at its first frame only (the default), a 27-degree step moves the free edge's pixels less
    # than that flow says, and these swings come out at 41 (-60 -> +20), 67 (30 -> 110) and 76 degrees (-30 -> 30,
    # a poor hinge); corrected 80.0, 80.9 and 61.8, and given the true hinge 81.5, 79.8 and 59.9.
    exact = FlowFitConfig(exact_steps=True)
    part = _observe(_swinging(yaw_deg, swing_deg), camera, rng)
    first_order = _fit(part, camera)
    first_deg = math.degrees(float(first_order.values[-1]) * float(np.sign(first_order.direction @ HINGE_DIRECTION)))
    result = _fit(part, camera, exact)
    assert result.kind == "rotation" and _sign_free_deg(result.direction, HINGE_DIRECTION) < 3.0
    total_deg = math.degrees(float(result.values[-1]) * float(np.sign(result.direction @ HINGE_DIRECTION)))
    assert total_deg == pytest.approx(swing_deg, rel=0.05)
    assert abs(total_deg - swing_deg) < abs(first_deg - swing_deg)
    true = model_for_axis("rotation", HINGE_POINT, HINGE_DIRECTION, part.samples, part.plane, 0, camera, 0, FRAMES,
                          exact)
    assert true is not None and true.explained > 0.99
    true_deg = math.degrees(float(true.values[-1]) * float(np.sign(true.direction @ HINGE_DIRECTION)))
    assert true_deg == pytest.approx(swing_deg, rel=0.03)


def _check_drawer(direction: tuple[float, ...], camera: Camera, rng: np.random.Generator,
                  config: FlowFitConfig | None = None) -> None:
    truth = np.asarray(direction) / np.linalg.norm(direction)
    result = _fit(_observe(_drawer(truth), camera, rng), camera, config)
    assert result.kind == "translation" and result.margin > 0.05  # measured: 0.10-0.17
    assert _sign_free_deg(result.direction, truth) < 5.0
    travel = float(result.values[-1]) * float(np.sign(result.direction @ truth))
    assert travel == pytest.approx(TRAVEL_M, rel=0.10)


def test_drawer_pulled_along_its_normal_is_a_translation(camera: Camera, rng: np.random.Generator) -> None:
    _check_drawer((0.0, 0.0, -1.0), camera, rng)  # measured: 1.8 degrees, 0.286 m


@pytest.mark.parametrize("direction", [(0.2, 0.1, -1.0), (0.3, -0.2, -1.0)])
def test_drawer_pulled_obliquely_is_a_translation_on_a_fine_direction_grid(direction: tuple[float, ...],
                                                                           camera: Camera,
                                                                           rng: np.random.Generator) -> None:
    # measured with 4000 directions: 1.0 degree, 0.295 m (with the default 400 see the xfail below)
    _check_drawer(direction, camera, rng, FlowFitConfig(direction_steps=4000))


@pytest.mark.xfail(strict=True, reason="the default direction search (400 directions, then 48 within 15 degrees, "
                   "about 4 degrees apart) stops 4 degrees off, and the out-of-plane displacement, weakly seen in "
                   "a small part's expansion, follows: 0.266 m of 0.3 (-11 %); (0.3, -0.2, -1): 0.333 m (+11 %)")
def test_drawer_pulled_obliquely_is_a_translation_on_the_default_grid(camera: Camera,
                                                                      rng: np.random.Generator) -> None:
    _check_drawer((0.2, 0.1, -1.0), camera, rng)


def test_sideways_slide_is_a_translation_in_the_plane(camera: Camera, rng: np.random.Generator) -> None:
    result = _fit(_observe(_drawer((1.0, 0.0, 0.0)), camera, rng), camera)
    assert result.kind == "translation"
    # measured: 3.9 degrees, noise-free too (the direction grid's spacing; a slide along the image's x axis lies
    # on the rim of the half-sphere of directions)
    assert _sign_free_deg(result.direction, np.array([1.0, 0.0, 0.0])) < 5.0
    assert abs(float(result.values[-1])) == pytest.approx(TRAVEL_M, rel=0.05)  # measured: 0.305 m


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 100.0])
def test_translation_in_plane_is_the_slide_within_the_parts_plane(angle_deg: float, camera: Camera,
                                                                  rng: np.random.Generator) -> None:
    # the drawer's front (facing the camera: its plane is z = 1.9) slides within its plane, at angle_deg from x
    a = math.radians(angle_deg)
    truth = np.array([math.cos(a), math.sin(a), 0.0])
    part = _observe(_drawer(truth), camera, rng)
    model = translation_in_plane(part.samples, part.plane, part.centroid_m, part.reference, camera, 0, FRAMES)
    assert model is not None and model.kind == "translation"
    assert abs(float(model.direction @ part.plane.n)) < 1e-9  # in the plane by construction
    # the best of 24 in-plane directions (7.5 degrees apart): measured 0.0, 0.0 and 2.5 degrees off
    assert _sign_free_deg(model.direction, truth) < 3.75 + 0.5
    assert model.explained > 0.9 and abs(float(model.values[-1])) == pytest.approx(TRAVEL_M, rel=0.1)
    # a drawer pulled out along its normal, below and beside the optical axis, expands away from the image
    # centre, which a slide in its plane partly mimics (measured 0.78 of the flow), but its normal explains it
    pulled = _observe(_drawer((0.0, 0.0, -1.0)), camera, rng)
    other = translation_in_plane(pulled.samples, pulled.plane, pulled.centroid_m, 0, camera, 0, FRAMES)
    normal = model_for_axis("translation", pulled.centroid_m, pulled.plane.n, pulled.samples, pulled.plane, 0,
                            camera, 0, FRAMES)
    assert other is not None and normal is not None
    assert other.explained < 0.85 < 0.95 < normal.explained


def test_nothing_moving_gives_no_fit(camera: Camera, rng: np.random.Generator) -> None:
    part = _observe(_drawer((0.0, 0.0, -1.0)), camera, rng)
    still = FlowSamples(sources=part.samples.sources, targets=part.samples.targets,
                        points_px=part.samples.points_px,
                        residuals_px=tuple(rng.normal(0.0, NOISE_PX, r.shape) for r in part.samples.residuals_px),
                        noise_px=part.samples.noise_px)
    assert fit_flow(still, part.plane, part.centroid_m, part.radius_m, camera, 0, FRAMES, 0) is None
    empty = FlowSamples(sources=np.zeros(0, np.int64), targets=np.zeros(0, np.int64), points_px=(), residuals_px=())
    assert fit_flow(empty, part.plane, part.centroid_m, part.radius_m, camera, 0, FRAMES, 0) is None


# --------------------------------------------------------------------------------------------- model_for_axis
def test_the_true_hinge_explains_the_flow_and_a_wrong_one_does_not(camera: Camera, rng: np.random.Generator) -> None:
    points_at, angles = _door(30.0)
    part = _observe(points_at, camera, rng)
    args = (part.samples, part.plane, 0, camera, 0, FRAMES)
    true = model_for_axis("rotation", HINGE_POINT, HINGE_DIRECTION, *args)
    assert true is not None and true.kind == "rotation" and true.explained > 0.95
    np.testing.assert_allclose(np.degrees(true.values), np.degrees(angles), atol=0.1 * OPENING_DEG)
    across = np.cross(part.plane.n, HINGE_DIRECTION)  # a horizontal hinge through the door's centre
    wrong = model_for_axis("rotation", part.centroid_m, across / np.linalg.norm(across), *args)
    assert wrong is not None and wrong.explained < true.explained - 0.3
    still = FlowSamples(sources=part.samples.sources, targets=part.samples.targets, points_px=part.samples.points_px,
                        residuals_px=tuple(np.zeros_like(r) for r in part.samples.residuals_px))
    assert model_for_axis("rotation", HINGE_POINT, HINGE_DIRECTION, still, part.plane, 0, camera, 0, FRAMES) is None


# --------------------------------------------------------------------------------------------- flow_gradient / hinge
def test_flow_gradient_tells_a_hinged_door_from_a_slide(camera: Camera, rng: np.random.Generator) -> None:
    door = _observe(_door(30.0)[0], camera, rng).samples
    slide = _observe(_drawer((1.0, 0.0, 0.0)), camera, rng).samples
    door_gradient = flow_gradient(door, door.moving(1.0, 3.0))
    slide_gradient = flow_gradient(slide, slide.moving(1.0, 3.0))
    assert door_gradient is not None and slide_gradient is not None
    # the door's flow grows from 0 at its hinge; the grid's nearest column is 2 cm from it and the 10th percentile
    # of the magnitudes lies about 8 cm in of the door's 60 cm: ~0.1 (measured 0.11), 0 for a perfect sample
    assert door_gradient.uniformity < 0.25
    assert slide_gradient.uniformity > 0.9  # measured 0.99
    assert flow_gradient(door, np.zeros(door.sources.size, dtype=bool)) is None


def _pixel_distance(line: tuple[float, float, float, float], point: NDArray[np.float64]) -> float:
    a, b = np.array(line[:2]), np.array(line[2:])
    d = (b - a) / np.linalg.norm(b - a)
    r = point - a
    return abs(float(r[0] * d[1] - r[1] * d[0]))


def test_flow_hinge_finds_the_hinge_image(camera: Camera, rng: np.random.Generator) -> None:
    door = _observe(_door(30.0)[0], camera, rng).samples
    hinge = flow_hinge(door, door.moving(1.0, 3.0))
    assert hinge is not None and hinge.pairs == door.sources.size and hinge.rank_one > 0.8
    for end in (-0.4, 0.4):
        image = camera.project(HINGE_POINT + end * HINGE_DIRECTION)
        assert _pixel_distance(hinge.line_px, image) < 3.0  # measured: 1 px, at a door 170 px wide
    # a slide has no gradient: no line without noise; with noise, a gradient of 0.5 px across the part shows in a
    # pair or two of the 27 (measured: 0-2), far from the part
    exact = _observe(_drawer((1.0, 0.0, 0.0)), camera, rng, noise_px=0.0).samples
    assert flow_hinge(exact, exact.moving(1.0, 3.0)) is None
    slide = _observe(_drawer((1.0, 0.0, 0.0)), camera, rng).samples
    spurious = flow_hinge(slide, slide.moving(1.0, 3.0))
    assert spurious is None or spurious.pairs <= 3
    assert flow_hinge(door, np.zeros(door.sources.size, dtype=bool)) is None


def test_hinge_stillness_prefers_the_hinge_over_the_other_edges(camera: Camera, rng: np.random.Generator) -> None:
    door = _observe(_door(30.0)[0], camera, rng).samples
    moving = door.moving(1.0, 3.0)
    corners = camera.project(np.array([HINGE_POINT + s * 0.4 * HINGE_DIRECTION for s in (-1, 1)]))
    free = camera.project(rotate_points(np.array([HINGE_POINT + [0.6, 0, 0] + s * 0.4 * HINGE_DIRECTION
                                                  for s in (-1, 1)]), HINGE_POINT, HINGE_DIRECTION,
                                        [math.radians(-30.0)])[0])
    hinge = hinge_stillness(door, moving, corners.reshape(4))
    assert hinge is not None and hinge > 0.7  # measured 0.90: the points by the hinge barely move
    top = hinge_stillness(door, moving, np.concatenate([corners[0], free[0]]))
    across = hinge_stillness(door, moving, np.concatenate([0.5 * (corners[0] + free[0]),
                                                           0.5 * (corners[1] + free[1])]))
    far = hinge_stillness(door, moving, free.reshape(4))
    assert top is not None and across is not None and far is not None
    assert max(top, across, far) < 0.3  # measured: 0.0 for all three
    # a slide moves alike everywhere: no line is still
    slide = _observe(_drawer((1.0, 0.0, 0.0)), camera, rng).samples
    side = camera.project(np.array([[-0.12, 0.2, 1.9], [-0.12, 0.4, 1.9]]))
    value = hinge_stillness(slide, slide.moving(1.0, 3.0), side.reshape(4))
    assert value is not None and value < 0.2  # measured 0.01
    assert hinge_stillness(door, np.zeros(door.sources.size, dtype=bool), corners.reshape(4)) is None
    # the door turning in a third of the moving pairs only, the others moved alike all over (an arm crossing it, a
    # reflection): its hinge still shows as still
    alike = tuple(np.tile([float(np.median(np.linalg.norm(r, axis=1))), 0.0], (r.shape[0], 1))
                  + rng.normal(0.0, NOISE_PX, r.shape) for r in door.residuals_px[9:])
    mixed = FlowSamples(sources=door.sources, targets=door.targets, points_px=door.points_px,
                        residuals_px=door.residuals_px[:9] + alike)
    value = hinge_stillness(mixed, np.ones(door.sources.size, dtype=bool), corners.reshape(4))
    assert value is not None and value > 0.7  # measured 0.86; the pairs' median would be about 0
    assert hinge_stillness(door, moving, np.zeros(4)) is None


# --------------------------------------------------------------------------------------------- FlowSamples
def test_moving_pairs_exceed_both_the_floor_and_the_noise() -> None:
    points = tuple(np.zeros((3, 2)) for _ in range(4))
    # median magnitudes 0.5, 1.5, 2.5, 4.0 px
    flows = tuple(np.array([[m, 0.0], [0.0, m], [0.6 * m, 0.8 * m]]) for m in (0.5, 1.5, 2.5, 4.0))
    sources = np.arange(4, dtype=np.int64)
    quiet = FlowSamples(sources=sources, targets=sources + 3, points_px=points, residuals_px=flows)
    np.testing.assert_array_equal(quiet.moving(1.0, 3.0), [False, True, True, True])  # no noise level: the floor
    noisy = FlowSamples(sources=sources, targets=sources + 3, points_px=points, residuals_px=flows,
                        noise_px=np.array([0.1, 0.6, 0.6, 1.0]))
    np.testing.assert_array_equal(noisy.moving(1.0, 3.0), [False, False, True, True])  # 1.5 < 3 x 0.6 < 2.5
    np.testing.assert_allclose(noisy.mean_flow_px, [0.5, 1.5, 2.5, 4.0])
    empty = FlowSamples(sources=sources[:1], targets=sources[:1] + 3, points_px=(np.zeros((0, 2)),),
                        residuals_px=(np.zeros((0, 2)),))
    np.testing.assert_array_equal(empty.moving(0.0, 0.0), [False])
    np.testing.assert_array_equal(empty.mean_flow_px, [0.0])


# --------------------------------------------------------------------------------------------- integrate_increments
def test_integrated_increments_are_exact_on_a_linear_sequence(rng: np.random.Generator) -> None:
    first, count, slope = 5, 20, 0.03
    sources = np.concatenate([np.arange(first, first + count - 3), np.arange(first, first + count - 1, 4)])
    targets = np.concatenate([sources[:count - 3] + 3, sources[count - 3:] + 1])
    increments = slope * (targets - sources).astype(np.float64)
    weights = rng.uniform(0.5, 2.0, sources.size)
    values = integrate_increments(sources, targets, increments, weights, first, count, smoothness=0.05)
    # a linear sequence has no second differences: the smoothness term costs nothing
    rtol, atol = DTYPE_TOL["float64"]
    np.testing.assert_allclose(values, slope * np.arange(count), rtol=rtol, atol=1e3 * atol)  # a 19-unknown solve
    assert values[0] == 0.0
    np.testing.assert_array_equal(integrate_increments(sources[:0], targets[:0], increments[:0], weights[:0], 0, 1,
                                                       0.05), [0.0])


def test_integration_weights_decide_between_conflicting_pairs() -> None:
    # two measurements of the same change, 1.0 (weight 3) and 2.0 (weight 1): the weighted mean 1.25
    values = integrate_increments(np.array([0, 0]), np.array([1, 1]), np.array([1.0, 2.0]), np.array([3.0, 1.0]), 0,
                                  2, smoothness=0.0)
    np.testing.assert_allclose(values, [0.0, 1.25])


# --------------------------------------------------------------------------------------------- geometry helpers
def test_plane_basis_is_right_handed_and_horizontal(rng: np.random.Generator) -> None:
    normals = rng.normal(size=(50, 3))
    normals = np.concatenate([normals, [[0.0, 1.0, 0.0], [0.0, -0.95, 0.1], [0.0, 0.0, 1.0]]])
    for n in normals:
        n = n / np.linalg.norm(n)
        e1, e2 = plane_basis(n * 3.0)  # the normal need not be unit
        np.testing.assert_allclose([np.linalg.norm(e1), np.linalg.norm(e2), e1 @ n, e2 @ n, e1 @ e2], [1, 1, 0, 0, 0],
                                   atol=1e-12)
        np.testing.assert_allclose(np.cross(e1, e2), n, atol=1e-12)
        if abs(n[1]) < 0.9:
            assert e1[1] == pytest.approx(0.0, abs=1e-12)  # horizontal: in the camera's x-z plane


def test_projection_jacobians_match_finite_differences(camera: Camera, rng: np.random.Generator) -> None:
    points = rng.uniform([-1.0, -0.8, 1.0], [1.0, 0.8, 4.0], (20, 3))
    jac = projection_jacobians(points, camera)
    assert jac.shape == (20, 2, 3)
    h = 1e-6
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        numeric = (camera.project(points + step) - camera.project(points - step)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, axis], numeric, rtol=1e-6, atol=1e-4)  # central differences, px/m


def test_predicted_unit_flows_match_moving_the_plane_points(camera: Camera, rng: np.random.Generator) -> None:
    """The sweep's closed-form unit flows (``_pair_terms``) are the image motion of the plane's points per radian
    (hinges) or metre (slides): central differences of projecting the moved 3D points."""
    from arti3d.articulate.flow_fit import _Candidates, _pair_terms

    plane = Plane.from_normal_offset(np.array([0.3, -0.1, -1.0]) / np.linalg.norm([0.3, -0.1, -1.0]), -1.8)
    uv = rng.uniform([20.0, 20.0], [620.0, 460.0], (50, 2))
    rays = camera.rays(uv)
    depth = plane.offset_m / (rays @ plane.n)
    points = rays * depth[:, None]
    directions = rng.normal(size=(6, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hinge_points = rng.normal(size=(6, 3)) * 0.3 + [0.0, 0.0, 1.8]
    residuals = rng.normal(size=(50, 2))
    weights = rng.uniform(0.5, 1.0, 50)
    normals, offsets = np.tile(plane.n, (6, 1)), np.full(6, plane.offset_m)
    h = 1e-6
    for kind in ("rotation", "translation"):
        gr, gg, gu, gv = _pair_terms(_Candidates(kind, hinge_points, directions), rays, residuals, weights, normals,
                                     offsets, camera)
        for c in range(6):
            if kind == "rotation":
                def moved(t: float, c: int = c) -> NDArray[np.float64]:
                    return rotate_points(points, hinge_points[c], directions[c], [t])[0]
            else:
                def moved(t: float, c: int = c) -> NDArray[np.float64]:
                    return points + t * directions[c]
            numeric = (camera.project(moved(h)) - camera.project(moved(-h))) / (2 * h)
            np.testing.assert_allclose(np.stack([gu[c], gv[c]], axis=1), numeric, rtol=1e-5, atol=1e-3)
            assert gr[c] == pytest.approx(float(np.sum(weights[:, None] * numeric * residuals)), rel=1e-5)
            assert gg[c] == pytest.approx(float(np.sum(weights[:, None] * numeric**2)), rel=1e-5)
    behind = _pair_terms(_Candidates("translation", hinge_points, directions), rays, residuals, weights, normals,
                         -offsets, camera)  # the plane behind the camera: no ray meets it, nothing is predicted
    np.testing.assert_array_equal(behind[0], 0.0)
    np.testing.assert_array_equal(behind[1], 0.0)


def test_exact_motion_of_the_lifted_points(camera: Camera, rng: np.random.Generator) -> None:
    """``_Lifted.flow`` is the image motion of the plane's points moved by a finite value (rotating or sliding the
    3D points and projecting them), and ``_debiased`` finds the value whose exact motion the first-order solve
    reads as its own solution: given the first-order reading of a 25-degree turn, it returns the turn."""
    from arti3d.articulate.flow_fit import _Candidates, _debiased, _Lifted, _pair_terms

    plane = Plane.from_normal_offset(np.array([0.3, -0.1, -1.0]) / np.linalg.norm([0.3, -0.1, -1.0]), -1.8)
    uv = rng.uniform([20.0, 20.0], [620.0, 460.0], (50, 2))
    rays = camera.rays(uv)
    points = rays * (plane.offset_m / (rays @ plane.n))[:, None]
    directions = rng.normal(size=(4, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hinge_points = rng.normal(size=(4, 3)) * 0.1 + points.mean(axis=0)
    normals, offsets = np.tile(plane.n, (4, 1)), np.full(4, plane.offset_m)
    weights = np.ones(50)
    for kind, value in (("rotation", math.radians(25.0)), ("translation", 0.08)):
        cands = _Candidates(kind, hinge_points, directions)
        lifted = _Lifted.of(cands, rays, normals, offsets, camera)
        values = np.full(4, value)
        flow, ok = lifted.flow(values)
        for c in range(4):
            moved = (rotate_points(points, hinge_points[c], directions[c], [value])[0] if kind == "rotation"
                     else points + value * directions[c])
            expected = camera.project(moved) - camera.project(points)
            np.testing.assert_allclose(flow[c][ok[c]], expected[ok[c]], atol=1e-6)  # px
        assert ok.mean() > 0.9
        # the first-order solve of that exact flow reads a different value; _debiased inverts that reading
        _, gg, gu, gv = _pair_terms(cands, rays, np.zeros((50, 2)), weights, normals, offsets, camera)
        reading = np.einsum("ck,ck->c", gu * ok, flow[..., 0]) + np.einsum("ck,ck->c", gv * ok, flow[..., 1])
        reading = reading / gg
        assert np.max(np.abs(reading - value)) > 0.01 * value  # to first order the step is misread
        index = np.arange(4)
        found, _ = _debiased(lifted, index, weights, normals, offsets, reading, gu, gv, gg)
        np.testing.assert_allclose(found, value, rtol=1e-3)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"angle_steps": 2}, "angle_steps must be >= 3"), ({"max_points": 0}, "max_points must be >= 3"),
    ({"passes": -1}, "passes >= 0"), ({"search_points": 2}, "search_points >= 3"),
    ({"offset_reach": 0.0}, "offset_reach > 0"), ({"huber_scale": 0.0}, "huber_scale > 0"),
])
def test_fit_config_rejects_bad_values(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FlowFitConfig(**kwargs)  # type: ignore[arg-type]


def test_hinges_turned_in_their_view_plane_project_onto_one_line() -> None:
    camera = Camera.default(320, 240)
    point, direction = np.array([-0.25, 0.1, 2.2]), np.array([0.0, 1.0, 0.0])
    normal = np.array([0.0, 0.0, -1.0])
    points, directions, normals = hinges_in_view_plane(point, direction, normal, [math.radians(-12.0),
                                                                               math.radians(12.0)])
    assert points.shape == directions.shape == normals.shape == (3, 3)
    assert np.allclose(points[0], point) and np.allclose(directions[0], direction)
    line = camera.project(np.stack([point - 0.4 * direction, point + 0.4 * direction]))
    a, b = line[0], line[1]
    offset = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    for p, d, n, turn in zip(points[1:], directions[1:], normals[1:], (-12.0, 12.0), strict=True):
        ends = camera.project(np.stack([p - 0.4 * d, p + 0.4 * d]))
        assert np.max(np.abs((ends - a) @ offset)) < 1e-6  # on the same 2D line
        assert math.degrees(math.acos(float(d @ direction))) == pytest.approx(abs(turn), abs=1e-6)
        assert abs(float(n @ d)) < 1e-9  # the part's plane still holds its hinge
