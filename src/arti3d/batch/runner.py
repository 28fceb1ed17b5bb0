"""Batch runs: :func:`arti3d.pipeline.analyze` over many videos, one output folder each, in local processes or
on a dask cluster, resumable, a failing video recorded and never stopping the others.

Output folder ``OUTDIR``: the same rules as ``arti3d run`` (:mod:`arti3d.io.output_folder`): it must be new,
empty or hold only arti3d's outputs; a folder holding anything else, or one of the inputs, is refused before any
work. It receives ``OUTDIR/<video id>/`` per video (the files of ``arti3d run``, written atomically, with their
own marker) and ``summary.csv`` / ``summary.jsonl`` (:mod:`arti3d.batch.summary`), rewritten after each video.
Video ids are the file stems (a mined clip's id for the clips of a manifest), plus a hash of the path when two
inputs share a stem, and keep their id across runs (the earlier summary says which path had which id).

Resuming: a video whose folder already holds a complete result is skipped (``status`` ``skipped``), unless
``overwrite``; a video that failed before is tried again. Killing the run loses at most the videos in progress.

Scheduling (as ``arti3d mine``): ``workers`` == 1 runs the videos one after the other in this process;
``workers`` > 1 in that many worker processes (:func:`arti3d.io.worker_pool.worker_pool`: they end with this
process, a dead worker fails its video only), each with ``auto_threads(workers)`` torch threads unless
``RunConfig.threads`` says otherwise; ``scheduler`` sends them to a dask distributed cluster (its workers must see
the inputs and ``OUTDIR``; run them with ``--nthreads 1``, since a video's detection already uses the threads).
The detector is loaded once per process (cached by model and device), not once per video.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import CancelledError, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from arti3d.batch.inputs import BatchItem
from arti3d.batch.summary import VideoRow, done_row, failed_row, read_rows, write_rows
from arti3d.errors import Arti3dError
from arti3d.io.output_folder import check_output_folder, clean_inner_leftovers, owned_files
from arti3d.io.worker_pool import dask_results, worker_pool
from arti3d.mine.runner import assign_video_ids
from arti3d.pipeline import RunConfig, StageTimes, analyze, auto_threads, load_detector
from arti3d.results import VideoResult

__all__ = ["BatchSummary", "analyse_video", "run_batch"]

_LOG = logging.getLogger(__name__)
_DETECTOR_LOCK = threading.Lock()


@dataclass(frozen=True, slots=True, kw_only=True)
class BatchSummary:
    """The rows of a batch, in input order."""

    outdir: str
    rows: tuple[VideoRow, ...]

    @property
    def failed(self) -> tuple[VideoRow, ...]:
        """The videos that failed."""
        return tuple(r for r in self.rows if r.status == "failed")


@functools.lru_cache(maxsize=2)
def _cached_detector(model: str | None, device: str, precision: str) -> Any:
    return load_detector(model, device, precision)


def _detector(model: str | None, device: str, precision: str) -> Any:
    with _DETECTOR_LOCK:  # dask may run tasks in threads: load once, not once per thread
        return _cached_detector(model, device, precision)


def analyse_video(path: str, outdir: str, video_id: str, given: str, config: RunConfig) -> VideoRow:
    """Analyse one video into ``outdir/video_id`` and return its row; any failure becomes a ``failed`` row.

    The task of every scheduler (picklable: plain arguments); never raises but for an interruption.
    """
    folder = Path(outdir) / video_id
    started = time.perf_counter()
    resolved = str(Path(path).resolve())
    try:
        detector = _detector(config.model, config.device, config.precision)
        result = analyze(path, folder, config, overwrite=True, progress=False, detector=detector,
                         times=StageTimes())
        return done_row(video_id, given, resolved, video_id, result, time.perf_counter() - started)
    except Exception as exc:  # noqa: BLE001 - the batch boundary: one video's failure is recorded, the batch goes on
        _LOG.debug("analysing %s failed:\n%s", path, traceback.format_exc())
        message = str(exc) if isinstance(exc, Arti3dError) else f"{type(exc).__name__}: {exc}"
        return failed_row(video_id, given, resolved, video_id, message, time.perf_counter() - started)


def _finished(folder: Path) -> VideoResult | None:
    """The result of a complete earlier run in ``folder`` (None when there is none or it cannot be read)."""
    if "result.json" not in owned_files(folder) or not (folder / "result.json").is_file():
        return None
    try:
        return VideoResult.load(folder / "result.json")
    except Arti3dError:
        return None


def _pool_rows(tasks: Sequence[tuple[Any, ...]], workers: int) -> Iterator[VideoRow]:
    context = multiprocessing.get_context("spawn")  # no fork: torch and mediapipe hold threads
    with worker_pool(workers, context) as pool:
        futures = {pool.submit(analyse_video, *t): t for t in tasks}
        for future in as_completed(futures):
            try:
                yield future.result()
            except (BrokenProcessPool, CancelledError) as exc:
                path, _, video_id, given, _ = futures[future]
                yield failed_row(video_id, given, str(Path(path).resolve()), video_id,
                                 f"{type(exc).__name__}: the worker process died (killed or out of memory)")


def _check_folder(outdir: str | os.PathLike[str], items: Sequence[BatchItem]) -> Path:
    out = Path(outdir).expanduser()
    if out.is_dir():
        clean_inner_leftovers(out)  # folders per video left by a killed run
    return check_output_folder(out, overwrite=True, inputs=[i.path for i in items])


def run_batch(items: Sequence[BatchItem], outdir: str | os.PathLike[str], config: RunConfig | None = None, *,
              workers: int = 1, scheduler: str | None = None, overwrite: bool = False,
              on_video: Callable[[VideoRow], None] | None = None) -> BatchSummary:
    """Analyse ``items`` (see :func:`arti3d.batch.expand_inputs`) into ``outdir`` (see the module docstring).

    Args:
        items: the videos, in order.
        outdir: the batch folder.
        config: the settings of every video (``formats``, ``stride``...).
        workers: local worker processes (1: this process).
        scheduler: a dask distributed scheduler address; replaces ``workers``.
        overwrite: analyse again the videos an earlier run finished.
        on_video: called with each video's row as it finishes (skipped ones first).

    Raises:
        InputError: ``outdir`` cannot take the batch (see :func:`arti3d.io.output_folder.check_output_folder`).
        ImportError: ``scheduler`` without dask distributed.
    """
    if workers < 1:
        raise ValueError(f"run_batch: workers must be >= 1. Got {workers}")
    cfg = config or RunConfig()
    root = _check_folder(outdir, items)
    previous = read_rows(root)
    taken = {vid: str(r["resolved_path"]) for vid, r in previous.items() if r.get("resolved_path")}
    ids = assign_video_ids([i.path for i in items], taken, names={i.path: i.name for i in items})
    rows: dict[str, VideoRow] = {}
    pending = []
    for item in items:
        vid = ids[item.path]
        earlier = None if overwrite else _finished(root / vid)
        if earlier is not None:
            rows[vid] = done_row(vid, str(item.path), str(item.path.resolve()), vid, earlier, None, status="skipped")
        else:
            pending.append(item)
    parallel = 1 if scheduler is not None else min(workers, max(1, len(pending)))
    task_cfg = cfg if cfg.threads is not None or scheduler is not None else replace(cfg, threads=auto_threads(parallel))
    tasks = [(str(i.path), str(root), ids[i.path], str(i.path), task_cfg) for i in pending]
    order = [ids[i.path] for i in items]

    def publish(row: VideoRow | None = None) -> None:
        if row is not None:
            rows[row.video_id] = row
        write_rows(root, [rows[v] for v in order if v in rows])
        if row is not None and on_video is not None:
            on_video(row)

    publish()
    for vid in order:
        if vid in rows and on_video is not None:
            on_video(rows[vid])
    results: Iterable[VideoRow]
    if scheduler is not None:
        results = dask_results(analyse_video, tasks, scheduler)
    elif parallel == 1:
        results = (analyse_video(*t) for t in tasks)
    else:
        results = _pool_rows(tasks, parallel)
    try:
        for row in results:
            publish(row)
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()  # an interruption stops the workers now
    return BatchSummary(outdir=str(root), rows=tuple(rows[v] for v in order if v in rows))
