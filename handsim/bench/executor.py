"""Executors: run trials and hand each result to a callback as it finishes.

``LocalPool`` (the default) keeps one long-lived worker process per slot (started by
a fork server, so no PyBullet, thread or BLAS state of the caller is copied) and
sends it one job at a time over a pipe. The parent therefore always knows which trial
PyBullet segfault, ``os._exit``, SIGKILL, the OOM killer) that trial — and only that
trial — becomes an error row naming the signal or exit status, a fresh worker takes
the slot and the sweep goes on. (``concurrent.futures.ProcessPoolExecutor`` cannot do
this: a worker death breaks the whole pool and fails every pending future.) A trial
running longer than its ``timeout_s`` has its worker killed and becomes an error row.

Workers ignore SIGINT: on Ctrl-C the parent stops them and records nothing for the
trials they held, so ``--resume`` runs those again.

``DaskExecutor`` submits the same trial function to a ``dask.distributed`` cluster.
A trial that kills its worker is retried by the scheduler (``allowed-failures``) and
then reported as ``KilledWorker``, which becomes the error row.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import multiprocessing.connection
import os
import signal
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from handsim import pool
from handsim.bench.jobs import Job
from handsim.errors import HandsimError
from handsim.pool import default_workers
from handsim.quiet import quiet_worker

log = logging.getLogger(__name__)

OnResult = Callable[[Job, dict[str, Any]], None]

#: Imported once by the fork server, so a new (or replacement) worker starts in
#: a fraction of a second instead of re-importing numpy, scipy and cvxpy.
PRELOAD = [
    "handsim.bench.trial",
    "handsim.hand",
    "handsim.quality",
    "handsim.collision",
    "planners.base",
    "cvxpy",
    "clarabel",
    "trimesh",
]

#: Worker processes run single-threaded BLAS: one worker per core is the parallelism.
CHILD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def mp_context():
    """:func:`handsim.pool.mp_context` with the benchmark's :data:`PRELOAD`."""
    return pool.mp_context(PRELOAD)


