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
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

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


def process_pool(workers: int, preload: Sequence[str] = ()) -> ProcessPoolExecutor:
    """A ProcessPoolExecutor of ``workers`` quiet workers from :func:`mp_context`."""
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=mp_context(preload), initializer=quiet_worker
    )
