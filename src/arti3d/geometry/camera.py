"""Pinhole camera intrinsics. Frame: OpenCV camera frame, metres; pixels per ``arti3d.conventions``.

One camera model for the whole project: a distortion-free pinhole with focal lengths ``fx, fy``
and principal point ``cx, cy`` in pixels, where integer pixel coordinates are pixel centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SCANNET_FOCAL_PX", "SCANNET_WIDTH_PX", "Camera"]

#: Focal length of the official ScanNet camera at 640x480 (spec section 0.4 / 3.2).
SCANNET_FOCAL_PX = 571.623718
SCANNET_WIDTH_PX = 640


@dataclass(frozen=True, slots=True, kw_only=True)
class Camera:
    """Pinhole intrinsics of one image size.

    Attributes:
        fx: horizontal focal length in pixels.
        fy: vertical focal length in pixels.
        cx: principal point column in pixels (pixel-centre convention).
        cy: principal point row in pixels.
        width: image width in pixels.
        height: image height in pixels.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Camera.{name} must be a positive finite focal length in px. Got {value}")
        for name in ("cx", "cy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Camera.{name} must be finite. Got {getattr(self, name)}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value <= 0:
                raise ValueError(f"Camera.{name} must be a positive integer number of pixels. Got {value!r}")

    # ----------------------------------------------------------------- constructors
    @classmethod
    def default(cls, width: int, height: int) -> Camera:
        """The project's default camera for a ``width`` x ``height`` image.

        The official ScanNet camera (f = 571.623718 px at 640x480) scaled so that the horizontal field
        of view (about 58.4 degrees) is kept, with square pixels (the aspect ratio is not squashed) and the
        principal point at the image centre ((W - 1) / 2, (H - 1) / 2).

        >>> Camera.default(640, 480).fx
        571.623718
        """
        f = SCANNET_FOCAL_PX * width / SCANNET_WIDTH_PX
        return cls(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=int(width), height=int(height))

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> Camera:
        """Square-pixel camera with horizontal field of view ``hfov_deg`` (degrees) and a centred principal point."""
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"hfov_deg must be in (0, 180) degrees. Got {hfov_deg}")
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=int(width), height=int(height))

    @classmethod
    def from_matrix(cls, K: ArrayLike, width: int, height: int) -> Camera:
        """Camera from a 3x3 intrinsic matrix (no skew)."""
        k = np.asarray(K, dtype=np.float64)
        if k.shape != (3, 3):
            raise ValueError(f"K must have shape (3, 3). Got {k.shape}")
        return cls(fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]), cy=float(k[1, 2]),
                   width=int(width), height=int(height))

    # ----------------------------------------------------------------- derived values
    @property
    def K(self) -> NDArray[np.float64]:  # noqa: N802 - the standard name of the matrix
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view in degrees."""
        return math.degrees(2.0 * math.atan((self.width / 2.0) / self.fx))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (self.width, self.height)

    def scaled(self, width: int, height: int) -> Camera:
        """The same camera for the image resized to ``width`` x ``height`` (each axis scaled on its own).

        Pixel centres map as u' = (u + 0.5) * sx - 0.5, so the image border maps onto the new border.
        """
        sx = width / self.width
        sy = height / self.height
        return Camera(fx=self.fx * sx, fy=self.fy * sy, cx=(self.cx + 0.5) * sx - 0.5,
                      cy=(self.cy + 0.5) * sy - 0.5, width=int(width), height=int(height))

    def focal_ratio_to_default(self) -> float:
        """sqrt(fx * fy) over :meth:`default`'s focal length for this image size.

        A network that reads metric depth from appearance learns the depth of its training camera (for the
        shipped models :meth:`default`, the centre of the synthetic data's focal lengths; the official
        ScanNet camera for the official weights): a part of a given size in pixels lies at depth ~ f S / s, so
        under a camera with a longer focal length it lies farther by this ratio (the "canonical camera" of
        metric depth networks). 1 for the default camera.

        >>> Camera.default(640, 480).focal_ratio_to_default()
        1.0
        """
        return math.sqrt(self.fx * self.fy) / Camera.default(self.width, self.height).fx

    # ----------------------------------------------------------------- projection
    def rays(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Rays K^-1 [u, v, 1]^T (z = 1) through pixels ``uv`` of shape (*, 2); returns (*, 3)."""
        pix = np.asarray(uv, dtype=np.float64)
        if pix.ndim == 0 or pix.shape[-1] != 2:
            raise ValueError(f"uv must have shape (*, 2). Got {pix.shape}")
        x = (pix[..., 0] - self.cx) / self.fx
        y = (pix[..., 1] - self.cy) / self.fy
        return np.stack([x, y, np.ones_like(x)], axis=-1)

    def project(self, points: ArrayLike) -> NDArray[np.float64]:
        """Project camera-frame points (*, 3) in metres to pixels (*, 2).

        Points with z <= 0 (at or behind the camera) give non-finite pixels.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim == 0 or pts.shape[-1] != 3:
            raise ValueError(f"points must have shape (*, 3). Got {pts.shape}")
        z = pts[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_z = np.where(z > 0, 1.0 / np.where(z > 0, z, 1.0), np.nan)
        u = self.fx * pts[..., 0] * inv_z + self.cx
        v = self.fy * pts[..., 1] * inv_z + self.cy
        return np.stack([u, v], axis=-1)

    def unproject(self, uv: ArrayLike, depth_m: ArrayLike) -> NDArray[np.float64]:
        """Back-project pixels (*, 2) with z-depth ``depth_m`` (*,) to camera-frame points (*, 3)."""
        return self.rays(uv) * np.asarray(depth_m, dtype=np.float64)[..., None]

    def pixel_grid(self) -> NDArray[np.float64]:
        """(H, W, 2) array of the (u, v) pixel-centre coordinates of every pixel."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        return np.stack([u, v], axis=-1)

    # ----------------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready dict (pixels)."""
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, data: dict[str, float | int]) -> Camera:
        """Inverse of :meth:`to_dict`."""
        return cls(fx=float(data["fx"]), fy=float(data["fy"]), cx=float(data["cx"]), cy=float(data["cy"]),
                   width=int(data["width"]), height=int(data["height"]))
