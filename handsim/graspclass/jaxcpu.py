"""JAX on the CPU with pinned numerics: import JAX from here, never directly.

Like :mod:`handsim.numerics` for BLAS, this sets ``XLA_FLAGS`` before JAX loads
(appending to what the user set, never overriding a flag they chose): one intra-op
thread (``--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``; the
seed's network is tiny and a thread pool only adds scheduling noise) and code
generation for AVX2 at most (``--xla_cpu_max_isa=AVX2``, the kernels every x86-64
CPU of the last decade runs, as ``OPENBLAS_CORETYPE=Haswell``), so the same seed gives
the same network on a machine with AVX-512 and on one without. Set
``HANDSIM_NATIVE_NUMERICS=1`` to keep XLA's defaults. Float32 throughout (JAX's
default on CPU).
"""

from __future__ import annotations

import os
import platform
import sys

from handsim.numerics import OPT_OUT

FLAGS = {
    "--xla_cpu_multi_thread_eigen": "false",
    "intra_op_parallelism_threads": "1",
}
X86_FLAGS = {"--xla_cpu_max_isa": "AVX2"}


def pin_xla() -> dict[str, str]:
    """Add :data:`FLAGS` (and on x86-64 :data:`X86_FLAGS`) to ``XLA_FLAGS`` where the
    user has not set them; returns what was added. No effect once JAX is loaded."""
    if os.environ.get(OPT_OUT) or "jax" in sys.modules:
        return {}
    wanted = dict(FLAGS)
    if platform.machine().lower() in ("x86_64", "amd64"):
        wanted.update(X86_FLAGS)
    current = os.environ.get("XLA_FLAGS", "")
    added = {k: v for k, v in wanted.items() if k not in current}
    if added:
        extra = " ".join(f"{k}={v}" for k, v in added.items())
        os.environ["XLA_FLAGS"] = f"{current} {extra}".strip()
    return added


applied = pin_xla()

import equinox as eqx  # noqa: E402  (after the flags, which XLA reads at load)
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import optax  # noqa: E402

__all__ = ["applied", "eqx", "jax", "jnp", "optax"]
