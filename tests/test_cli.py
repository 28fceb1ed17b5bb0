"""The CLI: the self-check runs and passes; bad flags give a one-line error."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from arti3d.cli.main import SUBCOMMANDS, build_parser, main


def test_selfcheck_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selfcheck", "--frames", "8", "--size", "320x240"]) == 0
    out = capsys.readouterr().out
    assert "all checks passed" in out and "NO" not in out


def test_selfcheck_bad_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selfcheck", "--size", "big"]) == 2
    assert "--size must look like" in capsys.readouterr().err


#: The subcommands the README documents.
DOCUMENTED = {"run", "demo", "eval", "mine", "synth", "train", "convert-official", "selfcheck"}


def test_no_unimplemented_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) >= DOCUMENTED
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    for module in SUBCOMMANDS:
        assert f"`{module.NAME}`" in readme, f"the README does not document {module.NAME}"
        source = inspect.getsource(module)
        assert "NotImplementedError" not in source and "not implemented" not in source.lower(), module.NAME
        with pytest.raises(SystemExit) as info:
            sub.choices[module.NAME].parse_args(["--help"])
        assert info.value.code == 0 and f"arti3d {module.NAME}" in capsys.readouterr().out


def test_flag_defaults_are_the_dataclass_defaults() -> None:
    from arti3d.mine.annotations import ImportConfig
    from arti3d.mine.category import CategoryConfig
    from arti3d.mine.clips import ClipConfig
    from arti3d.mine.hands import HandConfig
    from arti3d.mine.shots import ShotConfig
    from arti3d.synth import SynthConfig

    mine = build_parser().parse_args(["mine", "-o", "out"])
    shot = ShotConfig()
    assert (mine.stride, mine.analysis_size, mine.max_speed, mine.max_drift, mine.min_shot_s) == (
        shot.stride, shot.max_side_px, shot.max_speed_per_s, shot.max_drift, shot.min_shot_s)
    assert (mine.hand_interval_s, mine.category_min_score, mine.clip_size) == (
        HandConfig().interval_s, CategoryConfig().min_score, ClipConfig().max_side_px)
    assert (mine.split_seed, mine.negatives_per_shot) == (ImportConfig().seed, ImportConfig().negatives_per_shot)
    synth = build_parser().parse_args(["synth", "--out", "out"])
    cfg = SynthConfig()
    assert (synth.frames, synth.fps, synth.size, synth.negatives, synth.depth, synth.shake) == (
        cfg.num_frames, cfg.fps, f"{cfg.width}x{cfg.height}", cfg.negative_fraction, cfg.depth_frames, cfg.shake)
