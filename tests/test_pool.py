"""handsim.pool: ordered results whatever the number of workers, and no worker left
running after its owner is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from handsim import pool


def _square(x: int) -> int:
    return x * x


def test_run_ordered_keys_and_order_do_not_depend_on_workers():
    tasks = {k: (k,) for k in (5, 1, 4, 2)}
    seen = []
    one = pool.run_ordered(_square, tasks, workers=1)
    two = pool.run_ordered(_square, tasks, workers=2, on_result=lambda k, r: seen.append(k))
    assert list(one) == list(two) == [5, 1, 4, 2]
    assert one == two == {5: 25, 1: 1, 4: 16, 2: 4}
    assert sorted(seen) == [1, 2, 4, 5]


def test_run_ordered_skips_what_is_done():
    calls = []
    out = pool.run_ordered(
        _square, {1: (1,), 2: (2,)}, workers=1, done={1: -1}, on_result=lambda k, r: calls.append(k)
    )
    assert out == {1: -1, 2: 4}
    assert calls == [2]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


OWNER = textwrap.dedent(
    """
    import os, sys, time
    from handsim.pool import process_pool

    with process_pool(1) as ex:
        print(ex.submit(os.getpid).result(), flush=True)
        ex.submit(time.sleep, 120)
        time.sleep(120)
    """
)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_workers_end_when_their_owner_is_killed():
    """A SIGKILLed owner skips every cleanup; its worker, busy with a long task, must
    still end (before the fix it ran the task and then waited on the queue for ever)."""
    owner = subprocess.Popen([sys.executable, "-c", OWNER], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(owner.stdout.readline())
        time.sleep(0.5)  # the long task has started
        assert _alive(worker)
        owner.send_signal(signal.SIGKILL)
        owner.wait(10)
        deadline = time.monotonic() + 10
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker)
    finally:
        owner.kill()
        if "worker" in locals() and _alive(worker):
            os.kill(worker, signal.SIGKILL)


def test_exit_with_returns_for_a_process_already_gone():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    pool._wait_for_exit(child.pid, poll_s=0.01)  # returns at once, does not hang
