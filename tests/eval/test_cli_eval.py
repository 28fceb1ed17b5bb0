"""``arti3d eval`` end to end: tables on stdout, metrics.json, PR-curve PNGs, one-line errors (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from arti3d.cli.main import main
from tests.eval.factories import random_dataset, save_predictions, save_synthetic
from tests.eval.test_metrics3d import clip, gt_rotation


def _dataset(tmp_path: Path, rng: np.random.Generator) -> tuple[Path, Path]:
    data = random_dataset(rng, n_pos=4, n_neg=2, frames=10)
    data["door"] = clip(gt_rotation(), source="/videos/door.mp4")
    return save_synthetic(tmp_path / "synth", data), save_predictions(tmp_path / "pred", data)


@pytest.mark.parametrize("protocol", ["strict", "official"])
def test_eval_writes_tables_metrics_and_curves(tmp_path: Path, rng: np.random.Generator,
                                               capsys: pytest.CaptureFixture[str], protocol: str) -> None:
    gt, pred = _dataset(tmp_path, rng)
    out = tmp_path / "report"
    assert main(["eval", "--pred", str(pred), "--gt", str(gt), "--protocol", protocol, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "AUROC" in text and "Rotation" in text and "Translation" in text and "3D (synthetic" in text
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["protocol"] == protocol and metrics["recognition"]["auroc"] == 1.0
    assert metrics["metrics3d"]["summary"]["type_accuracy"] == 1.0
    assert metrics["coverage"]["clips"] == 7
    for kind in ("rotation", "translation"):
        img = cv2.imread(str(out / f"pr_{kind}.png"))
        assert img is not None and img.shape == (480, 640, 3)
        assert (img < 128).any()  # something was drawn


def test_eval_error_is_one_line_with_status_2(tmp_path: Path, rng: np.random.Generator,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    gt, _ = _dataset(tmp_path, rng)
    assert main(["eval", "--pred", str(tmp_path / "nothing"), "--gt", str(gt)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file or folder" in err
