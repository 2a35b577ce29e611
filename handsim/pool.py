"""Process pools: one way to start worker processes.

Workers come from a fork server (a clean, single-threaded parent that has imported
``preload``) where the platform has one, else they are spawned; never forked from the
caller, whose threads (progress bar, dask) and PyBullet state must not be copied. They
start with handsim's pinned numerical kernels (:mod:`handsim.numerics`) and quiet
PyBullet (:func:`handsim.quiet.quiet_worker`).

:func:`process_pool` is a ``concurrent.futures.ProcessPoolExecutor`` for work whose
worker may not crash (analysis, rendering, dataset builds); the benchmark's
``LocalPool`` (handsim.bench.executor) starts its crash-isolated workers with the same
:func:`mp_context`.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import select
import threading
from collections.abc import Callable, Hashable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from handsim import numerics
from handsim.quiet import quiet_worker


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def mp_context(preload: Sequence[str] = ()):
    """``forkserver`` (with ``preload`` imported once by the server) where available,
    else ``spawn``; the children inherit handsim's pinned kernels."""
    numerics.pin(children=True)
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        if preload:
            ctx.set_forkserver_preload(list(preload))
        return ctx
    return mp.get_context("spawn")


def _wait_for_exit(pid: int, poll_s: float) -> None:
    """Return when process ``pid`` has ended (a pidfd where Linux has one, else polling)."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return
    except (AttributeError, OSError):  # no pidfd here: poll
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return
            except PermissionError:
                pass
            threading.Event().wait(poll_s)
    try:
        select.select([fd], [], [])
    finally:
        os.close(fd)


def exit_with(owner: int, poll_s: float = 1.0) -> threading.Thread:
    """Make this worker process exit as soon as process ``owner`` (the one that
    started the pool) ends, whatever it was doing.

    A pool owner killed with SIGKILL (or any death that skips its cleanup) leaves its
    workers behind: they still hold each other's ends of the task queue, so they run
    what was queued and then wait on it for ever (and the fork server with them). A
    daemon thread of each worker waits on the owner and ends the worker."""

    def watch() -> None:
        _wait_for_exit(owner, poll_s)
        os._exit(1)

    thread = threading.Thread(target=watch, name="exit-with-owner", daemon=True)
    thread.start()
    return thread


def _init_worker(owner: int) -> None:
    quiet_worker()
    exit_with(owner)


def process_pool(workers: int, preload: Sequence[str] = ()) -> ProcessPoolExecutor:
    """A ProcessPoolExecutor of ``workers`` quiet workers from :func:`mp_context`, each
    ending when this process ends (:func:`exit_with`)."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp_context(preload),
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )


def run_ordered(
    fn: Callable[..., Any],
    tasks: Mapping[Hashable, tuple],
    workers: int,
    preload: Sequence[str] = (),
    done: Mapping[Hashable, Any] | None = None,
    on_result: Callable[[Hashable, Any], None] | None = None,
) -> dict[Hashable, Any]:
    """``fn(*args)`` of every task (key -> args) not already in ``done``, in this
    process (``workers`` ≤ 1) or a :func:`process_pool`; the results keyed and ordered
    as ``tasks`` whatever the number of workers. ``on_result(key, result)`` is called
    as each new task finishes (to save it, count it, print it)."""
    done = done or {}
    results = {k: done[k] for k in tasks if k in done}

    def finished(key: Hashable, result: Any) -> None:
        results[key] = result
        if on_result is not None:
            on_result(key, result)

    todo = [k for k in tasks if k not in results]
    if workers <= 1:
        for key in todo:
            finished(key, fn(*tasks[key]))
    else:
        with process_pool(workers, preload) as ex:
            futures = {ex.submit(fn, *tasks[key]): key for key in todo}
            for fut in as_completed(futures):
                finished(futures[fut], fut.result())
    return {k: results[k] for k in tasks}
