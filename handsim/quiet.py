"""Keeping PyBullet's C-level printing out of tables and progress bars: the one place
that redirects file descriptors. Importing it does not import PyBullet.

PyBullet prints a build banner on import (to stderr), V-HACD its progress and
URDF_MERGE_FIXED_LINKS one line per link (to stdout), all with C's printf, which
Python's ``sys.stdout`` never sees; only redirecting the descriptors silences them.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


def _flush_c_stdio() -> None:
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def muted(fds: tuple[int, ...] = (1,), enabled: bool = True) -> Iterator[None]:
    """Send the descriptors ``fds`` (1 stdout, 2 stderr) to /dev/null inside the block;
    a no-op when ``enabled`` is False or the process has no such descriptors."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:  # no such descriptor (embedded interpreters)
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        try:
            yield
        finally:
            _flush_c_stdio()  # what sits in C's buffers goes to /dev/null too
            for fd, copy in zip(fds, saved, strict=True):
                os.dup2(copy, fd)
    finally:
        for copy in (*saved, devnull):
            os.close(copy)


def quiet_stdout(enabled: bool = True):
    """:func:`muted` on standard output only (V-HACD, merged links)."""
    return muted((1,), enabled)


def import_pybullet_quietly() -> None:
    """Import PyBullet without its build banner (stdout and stderr muted meanwhile)."""
    if "pybullet" in sys.modules:
        return
    with muted((1, 2)), contextlib.suppress(ImportError):
        import pybullet  # noqa: F401


def quiet_worker() -> None:
    """Initialiser of a worker process: PyBullet imported quietly, then the worker's
    standard output sent to /dev/null for good (its stderr stays, for logging)."""
    import_pybullet_quietly()
    with contextlib.suppress(OSError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
