"""Native libraries that write to the process's stderr (file descriptor 2) behind Python's back: mediapipe's
TFLite and absl lines, libpng's warnings about colour profiles. :func:`native_logs_quiet` holds them back inside
a block, so they never break the progress bars; with ``arti3d -v`` (the ``arti3d`` logger at INFO) they show."""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
from collections.abc import Iterator

__all__ = ["native_logs_quiet"]

_LOG = logging.getLogger("arti3d")
_QUIET_LOCK = threading.RLock()


@contextlib.contextmanager
def native_logs_quiet() -> Iterator[None]:
    """Send what native code writes to stderr (file descriptor 2) to ``/dev/null`` inside the block, unless
    the ``arti3d`` logger is enabled for INFO (``arti3d -v``). Python's own ``sys.stderr`` is flushed first."""
    if _LOG.isEnabledFor(logging.INFO):
        yield
        return
    with _QUIET_LOCK:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            sys.stderr.flush()
        try:
            null = os.open(os.devnull, os.O_WRONLY)
        except OSError:
            null = -1
        try:
            saved = os.dup(2) if null >= 0 else -1
        except OSError:  # no stderr at all: nothing to hide
            os.close(null)
            saved = -1
        if saved < 0:
            yield
            return
        try:
            os.dup2(null, 2)
            os.close(null)
            yield
        finally:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
