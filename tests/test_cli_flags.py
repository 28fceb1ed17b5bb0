"""One CLI: -o/--out on every command that writes, one --device choice, every default in --help, errors that
name the flag (not the Python field), -v before or after the command."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from arti3d.cli.flags import DefaultsHelpFormatter, flag_error
from arti3d.cli.main import SUBCOMMANDS, build_parser, main


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.mark.parametrize("command", [m.NAME for m in SUBCOMMANDS])
def test_every_default_is_in_the_help(command: str) -> None:
    parser = _subparsers()[command]
    formatter = DefaultsHelpFormatter(prog="arti3d")
    for action in parser._actions:
        if not action.option_strings or action.default in (None, False, argparse.SUPPRESS) or action.help is None:
            continue
        if isinstance(action, argparse._HelpAction | argparse._CountAction):
            continue
        assert "default" in formatter._get_help_string(action), (command, action.option_strings)


@pytest.mark.parametrize("command", ["run", "demo", "synth", "eval", "mine", "train", "convert-official"])
def test_every_command_that_writes_takes_dash_o(command: str) -> None:
    options = {s for a in _subparsers()[command]._actions for s in a.option_strings}
    assert {"-o", "--out"} <= options


@pytest.mark.parametrize("command", ["run", "demo", "train"])
def test_device_has_one_choice_everywhere(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    parser = _subparsers()[command]
    device = next(a for a in parser._actions if "--device" in a.option_strings)
    for value in ("cpu", "cuda", "cuda:1"):
        assert device.type(value) == value  # type: ignore[misc]
    head = {"run": ["run", "x.mp4", "-o", "out"], "demo": ["demo"], "train": ["train", "--config", "c.toml"]}[command]
    assert main([*head, "--device", "gpu"]) == 2
    err = capsys.readouterr().err
    assert "--device" in err and "cpu, cuda or cuda:N" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(("args", "flag"), [
    (["mine", "v.mp4", "-o", "OUT", "--stride", "0", "--no-hands"], "--stride must be >= 1"),
    (["mine", "v.mp4", "-o", "OUT", "--analysis-size", "0", "--no-hands"], "--analysis-size must be >= 1"),
    (["mine", "v.mp4", "-o", "OUT", "--max-speed", "-1", "--no-hands"], "--max-speed must be > 0"),
    (["mine", "v.mp4", "-o", "OUT", "--category-min-score", "2", "--no-hands"], "--category-min-score must be"),
    (["synth", "-o", "OUT", "--frames", "1"], "--frames must be"),
    (["synth", "-o", "OUT", "--size", "30x30"], "--size must be"),
    (["synth", "-o", "OUT", "--negatives", "2"], "--negatives must be"),
    (["run", "x.mp4", "-o", "OUT", "--start", "5", "--end", "3"], "--start/--end must satisfy"),
])
def test_errors_name_the_flag(args: list[str], flag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = tmp_path / "v.mp4"
    video.write_bytes(b"\0")
    argv = [str(video) if a == "v.mp4" else str(tmp_path / "out") if a == "OUT" else a for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert flag in err and "Config" not in err, err


def test_flag_error_translation() -> None:
    assert str(flag_error(ValueError("RunConfig.stride must be >= 1. Got 0"))) == "--stride must be >= 1. Got 0"
    assert str(flag_error(ValueError("RunConfig.hfov_deg must be in (0, 180)"), {"hfov_deg": "--fov"})).startswith(
        "--fov must")
    assert str(flag_error(ValueError("SynthConfig width/height must be even"), {"SynthConfig width/height": "--size"})
               ) == "--size must be even"


def test_verbose_after_the_command() -> None:
    args = build_parser().parse_args(["-v", "run", "x.mp4", "-o", "out", "-vv"])
    assert args.verbose + args.verbose_after == 3
