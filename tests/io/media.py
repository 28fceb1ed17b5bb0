"""Test media written on the fly: small videos with known content and timestamps, images, broken files."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from numpy.typing import NDArray


def numbered_frame(i: int, width: int, height: int) -> NDArray[np.uint8]:
    """A frame whose grey level encodes ``i`` (steps of 20, robust to lossy codecs) and a white bar at the left."""
    rgb = np.full((height, width, 3), (20 * i) % 240 + 8, np.uint8)
    rgb[:, : max(1, width // 8)] = 255
    return rgb


def frame_number(rgb: NDArray[np.uint8]) -> int:
    """Inverse of :func:`numbered_frame` (modulo 12) read from the right half of the frame."""
    level = float(np.median(rgb[:, rgb.shape[1] // 2 :]))
    return round((level - 8) / 20) % 12


def write_video(path: Path, frames: Sequence[NDArray[np.uint8]], *, fps: int = 30, codec: str = "mpeg4",
                pix_fmt: str = "yuv420p", times_s: Sequence[float] | None = None,
                options: dict[str, str] | None = None, container_options: dict[str, str] | None = None) -> Path:
    """Encode RGB ``frames`` with PyAV; ``times_s`` gives explicit presentation times (variable frame rate)."""
    container = av.open(str(path), mode="w", options=container_options or {})
    stream = container.add_stream(codec, rate=fps, options=options or {})
    stream.width = frames[0].shape[1]
    stream.height = frames[0].shape[0]
    stream.pix_fmt = pix_fmt
    if times_s is not None:
        stream.codec_context.time_base = Fraction(1, 1000)
    for i, rgb in enumerate(frames):
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        if times_s is not None:
            frame.pts = round(times_s[i] * 1000)
            frame.time_base = Fraction(1, 1000)
        for packet in stream.encode(frame):
            container.mux(packet)
    for packet in stream.encode():
        container.mux(packet)
    container.close()
    return path


def rotate_mp4_display(path: Path, out: Path) -> Path:
    """Copy an mp4 and set its track matrix to 'rotate 90 degrees clockwise for display' (a phone video)."""
    data = path.read_bytes()
    identity = struct.pack(">9i", 0x10000, 0, 0, 0, 0x10000, 0, 0, 0, 0x40000000)
    rotated = struct.pack(">9i", 0, 0x10000, 0, -0x10000, 0, 0, 0, 0, 0x40000000)
    at = data.find(identity, data.find(b"tkhd"))
    assert at > 0, "no track header matrix found"
    out.write_bytes(data[:at] + rotated + data[at + 36 :])
    return out
