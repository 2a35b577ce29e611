"""The benchmark runner: config → jobs (object × planner × seed) → executor → tables.

>>> from handsim.bench import default_config, run_bench
>>> result = run_bench(default_config(), "bench_out")  # doctest: +SKIP

See docs/bench.md for the config schema and the outputs.
"""

from __future__ import annotations

from handsim.bench.config import BenchConfig, PlannerSpec, default_config, load_config, quick
from handsim.bench.runner import BenchResult, run_bench

__all__ = [
    "BenchConfig",
    "BenchResult",
    "PlannerSpec",
    "default_config",
    "load_config",
    "quick",
    "run_bench",
]
