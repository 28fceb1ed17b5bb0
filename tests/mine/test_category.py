"""Category hook: off by default, the detector is imported only when a model is asked for, scores in [0, 1]."""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from arti3d.mine.category import CategoryConfig, category_decision, detector_scorer


def test_mining_imports_no_detector_without_a_model() -> None:
    code = ("import sys, arti3d.mine.runner, arti3d.cli.mine; "
            "sys.exit(int(any(m in sys.modules for m in ('arti3d.detect', 'torch'))))")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_decisions() -> None:
    frames = [np.zeros((8, 8, 3), np.uint8)] * 9
    assert category_decision(frames, None, 0.3) == (True, "category filter off", None)
    assert category_decision(frames, lambda f: 0.8, 0.3) == (True, "category score 0.800 >= 0.3", 0.8)
    assert category_decision(frames, lambda f: 0.2, 0.3)[:2] == (False, "category score 0.200 < 0.3")
    with pytest.raises(ValueError, match="expected a score in"):
        category_decision(frames, lambda f: 3.0, 0.3)
    with pytest.raises(ValueError, match="min_score"):
        CategoryConfig(min_score=2.0)


def test_detector_scorer_takes_the_best_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    # The real Detector is tested in tests/detect; here a stand-in checks what the hook does with it.
    detect = pytest.importorskip("arti3d.detect")
    calls: list[tuple[object, str]] = []

    class FakeDetector:
        def __call__(self, frames: list) -> list[list[SimpleNamespace]]:
            return [[SimpleNamespace(score=0.2 * k)] if k % 2 else [] for k in range(len(frames))]

    def load(path: object, device: str = "cpu", **_: object) -> FakeDetector:
        calls.append((path, device))
        return FakeDetector()

    monkeypatch.setattr(detect.Detector, "load", staticmethod(load))
    score = detector_scorer("weights.pt", device="cpu")
    frames = [np.zeros((8, 8, 3), np.uint8)] * 5
    assert score(frames) == pytest.approx(0.6) and calls == [("weights.pt", "cpu")]
    assert score(frames[:1]) == 0.0  # no detection at all
