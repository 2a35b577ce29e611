"""Primitives model and planner speed (issue 21: fit <= 2 min, plan <= 0.5 s per object).

    python benchmarks/bench_primitives.py [--subjects 30] [--repeats 3] [--objects N]
        [--skip-fit] [--placement search|rule|both] [--one-pass]

1. Fit: the shipped model's recipe (``handsim primitives fit``, task set "seed": 30
   subjects x 44 tasks x 3 repetitions = 3,960 movements). Timed apart: the shape
   descriptors of the 44 catalogue objects, generating the movements (synthetic,
   100 Hz, low-pass, cut and resampled), and fitting on the trajectory set (PCA, a
   BIC-chosen GMM and its GMR per task, the GPs per category). Median over
   ``--repeats`` runs (the descriptors are computed once: they are cached).
2. Plan: ``planners.get("primitives", placement=...).plan(hand, obj, 1, seed=0)`` on
   every catalogue object (or the first ``--objects``), after one warm-up plan (model
   load), for the searched placement (the default; ``--one-pass``: also without its
   fallback passes), the category rule or both; median
   and max of the per-object wall time, and the share of it in each stage
   (prediction; the placement search, or the best candidate's approach and closing).

Runs on one core with BLAS threads pinned to 1 (run it under ``taskset -c 1``).
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _fit(args) -> None:
    from planners.primitives.model import (
        fit_model,
        protocol_generator,
        protocol_tasks,
        synthetic_set,
    )

    t0 = time.perf_counter()
    tasks = protocol_tasks("seed")
    print(f"shape descriptors of {len(tasks)} objects: {time.perf_counter() - t0:.1f} s")
    gen_t, fit_t = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        ts = synthetic_set(protocol_generator("seed", args.subjects, 0))
        t1 = time.perf_counter()
        model = fit_model(ts, tasks, 4, None, seed=0)
        t2 = time.perf_counter()
        gen_t.append(t1 - t0)
        fit_t.append(t2 - t1)
    print(
        f"generate {ts.n} movements: median {statistics.median(gen_t):.1f} s "
        f"(runs {', '.join(f'{t:.1f}' for t in gen_t)})"
    )
    print(
        f"fit {len(model.tasks)} tasks on them: median {statistics.median(fit_t):.1f} s "
        f"(runs {', '.join(f'{t:.1f}' for t in fit_t)}); "
        f"4 primitives {100 * model.primitives.explained:.1f} %"
    )


def _plan(args, placement: str, fallback: bool = True) -> None:
    import planners
    from handsim.hand import load_hand
    from handsim.objects import catalogue_specs, load

    hand = load_hand("hand15")
    specs = catalogue_specs()[: args.objects] if args.objects else catalogue_specs()
    planner = planners.get("primitives", placement=placement, fallback=fallback)
    planner.plan(hand, load(specs[0]), 1, seed=0)  # warm-up: model load, solver compile
    times, stages, found = [], [], 0
    for spec in specs:
        obj = load(spec)
        t0 = time.perf_counter()
        result = planner.plan(hand, obj, 1, seed=0)
        times.append(time.perf_counter() - t0)
        found += len(result) > 0
        if len(result):
            stages.append([result[0].stage_times[s] for s in ("pre_grasp", "contact")])
    share = np.median(np.array(stages) / np.array(times)[: len(stages), None], axis=0)
    second = "placement search" if placement == "search" else "best candidate's closing"
    passes = ", one pass" if placement == "search" and not fallback else ""
    print(
        f"plan 1 grasp ({placement} placement{passes}) on {len(specs)} objects ({found} with a "
        f"grasp): median {statistics.median(times):.2f} s, max {max(times):.2f} s per "
        f"object; median share: prediction {100 * share[0]:.0f} %, {second} "
        f"{100 * share[1]:.0f} %"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--objects", type=int, default=0, help="first N catalogue objects")
    ap.add_argument("--skip-fit", action="store_true")
    ap.add_argument("--placement", choices=("search", "rule", "both"), default="both")
    ap.add_argument(
        "--one-pass", action="store_true", help="also the searched placement without fallback"
    )
    args = ap.parse_args()
    from handsim.bench.manifest import machine

    print(
        f"# bench_primitives on {machine()['cpu']}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    if not args.skip_fit:
        _fit(args)
    for placement in ("search", "rule") if args.placement == "both" else (args.placement,):
        _plan(args, placement)
        if placement == "search" and args.one_pass:
            _plan(args, placement, fallback=False)


if __name__ == "__main__":
    main()
