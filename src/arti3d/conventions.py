"""The one statement of frames, units and the pixel grid used everywhere in arti3d.

Camera frame (the only 3D frame of the project)
    The OpenCV camera frame of the clip: x right, y down, z forward (along the optical axis),
    in metres, camera centre at the origin. Every 3D quantity in arti3d (points, plane normals,
    axes, depth) is expressed in it unless a function name says otherwise.

Pixel grid
    u to the right (column), v down (row). The integer pixel (u, v) is the *centre* of the pixel in
    column u, row v, so the image covers [-0.5, W - 0.5] x [-0.5, H - 0.5] and a centred principal
    point is ((W - 1) / 2, (H - 1) / 2), as in the official ScanNet camera (f 571.623718 px,
    c (319.5, 239.5) at 640x480). Results are always reported in the video's own pixels; the
    aspect ratio is never squashed.

Images
    RGB uint8 arrays of shape (H, W, 3); torch tensors are float (3, H, W) in [0, 1]. BGR appears
    only inside the ``official`` detector preset. Boxes are xyxy in pixels with
    0 <= x1 < x2 <= W. Masks are bool arrays of shape (H, W).

Angles
    Radians inside the code. Degrees only at the edges: CLI flags, our JSON files (keys ending in
    ``_deg``) and printed tables. URDF (radians, metres) and glTF (metres, radians, +Y up, camera
    looking along -Z) keep their own specs' units.

Planes
    A plane is a unit normal n and an offset d in metres with n . X = d for points X on it. We keep
    d > 0, i.e. n points from the camera towards the plane (the authors' code stores n d as one
    3-vector, whose normalisation always points that way).

Rotations
    Right-hand rule about the stored unit axis direction; column vectors only: X' = R X + t.

Time
    A frame index plus the container timestamp in seconds; never an assumed frame rate.

Other frames, reached only through the converters below
    * official "S-frame" of the authors' network and ScanNet JSON: x right, y forward (depth),
      z up. Used only at official-format boundaries (checkpoints, dataset JSON).
    * glTF / web frame: x right, y up, z backwards (camera looks along -Z): the camera frame with
      y and z negated.
    * level camera frame: the camera frame turned about the camera centre so that y points down the
      room's vertical (``Articulation.up_direction``, from ``arti3d.upright``), x right and z forward along
      the horizontal; the camera frame itself for a camera held level, and wherever the up direction is
      unknown. It is what "vertical" and "horizontal" mean in the summaries, and the URDF world is made
      from it.
    * annotated normals of the authors' ``cached_set`` test split: (g0, g1, g2) is the camera-frame normal
      (g0, -g1, g2), not renormalised (that is how the authors' evaluator reads them). Our own
      ``cached_set`` files (annotations with ``plane_offset_m``) store camera-frame unit normals.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "camera_to_gltf",
    "camera_to_level",
    "camera_to_official",
    "gltf_to_camera",
    "official_annotation_normal_to_camera",
    "official_to_camera",
]


def _as_vectors(vectors: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(vectors, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (*, 3). Got {arr.shape}")
    return arr


def official_to_camera(vectors: ArrayLike) -> NDArray[np.float64]:
    """Official S-frame (x right, y forward, z up) to camera frame (x right, y down, z forward).

    Axis by axis: x_cam = x_S, y_cam = -z_S, z_cam = y_S, i.e. (a, b, c) -> (a, -c, b).
    Works for points, directions and plane vectors n*d alike (it is a rotation).

    >>> official_to_camera([1.0, 2.0, 3.0]).tolist()
    [1.0, -3.0, 2.0]
    """
    arr = _as_vectors(vectors, "vectors")
    return np.stack([arr[..., 0], -arr[..., 2], arr[..., 1]], axis=-1)


def camera_to_official(vectors: ArrayLike) -> NDArray[np.float64]:
    """Camera frame to the official S-frame: (X, Y, Z) -> (X, Z, -Y). Inverse of ``official_to_camera``.

    >>> camera_to_official([0.0, 0.0, 1.0]).tolist()
    [0.0, 1.0, -0.0]
    """
    arr = _as_vectors(vectors, "vectors")
    return np.stack([arr[..., 0], arr[..., 2], -arr[..., 1]], axis=-1)


def camera_to_gltf(vectors: ArrayLike) -> NDArray[np.float64]:
    """Camera frame to the glTF/web frame (x right, y up, z backwards): (x, y, z) -> (x, -y, -z).

    This is also the official code's "W-frame" (``--webvis``). It is its own inverse.
    """
    arr = _as_vectors(vectors, "vectors")
    return np.stack([arr[..., 0], -arr[..., 1], -arr[..., 2]], axis=-1)


def gltf_to_camera(vectors: ArrayLike) -> NDArray[np.float64]:
    """glTF/web frame to the camera frame: (x, y, z) -> (x, -y, -z)."""
    return camera_to_gltf(vectors)


def camera_to_level(vectors: ArrayLike, up: ArrayLike | None) -> NDArray[np.float64]:
    """Camera frame to the level camera frame of the room's up direction ``up`` (unit, camera frame; None: the
    camera frame itself): rows of the rotation x = the horizontal across the view, y = -up, z = the viewing
    direction made horizontal (the camera's x where it looks straight up or down). A rotation, so points,
    directions and normals alike.

    >>> camera_to_level([0.0, 0.0, 1.0], [0.0, -0.6, -0.8]).round(6).tolist()
    [0.0, 0.8, 0.6]
    """
    arr = _as_vectors(vectors, "vectors")
    if up is None:
        return arr.copy()
    down = -np.asarray(up, dtype=np.float64).reshape(3)
    down /= float(np.linalg.norm(down))
    forward = np.array([0.0, 0.0, 1.0]) - down[2] * down
    if float(np.linalg.norm(forward)) < 1e-6:  # looking along the vertical: the camera's x fixes the azimuth
        right = np.array([1.0, 0.0, 0.0]) - down[0] * down
        right /= float(np.linalg.norm(right))
        forward = np.cross(right, down)
    forward /= float(np.linalg.norm(forward))
    right = np.cross(down, forward)
    return np.asarray(arr @ np.stack([right, down, forward]).T, dtype=np.float64)


def official_annotation_normal_to_camera(normals: ArrayLike) -> NDArray[np.float64]:
    """Annotated normal of the authors' ``cached_set`` test split to the camera frame: (g0, g1, g2) ->
    (g0, -g1, g2), length kept (their evaluator negates component 1 and does not renormalise).

    >>> official_annotation_normal_to_camera([0.0, 0.5, 1.0]).tolist()
    [0.0, -0.5, 1.0]
    """
    arr = _as_vectors(normals, "normals")
    return np.stack([arr[..., 0], -arr[..., 1], arr[..., 2]], axis=-1)
