"""Input/output helpers: atomic writes, images and video decoding (``open_video``)."""

from arti3d.io.atomic import atomic_write, write_bytes_atomic, write_json_atomic, write_text_atomic
from arti3d.io.images import read_image
from arti3d.io.video import Frame, SourceInfo, VideoReader, open_video

__all__ = ["Frame", "SourceInfo", "VideoReader", "atomic_write", "open_video", "read_image", "write_bytes_atomic",
           "write_json_atomic", "write_text_atomic"]
