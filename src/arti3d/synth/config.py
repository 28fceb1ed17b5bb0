"""Settings of the synthetic articulation video generator. Units: pixels, frames, seconds, metres.

:class:`SynthConfig` holds only what a user chooses (size, length, frame rate, how much of each kind of
clip, where to find extra textures, what to write). Everything random is drawn per clip from the clip's
seed and stored in that clip's ``gt.json`` (``config.plan``), so a clip is regenerated from
``(SynthConfig, clip seed)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

from arti3d.datasets.cached_set import keyframe_offsets

__all__ = ["CATEGORIES", "FRAME_BYTES_PER_PX", "GENERATOR_VERSION", "MAX_FPS", "MAX_MEMORY_BYTES", "MAX_SIDE_PX",
           "RENDER_BYTES_PER_PX", "SynthConfig"]

#: Bumped whenever the same (config, seed) would give different bytes.
GENERATOR_VERSION = "synth-1"

#: Largest frame side (px). libx264 refuses wider frames than 16384 px and more than ~8192 x 8192 in all;
#: 4096 keeps a 4K clip's memory near 1 GiB (see :data:`RENDER_BYTES_PER_PX`).
MAX_SIDE_PX = 4096
#: Highest frame rate (frames per second).
MAX_FPS = 1000.0
#: Bytes a pixel the generator keeps for each rendered frame: RGB 3, depth 4, three masks 3.
FRAME_BYTES_PER_PX = 10
#: Bytes a pixel of the renderer's working buffers for the frame being drawn (measured: ~100 at 1280 x 960).
RENDER_BYTES_PER_PX = 120
#: Largest memory estimate of one clip accepted (bytes); each worker process renders one clip at a time.
MAX_MEMORY_BYTES = 8 * 2**30

#: The paper's ten categories (section 4 of the paper), plus the sliding door (a translation).
CATEGORIES: tuple[str, ...] = (
    "door", "laptop", "oven", "refrigerator", "washing_machine", "dishwasher", "microwave", "drawer",
    "cabinet", "box", "sliding_door",
)


@dataclass(frozen=True, slots=True, kw_only=True)
class SynthConfig:
    """What to generate.

    Attributes:
        width: frame width in pixels.
        height: frame height in pixels.
        num_frames: frames per clip (the official clips have 90 = 3 s at 30 fps).
        fps: frame rate of the written video, frames per second.
        negative_fraction: fraction of clips without any articulation (a person passes or touches).
        categories: categories to draw from (uniformly), a subset of :data:`CATEGORIES`.
        textures_dir: optional folder of extra texture photos (jpg/png), used besides the built-in ones.
        keyframe_step: key frames are ``keyframe_step // 2, + keyframe_step, ...`` (5, 15, ..., 85 for 90).
        depth_frames: which frames' depth maps ``extra.npz`` holds ("keyframes" keeps datasets small).
        render_frames: render every frame, or only the key frames (5x faster detector training data;
            no video is written then, and gt.json lists only the key frames).
        write_video: write ``clip.mp4`` (H.264).
        write_frames: write ``frames/%06d.jpg`` (key frames are always written).
        shake: scale of the hand-held camera motion (0 = tripod, 1 = typical phone).
        max_attempts: how many scene draws a clip may try before giving up (each is checked for visibility).
    """

    width: int = 640
    height: int = 480
    num_frames: int = 90
    fps: float = 30.0
    negative_fraction: float = 0.2
    categories: tuple[str, ...] = CATEGORIES
    textures_dir: str | None = None
    keyframe_step: int = 10
    depth_frames: Literal["keyframes", "all"] = "keyframes"
    render_frames: Literal["all", "keyframes"] = "all"
    write_video: bool = True
    write_frames: bool = True
    shake: float = 1.0
    max_attempts: int = 40

    def __post_init__(self) -> None:
        if not (isinstance(self.width, int) and isinstance(self.height, int)) or self.width < 32 or self.height < 32:
            raise ValueError(f"SynthConfig width/height must be integers >= 32 px. Got {self.width}x{self.height}")
        if self.width % 2 or self.height % 2:
            raise ValueError(f"SynthConfig width/height must be even (H.264). Got {self.width}x{self.height}")
        if not isinstance(self.num_frames, int) or self.num_frames < 2:
            raise ValueError(f"SynthConfig.num_frames must be an integer >= 2. Got {self.num_frames!r}")
        if max(self.width, self.height) > MAX_SIDE_PX:
            raise ValueError(f"SynthConfig width/height must be at most {MAX_SIDE_PX} px (H.264 level limits; the "
                             f"renderer needs about {RENDER_BYTES_PER_PX} bytes a pixel). Got "
                             f"{self.width}x{self.height}")
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and 0 < self.fps <= MAX_FPS):
            raise ValueError(f"SynthConfig.fps must be a finite frame rate in (0, {MAX_FPS}] frames per second. "
                             f"Got {self.fps}")
        if not 0.0 <= self.negative_fraction <= 1.0:
            raise ValueError(f"SynthConfig.negative_fraction must be in [0, 1]. Got {self.negative_fraction}")
        unknown = [c for c in self.categories if c not in CATEGORIES]
        if unknown or not self.categories:
            raise ValueError(f"SynthConfig.categories must be a non-empty subset of {CATEGORIES}. Got {unknown}")
        if not isinstance(self.keyframe_step, int) or self.keyframe_step < 1:
            raise ValueError(f"SynthConfig.keyframe_step must be a positive integer. Got {self.keyframe_step!r}")
        if self.depth_frames not in ("keyframes", "all"):
            raise ValueError(f"SynthConfig.depth_frames must be 'keyframes' or 'all'. Got {self.depth_frames!r}")
        if self.render_frames not in ("all", "keyframes"):
            raise ValueError(f"SynthConfig.render_frames must be 'all' or 'keyframes'. Got {self.render_frames!r}")
        if not 0.0 <= self.shake <= 5.0:
            raise ValueError(f"SynthConfig.shake must be in [0, 5]. Got {self.shake}")
        if self.max_attempts < 1:
            raise ValueError(f"SynthConfig.max_attempts must be >= 1. Got {self.max_attempts}")
        need = self.memory_estimate_bytes
        if need > MAX_MEMORY_BYTES:
            raise ValueError(f"SynthConfig: a clip of {self.num_frames} frames at {self.width}x{self.height} needs "
                             f"about {need / 2**30:.1f} GiB of memory (every rendered frame's RGB, depth and masks "
                             f"are kept, {FRAME_BYTES_PER_PX} bytes a pixel, plus {RENDER_BYTES_PER_PX} a pixel "
                             f"while rendering); at most {MAX_MEMORY_BYTES / 2**30:.0f} GiB: use fewer frames or "
                             "a smaller size")

    @property
    def memory_estimate_bytes(self) -> int:
        """Rough peak memory of one clip (bytes): the kept frames plus one frame being rendered."""
        step = max(1, self.keyframe_step)
        keyframes = len(range(step // 2, self.num_frames, step))  # no tuple: num_frames may be absurd
        rendered = keyframes if self.render_frames == "keyframes" else self.num_frames
        return (FRAME_BYTES_PER_PX * rendered + RENDER_BYTES_PER_PX) * self.width * self.height

    @property
    def keyframes(self) -> tuple[int, ...]:
        """Key-frame indices: 5, 15, ..., 85 for 90 frames (:func:`arti3d.datasets.cached_set.keyframe_offsets`)."""
        return keyframe_offsets(self.num_frames, self.keyframe_step)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        out = asdict(self)
        out["categories"] = list(self.categories)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SynthConfig:
        """Inverse of :meth:`to_dict`."""
        values = dict(data)
        if "categories" in values:
            values["categories"] = tuple(values["categories"])
        return cls(**values)
