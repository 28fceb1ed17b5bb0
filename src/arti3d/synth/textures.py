"""Textures for the synthetic scenes: procedural materials and real photos. Units: texels, metres per tile.

Procedural generators (wood grain, paint, laminate, brushed metal, tiles, plastic, fabric, glass, planks)
make periodic RGB uint8 images (Fourier-filtered noise wraps around exactly, so a texture can tile a
wall without seams). Real photos come from scikit-image's and scikit-learn's bundled sample images (read
from the installed packages, never downloaded) and from an optional user folder. Every generator takes
the clip's ``numpy.random.Generator``, so textures are reproducible from the clip seed.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from arti3d.errors import InputError
from arti3d.io.native_stderr import native_logs_quiet

__all__ = ["MATERIALS", "Texture", "TextureBank", "builtin_photo_names", "load_photo", "make_material",
           "user_photo_paths"]

_LOG = logging.getLogger(__name__)
_SIZE = 256
_IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".webp")

#: Built-in photos: (package, file name). Materials are used on walls/floors, the others on posters,
#: screens and picture frames.
_PHOTOS_PICTURE = (("skimage", "astronaut.png"), ("skimage", "chelsea.png"), ("skimage", "coffee.png"),
                   ("skimage", "rocket.jpg"), ("skimage", "motorcycle_left.png"), ("skimage", "camera.png"),
                   ("skimage", "page.png"), ("skimage", "hubble_deep_field.jpg"), ("sklearn", "china.jpg"),
                   ("sklearn", "flower.jpg"))
_PHOTOS_MATERIAL = (("skimage", "brick.png"), ("skimage", "gravel.png"), ("skimage", "grass.png"))


@dataclass(frozen=True, slots=True)
class Texture:
    """An RGB image mapped onto a planar polygon.

    Attributes:
        image: (S, T, 3) RGB uint8.
        tile_m: physical width in metres of one copy of the image along the polygon's u axis.
        wrap: True to repeat the image (periodic textures); False to mirror it at the borders.
        name: what it is (kept in the clip's parameters).
    """

    image: NDArray[np.uint8]
    tile_m: float
    wrap: bool
    name: str


def _periodic_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float,
                    aniso: tuple[float, float] = (1.0, 1.0)) -> NDArray[np.float32]:
    """Zero-mean unit-variance periodic noise with features of about ``scale_px`` texels."""
    h, w = shape
    white = rng.standard_normal((h, w))
    fy = np.fft.fftfreq(h)[:, None] * aniso[1]
    fx = np.fft.fftfreq(w)[None, :] * aniso[0]
    filt = np.exp(-((fx ** 2 + fy ** 2) * (scale_px ** 2)) * 2.0)
    out = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    out -= out.mean()
    out /= out.std() + 1e-9
    return out.astype(np.float32)


def _colorize(base_rgb: NDArray[np.float64], field: NDArray[np.float32], amp: float) -> NDArray[np.uint8]:
    img = base_rgb[None, None, :] * (1.0 + amp * field[..., None])
    return np.clip(img, 0, 255).astype(np.uint8)


def _random_color(rng: np.random.Generator, sat: tuple[float, float], val: tuple[float, float],
                  hue: tuple[float, float] = (0.0, 180.0)) -> NDArray[np.float64]:
    hsv = np.array([[[rng.uniform(*hue), rng.uniform(*sat) * 255, rng.uniform(*val) * 255]]], dtype=np.float32)
    return cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2RGB)[0, 0].astype(np.float64)


def _wood(rng: np.random.Generator) -> NDArray[np.uint8]:
    s = _SIZE
    warp = _periodic_noise(rng, (s, s), 30.0, aniso=(0.25, 1.0))
    fine = _periodic_noise(rng, (s, s), 1.2, aniso=(0.08, 1.0))
    y = np.arange(s, dtype=np.float32)[:, None] * np.ones((1, s), np.float32)
    rings = np.sin(2 * math.pi * (y / s * rng.integers(10, 24) + 0.12 * warp)) ** 3
    field = 0.45 * rings + 0.35 * fine + 0.15 * _periodic_noise(rng, (s, s), 40.0)
    base = _random_color(rng, (0.35, 0.7), (0.35, 0.8), hue=(8.0, 22.0))
    img = _colorize(base, field.astype(np.float32), 0.18)
    return np.ascontiguousarray(np.swapaxes(img, 0, 1)) if rng.random() < 0.5 else img


def _paint(rng: np.random.Generator) -> NDArray[np.uint8]:
    field = _periodic_noise(rng, (_SIZE, _SIZE), 6.0) * 0.5 + _periodic_noise(rng, (_SIZE, _SIZE), 40.0)
    # Mostly whites, greys and soft tints, as in real kitchens; sometimes a stronger colour.
    pastel = rng.random() < 0.75
    base = _random_color(rng, (0.0, 0.15) if pastel else (0.15, 0.5), (0.65, 0.97) if pastel else (0.3, 0.85))
    return _colorize(base, field, 0.03)


def _laminate(rng: np.random.Generator) -> NDArray[np.uint8]:
    field = _periodic_noise(rng, (_SIZE, _SIZE), 0.8) * 0.6 + _periodic_noise(rng, (_SIZE, _SIZE), 20.0) * 0.4
    base = _random_color(rng, (0.0, 0.2) if rng.random() < 0.8 else (0.2, 0.5), (0.2, 0.98))
    return _colorize(base, field, 0.05)


def _metal(rng: np.random.Generator) -> NDArray[np.uint8]:
    streaks = _periodic_noise(rng, (_SIZE, _SIZE), 3.0, aniso=(0.02, 1.0))
    broad = _periodic_noise(rng, (_SIZE, _SIZE), 60.0)
    grey = rng.uniform(120, 215)
    tint = np.array([grey, grey, grey * rng.uniform(0.98, 1.06)])
    return _colorize(tint, 0.5 * streaks + broad, 0.07)


def _tiles(rng: np.random.Generator) -> NDArray[np.uint8]:
    s = _SIZE
    n = int(rng.integers(2, 6))
    step = s // n
    base = _random_color(rng, (0.0, 0.25), (0.5, 0.95))
    grout = _random_color(rng, (0.0, 0.1), (0.35, 0.8))
    img = np.empty((s, s, 3), np.float64)
    for i in range(n):
        for j in range(n):
            img[i * step:(i + 1) * step, j * step:(j + 1) * step] = base * rng.uniform(0.92, 1.06)
    img *= 1.0 + 0.04 * _periodic_noise(rng, (s, s), 2.0)[..., None]
    g = max(2, step // 24)
    lines = (np.arange(s) % step) < g
    img[lines, :] = grout
    img[:, lines] = grout
    return np.clip(img, 0, 255).astype(np.uint8)


def _planks(rng: np.random.Generator) -> NDArray[np.uint8]:
    img = _wood(rng).astype(np.float64)
    if img.shape[0] != _SIZE:
        img = img[:_SIZE, :_SIZE]
    n = int(rng.integers(3, 7))
    step = _SIZE // n
    for i in range(n):
        img[i * step:(i + 1) * step] *= rng.uniform(0.82, 1.12)
        img[i * step:i * step + 2] *= 0.55
    return np.clip(img, 0, 255).astype(np.uint8)


def _plastic(rng: np.random.Generator) -> NDArray[np.uint8]:
    base = _random_color(rng, (0.0, 0.08), (0.78, 0.98))
    return _colorize(base, _periodic_noise(rng, (_SIZE, _SIZE), 30.0), 0.02)


def _fabric(rng: np.random.Generator) -> NDArray[np.uint8]:
    weave = np.sin(np.arange(_SIZE) * math.pi / rng.uniform(1.5, 3.0))
    field = 0.3 * (weave[:, None] + weave[None, :]) + 0.7 * _periodic_noise(rng, (_SIZE, _SIZE), 12.0)
    base = _random_color(rng, (0.1, 0.85), (0.15, 0.85))
    return _colorize(base, field.astype(np.float32), 0.12)


def _glass(rng: np.random.Generator) -> NDArray[np.uint8]:
    s = _SIZE
    y, x = np.mgrid[0:s, 0:s].astype(np.float32) / s
    sheen = np.clip(1.0 - np.abs((x + y) - rng.uniform(0.6, 1.4)) * 4.0, 0, 1)
    base = rng.uniform(15, 50)
    img = base + 60.0 * sheen + 4.0 * _periodic_noise(rng, (s, s), 8.0)
    return np.clip(np.repeat(img[..., None], 3, axis=2), 0, 255).astype(np.uint8)


def _skin(rng: np.random.Generator) -> NDArray[np.uint8]:
    tone = rng.uniform(0.0, 1.0)
    base = np.array([225 - 130 * tone, 180 - 115 * tone, 150 - 100 * tone])
    return _colorize(base, _periodic_noise(rng, (64, 64), 8.0), 0.04)


#: name -> (generator, tile size range in metres, wraps).
MATERIALS = {
    "wood": (_wood, (0.4, 1.2)), "paint": (_paint, (0.5, 2.0)), "laminate": (_laminate, (0.3, 1.0)),
    "metal": (_metal, (0.3, 0.9)), "tiles": (_tiles, (0.4, 1.2)), "planks": (_planks, (0.8, 2.0)),
    "plastic": (_plastic, (0.4, 1.0)), "fabric": (_fabric, (0.15, 0.4)), "glass": (_glass, (0.3, 0.8)),
    "skin": (_skin, (0.2, 0.4)),
}


def make_material(rng: np.random.Generator, name: str) -> Texture:
    """A procedural texture of material ``name`` (a key of :data:`MATERIALS`)."""
    gen, (lo, hi) = MATERIALS[name]
    return Texture(image=gen(rng), tile_m=float(rng.uniform(lo, hi)), wrap=name != "glass", name=name)


def builtin_photo_names(kind: str) -> tuple[str, ...]:
    """Names ``package:file`` of the bundled photos of ``kind`` ("picture" or "material")."""
    table = _PHOTOS_PICTURE if kind == "picture" else _PHOTOS_MATERIAL
    return tuple(f"{pkg}:{name}" for pkg, name in table)


@functools.cache
def _package_image_dir(package: str) -> Path | None:
    """Folder of a package's bundled sample images, found without importing the package (imports are slow)."""
    import importlib.util

    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        _LOG.warning("%s is not installed: its sample photos are not used as textures", package)
        return None
    root = Path(next(iter(spec.submodule_search_locations)))
    return root / "data" if package == "skimage" else root / "datasets" / "images"


@functools.cache
def _read_photo(path: str) -> NDArray[np.uint8] | None:
    with native_logs_quiet():  # libpng warns on stderr about some sample photos' colour profiles
        img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        return None
    scale = 512.0 / max(img.shape[:2])
    if scale < 1.0:
        img = cv2.resize(img, (round(img.shape[1] * scale), round(img.shape[0] * scale)), interpolation=cv2.INTER_AREA)
    img = cast("NDArray[np.uint8]", cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    img.setflags(write=False)
    return img


def load_photo(name: str) -> NDArray[np.uint8] | None:
    """RGB uint8 photo for a ``package:file`` name or a file path; None if it cannot be read."""
    if ":" in name and not Path(name).exists():
        package, file_name = name.split(":", 1)
        folder = _package_image_dir(package)
        return None if folder is None else _read_photo(str(folder / file_name))
    return _read_photo(name)


def user_photo_paths(folder: str | None) -> tuple[str, ...]:
    """Image files directly inside ``folder`` (sorted), or () when ``folder`` is None."""
    if folder is None:
        return ()
    root = Path(folder)
    if not root.is_dir():
        raise InputError(f"--textures {folder}: not a folder")
    paths = tuple(str(p) for p in sorted(root.iterdir()) if p.suffix.lower() in _IMAGE_SUFFIXES)
    if not paths:
        raise InputError(f"--textures {folder}: no .jpg/.png images in it")
    return paths


class TextureBank:
    """The textures of one clip, referenced by index; procedural ones are made only when first needed.

    Each procedural texture draws from its own generator (seeded from the bank's generator when it is
    requested), so a scene draw that is rejected before rendering costs no texture synthesis.
    """

    def __init__(self, rng: np.random.Generator, user_paths: tuple[str, ...] = ()) -> None:
        self.rng = rng
        self.user_paths = user_paths
        self._items: list[Texture | tuple[str, int]] = []

    def add(self, texture: Texture) -> int:
        """Append ``texture``; returns its index."""
        self._items.append(texture)
        return len(self._items) - 1

    def material(self, name: str) -> int:
        """A new procedural texture of material ``name`` (synthesised lazily)."""
        if name not in MATERIALS:
            raise ValueError(f"unknown material {name!r}; expected one of {sorted(MATERIALS)}")
        self._items.append((name, int(self.rng.integers(2**31))))
        return len(self._items) - 1

    def texture(self, index: int) -> Texture:
        """Texture ``index``, synthesised now if needed."""
        item = self._items[index]
        if isinstance(item, tuple):
            name, seed = item
            item = make_material(np.random.default_rng(seed), name)
            self._items[index] = item
        return item

    @property
    def textures(self) -> list[Texture]:
        """All textures (synthesises the pending ones)."""
        return [self.texture(i) for i in range(len(self._items))]

    def photo_image(self, kind: str) -> tuple[str, NDArray[np.uint8]]:
        """(name, RGB image) of a random photo of ``kind`` ("picture" or "material"), user photos included."""
        names = list(builtin_photo_names(kind)) + list(self.user_paths)
        for _ in range(8):
            name = names[int(self.rng.integers(len(names)))]
            img = load_photo(name)
            if img is not None:
                if img.ndim == 2:
                    img = np.repeat(img[..., None], 3, axis=2)
                return name, img
        # No photo readable (packages missing): fall back to a procedural one.
        return "paint", make_material(self.rng, "paint").image

    def photo(self, kind: str, tile_m: float) -> int:
        """A photo texture ``tile_m`` metres wide (mirrored at its borders)."""
        name, img = self.photo_image(kind)
        return self.add(Texture(image=img, tile_m=tile_m, wrap=False, name=name))

    def photo_named(self, name: str, tile_m: float) -> int:
        """The photo ``name`` (``package:file`` or a path) ``tile_m`` metres wide; a procedural wall if unreadable."""
        img = load_photo(name)
        if img is None:
            return self.material("paint")
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        return self.add(Texture(image=img, tile_m=tile_m, wrap=False, name=name))

    def names(self) -> list[dict[str, object]]:
        """What each texture is (for the clip's parameters)."""
        return [{"name": t.name, "tile_m": t.tile_m} for t in self.textures]
