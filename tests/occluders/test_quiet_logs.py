"""mediapipe/TFLite's native log lines stay off stderr (they broke the progress bars) unless arti3d logs at INFO."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

_NATIVE = textwrap.dedent("""
    import logging, os, sys
    logging.basicConfig(level=logging.{level})
    from arti3d.io.native_stderr import native_logs_quiet
    print("before", file=sys.stderr, flush=True)
    with native_logs_quiet():
        os.write(2, b"native line\\n")
    print("after", file=sys.stderr, flush=True)
""")


def _stderr(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    return out.stderr


def test_native_stderr_is_hidden_by_default() -> None:
    err = _stderr(_NATIVE.format(level="WARNING"))
    assert "native line" not in err
    assert err.splitlines() == ["before", "after"]  # Python's stderr works again after the block


def test_native_stderr_is_shown_with_verbose() -> None:
    assert "native line" in _stderr(_NATIVE.format(level="INFO"))


def test_person_segmenter_prints_nothing() -> None:
    pytest.importorskip("mediapipe")
    code = textwrap.dedent("""
        import time
        import numpy as np
        from arti3d.occluders import PersonSegmenter
        with PersonSegmenter() as seg:
            time.sleep(1.0)  # the detector runs here in a real run: mediapipe's threads used to log meanwhile
            seg(np.zeros((120, 160, 3), np.uint8))
    """)
    err = _stderr(code)
    assert "XNNPACK" not in err and "inference_feedback_manager" not in err and "absl" not in err, err
