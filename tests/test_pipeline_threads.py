"""The automatic torch thread rule and the device names of ``RunConfig`` (no timing here: see benchmarks)."""

from __future__ import annotations

import pytest

from arti3d.pipeline import MAX_AUTO_THREADS, RunConfig, auto_threads, usable_cores


@pytest.mark.parametrize(("cores", "workers", "expected"), [
    (1, 1, 1), (2, 1, 1), (2, 2, 1), (3, 1, 1), (4, 1, 2), (8, 1, 4), (16, 1, 8), (16, 2, 4), (16, 4, 2),
    (64, 1, MAX_AUTO_THREADS), (64, 3, 8), (16, 16, 1),
])
def test_auto_threads_is_half_the_cores_per_worker(cores: int, workers: int, expected: int) -> None:
    # 2 cores -> 1 thread: on the loaded 2-core machine 1 thread detected 4-7x faster than 2
    assert auto_threads(workers, cores=cores) == expected


def test_auto_threads_uses_the_usable_cores() -> None:
    assert 1 <= usable_cores()
    assert auto_threads() == auto_threads(cores=usable_cores())


def test_auto_threads_exception() -> None:
    with pytest.raises(ValueError, match="workers must be >= 1"):
        auto_threads(0)


@pytest.mark.parametrize("device", ["cpu", "cuda", "cuda:0", "cuda:12"])
def test_run_config_accepts_devices(device: str) -> None:
    assert RunConfig(device=device).device == device


@pytest.mark.parametrize("device", ["gpu", "cuda:", "cuda:x", "CPU", "cuda:0 ", "mps"])
def test_run_config_rejects_devices(device: str) -> None:
    with pytest.raises(ValueError, match="'cpu', 'cuda' or 'cuda:N'"):
        RunConfig(device=device)


def test_run_config_defaults_to_the_shipped_model_and_automatic_threads() -> None:
    cfg = RunConfig()
    assert cfg.model is None and cfg.threads is None


def test_precision_reaches_the_loaded_detector() -> None:
    """``--precision fp32`` (``RunConfig.precision``) loads a detector that never autocasts; "auto" leaves it to the
    model and the CPU; anything else is refused."""
    import argparse

    from arti3d.cli.run import add_arguments, config_from_args
    from arti3d.pipeline import load_detector

    assert RunConfig().precision == "auto"
    assert load_detector(None, "cpu", "fp32").fp32 and not load_detector(None, "cpu", "fp32").uses_bf16
    assert not load_detector(None, "cpu").fp32
    with pytest.raises(ValueError, match="'auto' or 'fp32'"):
        RunConfig(precision="bf16")  # type: ignore[arg-type]
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert config_from_args(parser.parse_args(["clip.mp4", "-o", "out", "--precision", "fp32"])).precision == "fp32"
    assert config_from_args(parser.parse_args(["clip.mp4", "-o", "out"])).precision == "auto"
