"""Kills and signals: SIGTERM is handled like SIGINT (cleanup, exit 143), in every stage of ``run``; a SIGKILLed
run's temporary folder is removed by the next run; ``mine`` workers end with their parent.

Stage-targeted cases run in this process (the stage itself sends SIGTERM to the process); the real-kill cases
run the CLI in a subprocess.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from arti3d import pipeline
from arti3d.cli.main import main
from arti3d.export import WRITERS
from tests.badinput.corpus import tree
from tests.io.media import write_video

REPO = Path(__file__).resolve().parents[2]


def _kill_self(signum: int = signal.SIGTERM) -> None:
    os.kill(os.getpid(), signum)
    time.sleep(1.0)  # the handler raises here
    raise AssertionError("the signal did not interrupt the run")


class _KillingDetector:
    def __call__(self, frames: list[np.ndarray], frame_indices: list[int] | None = None,
                 camera: object = None) -> list[list[object]]:
        _kill_self()
        return []


def _stage_patches(stage: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pipeline, "load_detector", lambda *a, **k: _KillingDetector() if stage == "detect" else
                        (lambda frames, frame_indices=None, camera=None: [[] for _ in frames]))
    if stage == "decode":
        real_open = pipeline.open_video

        def open_and_kill(*args: object, **kwargs: object) -> object:
            reader = real_open(*args, **kwargs)  # type: ignore[arg-type]
            _kill_self()
            return reader

        monkeypatch.setattr(pipeline, "open_video", open_and_kill)
    if stage == "articulate":
        monkeypatch.setattr(pipeline, "articulate_video", lambda *a, **k: _kill_self())
    if stage == "export":
        real: Callable[..., list[Path]] = WRITERS["html"]

        def write_then_kill(result: object, outdir: Path, frames: object) -> list[Path]:
            real(result, outdir, frames)  # a partial output folder exists now
            _kill_self()
            return []

        monkeypatch.setitem(WRITERS, "html", write_then_kill)


@pytest.mark.parametrize("stage", ["decode", "detect", "articulate", "export"])
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_in_each_stage_cleans_up(stage: str, signum: int, tmp_path: Path, tiny_video: Path,
                                        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    _stage_patches(stage, monkeypatch)
    if signum == signal.SIGINT:
        monkeypatch.setattr(os, "kill", _redirect_to(signum))
    code = main(["run", "--no-progress", "--no-person-mask", str(tiny_video), "-o", str(tmp_path / "new" / "out"),
                 "--formats", "json,html"])
    err = capsys.readouterr().err
    assert code == (143 if signum == signal.SIGTERM else 130), err
    assert err.strip() == ("arti3d: terminated" if signum == signal.SIGTERM else "arti3d: interrupted")
    assert tree(tmp_path) == []  # no output, no temporary folder, no parent folder
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL or callable(signal.getsignal(signal.SIGTERM))


def _redirect_to(signum: int) -> Callable[[int, int], None]:
    real_kill = os.kill

    def kill(pid: int, sig: int) -> None:
        real_kill(pid, signum if pid == os.getpid() else sig)

    return kill


def test_sigterm_handler_is_restored(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = signal.getsignal(signal.SIGTERM)
    main(["run", str(tmp_path / "missing.mp4"), "-o", str(tmp_path / "out")])
    assert signal.getsignal(signal.SIGTERM) is before


# --------------------------------------------------------------------------------------------- real processes
def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                children = (task / "children").read_text().split()
            except OSError:
                continue
            for c in map(int, children):
                if c not in out:
                    out.add(c)
                    todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def _wait_until(check: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.05)
    return check()


def _cli(args: list[str]) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen([sys.executable, "-m", "arti3d.cli.main", *args], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


needs_proc = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")


@pytest.fixture(scope="module")
def mine_videos(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("mine-videos")
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)] * 240
    return [write_video(folder / f"v{i}.mp4", frames, codec="libx264") for i in range(4)]


@needs_proc
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_mine_workers_end_with_their_parent(signum: int, tmp_path: Path, mine_videos: list[Path]) -> None:
    proc = _cli(["mine", *map(str, mine_videos), "-o", str(tmp_path / "mined"), "--workers", "2", "--no-hands"])
    try:
        assert _wait_until(lambda: len(_descendants(proc.pid)) >= 3, 60), "the workers never started"
        children = _descendants(proc.pid)  # 2 workers and the resource tracker
        proc.send_signal(signum)
        code = proc.wait(30)
        assert code == (-signal.SIGKILL if signum == signal.SIGKILL else 143), proc.stderr.read() if proc.stderr \
            else b""
        assert _wait_until(lambda: not any(_alive(c) for c in children), 15), \
            f"still alive after the parent ended: {[c for c in children if _alive(c)]}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if signum == signal.SIGTERM:
        assert proc.stderr is not None and b"Traceback" not in proc.stderr.read()


_STUCK_EXPORT = """
import sys, time
from pathlib import Path
from arti3d.export import WRITERS
from arti3d.pipeline import RunConfig, analyze

def stuck(result, outdir, frames):
    (Path(outdir) / "viewer.html").write_text("<html>partial")
    time.sleep(120)

WRITERS["html"] = stuck
analyze(sys.argv[1], sys.argv[2], RunConfig(person_mask=False, formats=("json", "html")),
        detector=lambda frames, frame_indices=None, camera=None: [[] for _ in frames], progress=False)
"""


@needs_proc
def test_sigkilled_export_leaves_a_folder_the_next_run_removes(tmp_path: Path, tiny_video: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO / "src") + os.pathsep + str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", _STUCK_EXPORT, str(tiny_video), str(out)], cwd=REPO, env=env,
                            stderr=subprocess.PIPE)
    try:
        assert _wait_until(lambda: any(tmp_path.glob(".out.tmp-*/viewer.html")) or proc.poll() is not None, 120), \
            "the export never started"
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else b""
        proc.kill()  # SIGKILL in the middle of the export
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    (leftover,) = tmp_path.glob(".out.tmp-*")
    assert (leftover / "result.json").is_file() and not out.exists()
    code = main(["run", "--no-progress", "--no-person-mask", str(tiny_video), "-o", str(out), "--formats", "json",
                 "--model", str(tmp_path / "unused.pt")])
    # the model is missing, so this run fails, but only after the check of the output folder removed the leftover
    assert code == 2 and "unused.pt" in capsys.readouterr().err
    assert not leftover.exists() and not out.exists()


_SLEEPING_POOL = """
import sys, time
from arti3d.io.worker_pool import worker_pool

with worker_pool(2) as pool:  # fork context, as arti3d synth uses
    futures = [pool.submit(time.sleep, 120) for _ in range(2)]
    print("started", flush=True)
    futures[0].result()
"""


@needs_proc
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_worker_pool_workers_end_with_their_parent(signum: int) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen([sys.executable, "-c", _SLEEPING_POOL], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == b"started"
        assert _wait_until(lambda: len(_descendants(proc.pid)) >= 2, 30)
        children = _descendants(proc.pid)
        proc.send_signal(signum)
        proc.wait(30)
        assert _wait_until(lambda: not any(_alive(c) for c in children), 10), "workers outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
