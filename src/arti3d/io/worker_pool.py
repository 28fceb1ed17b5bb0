"""Process pools whose workers never outlive their parent.

A ``ProcessPoolExecutor`` worker waits forever for its next task when the parent dies without shutting the
pool down (SIGKILL, or SIGTERM without a handler), holding its memory and the multiprocessing resource
tracker with it. Workers of :func:`worker_pool` watch their parent (a thread polling ``os.getppid()``) and
exit as soon as it is gone; an exception or interruption in the parent (``KeyboardInterrupt``, arti3d's
SIGTERM handling) cancels the pending tasks and terminates the running ones instead of waiting for them.
Workers ignore SIGINT (Ctrl-C reaches the whole process group: the parent stops them) and take the default
action on SIGTERM. The parent holds SIGINT/SIGTERM while it starts a worker, so that an interruption never
leaves a half-started worker printing a traceback.

:func:`dask_results` runs the same kind of tasks on a dask distributed cluster instead (``--scheduler``), for
``arti3d mine`` and ``arti3d run`` batches alike.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from multiprocessing.context import BaseContext
from typing import Any

__all__ = ["DASK_INSTALL_HINT", "PARENT_POLL_S", "dask_results", "stop_workers", "worker_pool"]

#: What to install for ``--scheduler``.
DASK_INSTALL_HINT = "install the 'mine' extra: pip install 'arti3d[mine]'"

#: How often a worker checks that its parent is alive (s).
PARENT_POLL_S = 0.5


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(PARENT_POLL_S)


_DEFERRED = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT/SIGTERM while a worker is being started: an interruption half-way through sending a spawned
    worker its start-up data would make it die with a traceback ("EOFError: Ran out of input")."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # a held signal is delivered now


class _Pool(ProcessPoolExecutor):
    """A ``ProcessPoolExecutor`` that starts its workers (inside ``submit``) with interruptions held."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        with _signals_deferred():
            return super().submit(fn, *args, **kwargs)


def _init_worker(parent_pid: int, initializer: Callable[..., Any] | None, initargs: tuple[Any, ...]) -> None:
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _DEFERRED)  # started with them held (see _signals_deferred)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if os.getppid() != parent_pid:  # the parent died while this worker was starting
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="arti3d-parent-watch", daemon=True).start()
    if initializer is not None:
        initializer(*initargs)


def stop_workers(pool: ProcessPoolExecutor, grace_s: float = 5.0) -> None:
    """Cancel the pool's pending tasks and terminate its workers now (SIGTERM, then SIGKILL after ``grace_s``)."""
    # ProcessPoolExecutor has no public way to stop running tasks before Python 3.14 (terminate_workers).
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            process.terminate()
    deadline = time.monotonic() + grace_s
    for process in processes:
        with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(1.0)


@contextlib.contextmanager
def worker_pool(workers: int, mp_context: BaseContext | None = None,
                initializer: Callable[..., Any] | None = None,
                initargs: tuple[Any, ...] = ()) -> Iterator[ProcessPoolExecutor]:
    """A ``ProcessPoolExecutor`` of ``workers`` processes that end with this one (see the module docstring).

    On normal exit the pool is shut down after its tasks; on any exception the workers are stopped at once.
    """
    pool = _Pool(max_workers=workers, mp_context=mp_context, initializer=_init_worker,
                 initargs=(os.getpid(), initializer, initargs))
    try:
        yield pool
    except BaseException:
        stop_workers(pool)
        raise
    pool.shutdown(wait=True)


def dask_results(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], scheduler: str) -> Iterator[Any]:
    """``fn(*task)`` for every task on the dask distributed cluster at ``scheduler`` (``tcp://host:8786``), yielded
    as they finish. ``fn`` and the tasks must be picklable and ``fn`` should never raise (record failures).

    Raises:
        ImportError: dask distributed is not installed (the message names the extra).
    """
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as exc:
        raise ImportError(f"dask distributed is not available ({exc}); {DASK_INSTALL_HINT}") from exc
    with Client(scheduler) as client:
        futures = [client.submit(fn, *t, pure=False) for t in tasks]
        for _, result in dask_completed(futures, with_results=True):
            yield result
