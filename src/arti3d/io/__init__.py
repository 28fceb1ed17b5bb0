"""Input/output helpers: atomic writes (video decoding arrives with the pipeline)."""

from arti3d.io.atomic import atomic_write, write_bytes_atomic, write_json_atomic, write_text_atomic

__all__ = ["atomic_write", "write_bytes_atomic", "write_json_atomic", "write_text_atomic"]
