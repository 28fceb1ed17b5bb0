"""Video input: every source (video file, image folder, one image) as a stream of ``Frame(index, time_s, rgb)``.

Frames are RGB uint8 ``(H, W, 3)`` in the pixel grid of ``arti3d.conventions`` (integer (u, v) = pixel centre),
shown the way a player shows them: the container's rotation (display matrix) is applied, so phone videos stay
portrait. ``index`` counts decoded frames from 0 in presentation order; ``time_s`` is the container's own
presentation timestamp in seconds, relative to the stream's start (never an assumed frame rate). Image sources
have no clock: their timestamps are ``index / image_fps`` and their ``info.fps`` is that ``image_fps`` (default 30
frames per second, the paper's clip rate), so the two always agree.

A folder of images is the frames of one video: every image must have the same displayed size (EXIF orientation
applied), checked from the headers when the folder is opened, so results are always in each image's own pixels.
Images of different sizes are analysed one by one instead (``arti3d run a.jpg b.jpg -o OUT``: a batch).

Sources: any video file PyAV decodes (mp4, avi, mov, mkv, webm, gif...), a folder of images (sorted naturally:
``2.png`` before ``10.png``), or one image. ``max_side_px`` downscales (area filter, aspect kept) during the
pixel-format conversion, so an 8000x8000 video never needs a full-size RGB buffer.
Every bad input raises :class:`arti3d.errors.InputError` with one line naming the file and the problem.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

import av
import numpy as np
from numpy.typing import NDArray

from arti3d.errors import InputError
from arti3d.io.images import IMAGE_SUFFIXES, fit_size, image_header, list_images, read_image

__all__ = ["DEFAULT_IMAGE_FPS", "VIDEO_SUFFIXES", "Frame", "SourceInfo", "VideoReader", "open_video"]

_log = logging.getLogger(__name__)

#: Frame rate used for the timestamps of image folders and single images (they carry no clock).
DEFAULT_IMAGE_FPS = 30.0

#: File suffixes (lower case) taken for videos when a folder of videos is listed (any file PyAV reads can be
#: given by name).
VIDEO_SUFFIXES: frozenset[str] = frozenset({".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".gif", ".mpg", ".mpeg",
                                            ".wmv", ".flv", ".3gp", ".ts", ".mts", ".ogv"})


@dataclass(frozen=True, slots=True)
class Frame:
    """One decoded frame.

    Attributes:
        index: position of the frame in the source, counted from 0 in presentation order.
        time_s: presentation time in seconds from the stream's start (container timestamps).
        rgb: ``(H, W, 3)`` uint8 RGB pixels, after rotation and optional downscaling.
    """

    index: int
    time_s: float
    rgb: NDArray[np.uint8]


@dataclass(frozen=True, slots=True, kw_only=True)
class SourceInfo:
    """What a source holds, read from its header (and its first frame).

    Attributes:
        source: the path as given.
        kind: ``"video"`` (a container PyAV reads), ``"images"`` (a folder) or ``"image"`` (one still).
        width: width in pixels of the frames the reader yields (after rotation and ``max_side_px``).
        height: height in pixels of the frames the reader yields.
        native_width: displayed width before downscaling (rotation applied).
        native_height: displayed height before downscaling.
        fps: the container's average frame rate in frames per second (0.0 when a video does not say); for
            images the clock of their timestamps (``image_fps``, default 30).
        frame_count: number of frames in the whole source; for videos an estimate from the header.
        frame_count_exact: True when ``frame_count`` is the container's own frame count (mp4, avi), False
            when it was estimated from duration x fps (mkv, webm, gif).
        duration_s: duration of the whole source in seconds (estimate for videos; 0 when unknown).
        rotation_deg: counter-clockwise display rotation applied to the decoded pictures (0, 90, 180, 270).
        codec: the video codec name, or the image format of the first image.
        pixel_format: the decoder's pixel format name (or Pillow mode) of the first frame.
    """

    source: str
    kind: Literal["video", "images", "image"]
    width: int
    height: int
    native_width: int
    native_height: int
    fps: float
    frame_count: int
    frame_count_exact: bool
    duration_s: float
    rotation_deg: int
    codec: str
    pixel_format: str


def _rotation_deg(frame: av.VideoFrame) -> int:
    """Counter-clockwise display rotation of a decoded frame, snapped to a multiple of 90 degrees."""
    try:
        angle = int(frame.rotation)
    except (AttributeError, TypeError, ValueError):
        return 0
    return int(round(angle / 90.0)) % 4 * 90


def _open_container(path: Path) -> av.container.InputContainer:
    try:
        container = av.open(str(path), mode="r")
    except av.error.FFmpegError as exc:
        raise InputError(f"{path}: not a video PyAV can read ({_reason(exc)})") from None
    if not container.streams:
        container.close()
        raise InputError(f"{path}: no readable stream (truncated file, or not a video)")
    if not container.streams.video:
        container.close()
        raise InputError(f"{path}: holds no video stream")
    return container


def _reason(exc: BaseException) -> str:
    text = " ".join(str(getattr(exc, "strerror", None) or exc).split())
    return text or type(exc).__name__


class VideoReader:
    """Iterable over the frames of one source; build it with :func:`open_video`.

    Each iteration decodes the source again from its beginning, so a reader can be iterated several times.
    Frames with ``start <= index < end`` and ``(index - start) % stride == 0`` are yielded.
    """

    def __init__(self, path: Path, info: SourceInfo, *, stride: int, start: int, end: int | None,
                 max_side_px: int | None, image_fps: float, allow_truncated: bool,
                 files: tuple[Path, ...] = ()) -> None:
        self._path = path
        self._info = info
        self._stride = stride
        self._start = start
        self._end = end
        self._max_side_px = max_side_px
        self._image_fps = image_fps
        self._files = files
        self._allow_truncated = allow_truncated

    @property
    def info(self) -> SourceInfo:
        """The source's header information (sizes are those of the yielded frames)."""
        return self._info

    @property
    def path(self) -> Path:
        """The source path."""
        return self._path

    @property
    def selected_count_estimate(self) -> int:
        """How many frames one iteration yields, estimated from ``info.frame_count``."""
        stop = self._info.frame_count if self._end is None else min(self._end, self._info.frame_count)
        return max(0, -(-(stop - self._start) // self._stride))

    def _wanted(self, index: int) -> bool:
        return index >= self._start and (index - self._start) % self._stride == 0

    def __iter__(self) -> Iterator[Frame]:
        if self._info.kind == "video":
            return self._iter_video()
        return self._iter_images()

    def _iter_images(self) -> Iterator[Frame]:
        files = self._files
        stop = len(files) if self._end is None else min(self._end, len(files))
        for index in range(self._start, stop, self._stride):
            rgb = read_image(files[index], max_side_px=self._max_side_px)
            if rgb.shape[:2] != (self._info.height, self._info.width):
                raise InputError(f"{files[index]}: size {rgb.shape[1]}x{rgb.shape[0]} differs from the first "
                                 f"image's {self._info.width}x{self._info.height} in {self._path}")
            yield Frame(index=index, time_s=index / self._image_fps, rgb=rgb)

    def _convert(self, frame: av.VideoFrame) -> NDArray[np.uint8]:
        info = self._info
        quarter = info.rotation_deg // 90
        width, height = (info.height, info.width) if quarter % 2 else (info.width, info.height)
        try:
            rgb = cast("NDArray[np.uint8]", frame.reformat(width=width, height=height, format="rgb24",
                                                           interpolation="AREA").to_ndarray())
        except (av.error.FFmpegError, ValueError, NotImplementedError) as exc:
            raise InputError(f"{self._path}: unsupported pixel format {frame.format.name!r} "
                             f"({_reason(exc)})") from None
        if quarter:
            rgb = np.ascontiguousarray(np.rot90(rgb, k=quarter))
        return rgb

    def _iter_video(self) -> Iterator[Frame]:
        container = _open_container(self._path)
        with container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            base = stream.time_base
            origin = float(stream.start_time * base) if stream.start_time is not None and base is not None else None
            fps = self._info.fps
            index = -1
            try:
                for frame in container.decode(stream):
                    index += 1
                    if self._end is not None and index >= self._end:
                        return
                    if not self._wanted(index):
                        continue
                    yield Frame(index=index, time_s=self._time_s(frame, index, origin, fps), rgb=self._convert(frame))
            except av.error.FFmpegError as exc:
                raise InputError(f"{self._path}: decoding failed after frame {index} ({_reason(exc)})") from None
        announced = self._info.frame_count if self._info.frame_count_exact else 0
        wanted = announced if self._end is None else min(self._end, announced)
        if index + 1 < wanted - 1:  # one frame of slack: some AVI indexes count one frame too many
            message = f"{self._path}: truncated, decoded {index + 1} of the {announced} frames its header announces"
            if not self._allow_truncated:
                raise InputError(message)
            _log.warning("%s", message)

    @staticmethod
    def _time_s(frame: av.VideoFrame, index: int, origin: float | None, fps: float) -> float:
        pts = frame.pts if frame.pts is not None else frame.best_effort_timestamp
        if pts is None or frame.time_base is None:
            return index / fps if fps > 0 else index / DEFAULT_IMAGE_FPS
        t = float(pts * frame.time_base)
        return t - origin if origin is not None else t


def _probe_video(path: Path, max_side_px: int | None) -> SourceInfo:
    container = _open_container(path)
    with container:
        stream = container.streams.video[0]
        rate = stream.average_rate or stream.guessed_rate or stream.base_rate
        fps = float(rate) if rate else 0.0
        try:
            first = next(iter(container.decode(stream)), None)
        except av.error.FFmpegError as exc:
            raise InputError(f"{path}: cannot decode its first frame ({_reason(exc)})") from None
        if first is None:
            raise InputError(f"{path}: holds no decodable video frames")
        if stream.duration is not None and stream.time_base is not None:
            duration_s = float(stream.duration * stream.time_base)
        elif container.duration is not None:
            duration_s = container.duration / av.time_base
        else:
            duration_s = 0.0
        count = int(stream.frames or 0) or (round(duration_s * fps) if fps > 0 else 0)
        rotation = _rotation_deg(first)
        coded_w, coded_h = first.width, first.height
        native_w, native_h = (coded_h, coded_w) if rotation % 180 else (coded_w, coded_h)
        width, height = fit_size(native_w, native_h, max_side_px)
        info = SourceInfo(source=str(path), kind="video", width=width, height=height, native_width=native_w,
                          native_height=native_h, fps=fps, frame_count=max(count, 1),
                          frame_count_exact=bool(stream.frames), duration_s=duration_s,
                          rotation_deg=rotation, codec=stream.codec_context.name, pixel_format=first.format.name)
    return info


def _check_same_size(folder: Path, files: list[Path], size: tuple[int, int]) -> None:
    for other in files[1:]:
        w, h = image_header(other)[:2]
        if (w, h) != size:
            raise InputError(f"{other}: {w}x{h} pixels, but the first image {files[0].name} is {size[0]}x{size[1]}: "
                             f"the images of a folder are the frames of one video and must share one size; to "
                             f"analyse them one by one, pass the files (arti3d run {folder}/*{other.suffix} -o OUT)")


def _probe_images(path: Path, files: list[Path], max_side_px: int | None, image_fps: float | None) -> SourceInfo:
    native_w, native_h, fmt, mode = image_header(files[0])
    if path.is_dir():
        _check_same_size(path, files, (native_w, native_h))
    probe = read_image(files[0], max_side_px=max_side_px)  # fails early on an undecodable first image
    fps = image_fps or DEFAULT_IMAGE_FPS
    kind: Literal["images", "image"] = "images" if path.is_dir() else "image"
    return SourceInfo(source=str(path), kind=kind, width=probe.shape[1], height=probe.shape[0],
                      native_width=native_w, native_height=native_h, fps=float(fps),
                      frame_count=len(files), frame_count_exact=True, duration_s=len(files) / fps, rotation_deg=0,
                      codec=fmt, pixel_format=mode)


def open_video(path: str | os.PathLike[str], *, stride: int = 1, start: int = 0, end: int | None = None,
               max_side_px: int | None = None, image_fps: float | None = None,
               allow_truncated: bool = False) -> VideoReader:
    """Open a video file, a folder of images or one image for reading (see the module docstring).

    Args:
        path: the source.
        stride: yield every ``stride``-th frame from ``start``.
        start: index of the first frame to yield.
        end: yield only frames with index < ``end`` (None: to the end).
        max_side_px: downscale so that max(H, W) <= this (aspect kept; never upscales).
        image_fps: clock for image sources (timestamps ``index / image_fps`` and ``info.fps``; default 30);
            ignored for videos.
        allow_truncated: when a video ends before the frame count its header announces, log a warning
            instead of raising :class:`InputError` (which happens after the decodable frames were yielded).

    The header and the first frame are read here, so a source that cannot be decoded fails now.

    Raises:
        InputError: missing path, empty folder, images of different sizes in a folder, not a video or image,
            truncated, no decodable frame, unsupported pixel format.
        ValueError: stride, start, end or max_side_px out of range.
    """
    if stride < 1:
        raise ValueError(f"stride must be >= 1. Got {stride}")
    if start < 0:
        raise ValueError(f"start must be >= 0. Got {start}")
    if end is not None and end <= start:
        raise ValueError(f"end must be > start ({start}). Got {end}")
    if max_side_px is not None and max_side_px < 1:
        raise ValueError(f"max_side_px must be >= 1. Got {max_side_px}")
    if image_fps is not None and not image_fps > 0:
        raise ValueError(f"image_fps must be > 0. Got {image_fps}")
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file or folder")
    options: dict[str, Any] = dict(stride=stride, start=start, end=end, max_side_px=max_side_px,
                                   image_fps=float(image_fps or DEFAULT_IMAGE_FPS), allow_truncated=allow_truncated)
    if p.is_dir() or p.suffix.lower() in IMAGE_SUFFIXES:
        files = list_images(p) if p.is_dir() else [p]
        info = _probe_images(p, files, max_side_px, image_fps)
        return VideoReader(p, info, files=tuple(files), **options)
    if p.stat().st_size == 0:
        raise InputError(f"{p}: empty file (0 bytes)")
    return VideoReader(p, _probe_video(p, max_side_px), **options)