def death_message(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"worker process died: killed by {name} (a crash in the trial, e.g. a segfault)"
    return f"worker process died: exited with status {exitcode} during the trial"


def _worker_main(conn, owner: int) -> None:
    """Worker loop: receive a Job, send back its result; exit on None, a closed pipe
    or the end of the process ``owner`` that runs the pool (mid-trial too)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    quiet_worker()
    pool.exit_with(owner)
    from handsim.bench.trial import run_trial

    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        result = run_trial(job)
        try:
            conn.send(result)
        except (BrokenPipeError, OSError):  # the parent is gone
            return


@contextlib.contextmanager
def _child_env(values: dict[str, str]) -> Iterator[None]:
    saved = {k: os.environ.get(k) for k in values}
    for k, v in values.items():
        os.environ.setdefault(k, v)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Slot:
    def __init__(self, ctx):
        self.ctx = ctx
        self.process = None
        self.conn = None
        self.job: Job | None = None
        self.started = 0.0

    def alive(self) -> bool:
        return self.process is not None and self.process.is_alive()

    def start(self) -> None:
        parent, child = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=True)
        with _child_env(CHILD_ENV):
            proc.start()
        child.close()
        self.process, self.conn = proc, parent

    def submit(self, job: Job) -> None:
        for attempt in range(2):
            if not self.alive():
                self.discard()
                self.start()
            try:
                self.conn.send(job)
                break
            except (BrokenPipeError, OSError):
                self.discard()
                if attempt:
                    raise
        self.job, self.started = job, time.monotonic()

    def discard(self) -> None:
        """Kill the worker (if any) and forget it."""
        if self.process is not None:
            if self.process.is_alive():
                self.process.kill()
            self.process.join(5)
        if self.conn is not None:
            self.conn.close()
        self.process = self.conn = None
        self.job = None

    def stop(self) -> None:
        """Ask an idle worker to exit; kill a busy one."""
        if self.process is not None and self.job is None and self.alive():
            with contextlib.suppress(OSError):
                self.conn.send(None)
            self.process.join(2)
        self.discard()


class LocalPool:
    """``workers`` worker processes on this machine (default: one per core)."""

    def __init__(self, workers: int | None = None):
        workers = default_workers() if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise HandsimError(f"workers must be a positive integer, got {workers!r}")
        self.workers = workers

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker(s)"

    def run(self, jobs: Sequence[Job], on_result: OnResult) -> None:
        from handsim.bench.trial import crash_result

        ctx = mp_context()
        slots = [_Slot(ctx) for _ in range(min(self.workers, max(1, len(jobs))))]
        pending = deque(jobs)
        try:
            while True:
                for slot in slots:
                    if slot.job is None and pending:
                        slot.submit(pending.popleft())
                busy = [s for s in slots if s.job is not None]
                if not busy:
                    break
                now = time.monotonic()
                limits = [s.started + s.job.timeout_s - now for s in busy if s.job.timeout_s]
                timeout = max(0.0, min(limits)) if limits else None
                waitables = [s.conn for s in busy] + [s.process.sentinel for s in busy]
                ready = set(mp.connection.wait(waitables, timeout))
                now = time.monotonic()
                for slot in busy:
                    job = slot.job
                    result = None
                    if slot.conn in ready or slot.process.sentinel in ready:
                        try:
                            if slot.conn.poll():
                                result = slot.conn.recv()
                        except (EOFError, OSError):
                            result = None
                        if result is None:
                            slot.process.join(5)
                            code = slot.process.exitcode
                            log.warning("%s: %s", job.describe(), death_message(code))
                            result = crash_result(job, death_message(code))
                            slot.discard()
                        else:
                            slot.job = None
                    elif job.timeout_s and now - slot.started >= job.timeout_s:
                        message = f"timeout: the trial ran longer than {job.timeout_s:g} s"
                        log.warning("%s: %s", job.describe(), message)
                        result = crash_result(job, message)
                        slot.discard()
                    if result is not None:
                        on_result(job, result)
        finally:
            for slot in slots:
                slot.stop()


class DaskExecutor:
    """The same trials on a ``dask.distributed`` cluster (``tcp://HOST:PORT``)."""

    def __init__(self, address: str, connect_timeout_s: float = 30.0):
        if not isinstance(address, str) or not address:
            raise HandsimError(
                f"scheduler must be an address like tcp://HOST:PORT, got {address!r}"
            )
        self.address = address
        self.connect_timeout_s = connect_timeout_s

    def describe(self) -> str:
        return f"dask.distributed scheduler at {self.address}"

    @staticmethod
    def _import():
        try:
            import distributed
        except ImportError:
            raise HandsimError(
                "--scheduler needs dask.distributed, which is not installed: "
                "pip install 'handsim[dask]'  (or: pip install 'dask[distributed]')"
            ) from None
        return distributed

    def check(self) -> None:
        """Import dask and connect once, so a bad address fails before any work."""
        distributed = self._import()
        try:
            client = distributed.Client(self.address, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise HandsimError(f"cannot reach the dask scheduler {self.address!r}: {exc}") from None
        client.close()

    def run(self, jobs: Sequence[Job], on_result: OnResult) -> None:
        from handsim.bench.trial import crash_result, error_text, run_trial

        distributed = self._import()
        try:
            client = distributed.Client(self.address, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise HandsimError(f"cannot reach the dask scheduler {self.address!r}: {exc}") from None
        token = uuid.uuid4().hex[:8]
        futures = {}
        try:
            for job in jobs:
                fut = client.submit(
                    run_trial, job, key=f"handsim-trial-{token}-{job.index}", pure=False
                )
                futures[fut] = job
            for fut in distributed.as_completed(list(futures)):
                job = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:  # KilledWorker, lost connection, ...
                    log.warning("%s: %s", job.describe(), exc)
                    result = crash_result(job, error_text("dask", exc))
                fut.release()
                on_result(job, result)
        finally:
            if futures:
                with contextlib.suppress(Exception):
                    client.cancel(list(futures))
            client.close()
