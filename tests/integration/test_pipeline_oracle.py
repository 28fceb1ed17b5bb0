"""End to end on a synthetic clip with an oracle detector: decode -> track/optimise -> every export valid."""

from __future__ import annotations

import json
import math
from pathlib import Path

import av
import numpy as np
import pygltflib
import pytest

from arti3d.errors import InputError
from arti3d.pipeline import RunConfig, StageTimes, analyze
from arti3d.results import VideoResult, validate_result_dict
from tests.integration.conftest import OracleDetector


def _axis_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = abs(float(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, c)))


@pytest.fixture(scope="module")
def run_output(synthetic_clip: tuple[Path, VideoResult], tmp_path_factory: pytest.TempPathFactory
               ) -> tuple[Path, VideoResult, VideoResult]:
    clip, gt = synthetic_clip
    out = tmp_path_factory.mktemp("run") / "out"
    cfg = RunConfig(person_mask=False, score_threshold=0.5)
    times = StageTimes()
    result = analyze(clip, out, cfg, detector=OracleDetector(gt), progress=False, times=times)  # type: ignore[arg-type]
    return out, result, gt


def test_finds_the_articulation(run_output: tuple[Path, VideoResult, VideoResult]) -> None:
    _, result, gt = run_output
    truth = gt.articulations[0]
    assert len(result.articulations) >= 1
    art = max(result.articulations, key=lambda a: len(a.frames))
    assert art.kind == truth.kind
    assert _axis_angle_deg(art.axis.d, truth.axis.d) < 15.0


def test_result_json_valid_and_reloads(run_output: tuple[Path, VideoResult, VideoResult]) -> None:
    out, result, _ = run_output
    data = json.loads((out / "result.json").read_text())
    validate_result_dict(data)
    assert VideoResult.load(out / "result.json") == result
    assert result.video.width == 320 and result.camera.width == 320


def test_overlay_decodes(run_output: tuple[Path, VideoResult, VideoResult]) -> None:
    out, result, _ = run_output
    with av.open(str(out / "overlay.mp4")) as container:
        stream = container.streams.video[0]
        frames = sum(1 for _ in container.decode(stream))
    assert frames == len(result.video.frame_indices)


def test_glb_and_urdf_reload(run_output: tuple[Path, VideoResult, VideoResult]) -> None:
    out, _, _ = run_output
    glb = pygltflib.GLTF2().load(str(out / "articulation.glb"))
    assert glb.animations and glb.meshes
    yourdfpy = pytest.importorskip("yourdfpy")
    robot = yourdfpy.URDF.load(str(out / "articulation.urdf"))
    assert any(j.type in ("revolute", "prismatic") for j in robot.robot.joints)
    assert (out / "viewer.html").stat().st_size > 1000


def test_nonempty_outdir_refused_without_overwrite(run_output: tuple[Path, VideoResult, VideoResult],
                                                   synthetic_clip: tuple[Path, VideoResult]) -> None:
    out, _, gt = run_output
    before = sorted(p.name for p in out.iterdir())
    with pytest.raises(InputError, match="not empty"):
        analyze(synthetic_clip[0], out, RunConfig(person_mask=False), detector=OracleDetector(gt),  # type: ignore[arg-type]
                progress=False)
    assert sorted(p.name for p in out.iterdir()) == before
