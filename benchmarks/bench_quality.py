"""Speed of the grasp-quality metrics (not a test): prints median times per grasp.

    python benchmarks/bench_quality.py [--grasps 200] [--workers N] [--clock cpu]

Random force-closure grasps on a 5 cm sphere (4, 5, 6 contacts, 8 cone edges, hard
fingers unless --model soft). Targets of issue 8: force closure <= 1 ms, epsilon +
volume <= 2 ms, exact-cone epsilon and grip force <= 20 ms after the first compile.
``--clock cpu`` times with this process's CPU time instead of wall time: on a machine
shared with other jobs (load average above the core count) wall times grow with the
load, CPU times much less. The header gives the load average at the start.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from handsim import quality as Q
from handsim.contacts import Contacts

O = np.zeros(3)
L = 0.05


def random_fc_grasps(rng: np.random.Generator, n: int, count: int, model: str) -> list[Contacts]:
    out = []
    while len(out) < count:
        P = rng.normal(size=(n, 3))
        P = P / np.linalg.norm(P, axis=1)[:, None] * 0.05
        N = -P / 0.05 + 0.3 * rng.normal(size=(n, 3))
        c = Contacts(P, N, mu=0.6, model=model)
        if Q.force_closure(c, O, L).force_closure:
            out.append(c)
    return out


def median_ms(fn, items, clock=time.perf_counter) -> float:
    times = []
    for it in items:
        t0 = clock()
        fn(it)
        times.append(clock() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grasps", type=int, default=200)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--model", choices=("hard", "soft"), default="hard")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = ap.parse_args()
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    rng = np.random.default_rng(0)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(
        f"# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"solver {Q.SOLVER}, {args.grasps} grasps, {args.model} fingers, 8 edges, "
        f"{args.clock} clock, load average {load}"
    )
    print(
        f"{'contacts':>8} {'fc_ms':>8} {'eps+vol_ms':>10} {'eps_soc_ms':>10} "
        f"{'grip_ms':>8} {'compile_ms':>10}"
    )
    for n in (4, 5, 6):
        grasps = random_fc_grasps(rng, n, args.grasps, args.model)
        t0 = time.perf_counter()
        Q.epsilon_soc(grasps[0], O, L)
        Q.min_grip_force(grasps[0], O, L)
        compile_ms = 1e3 * (time.perf_counter() - t0)
        few = grasps[: max(20, args.grasps // 4)]
        fc = median_ms(lambda c: Q.force_closure(c, O, L), grasps, clock)
        hull = median_ms(lambda c: Q.hull_metrics(Q.primitive_wrenches(c, O, L)), grasps, clock)
        soc = median_ms(lambda c: Q.epsilon_soc(c, O, L), few, clock)
        grip = median_ms(lambda c: Q.min_grip_force(c, O, L), few, clock)
        print(f"{n:>8} {fc:>8.3f} {hull:>10.3f} {soc:>10.2f} {grip:>8.2f} {compile_ms:>10.0f}")

    grasps = random_fc_grasps(rng, 5, max(40, args.grasps // 2), args.model)
    jobs = [{"contacts": c, "centre": O, "characteristic_length": L, "mass": 0.1} for c in grasps]
    t0 = time.perf_counter()
    Q.evaluate_batch(jobs, workers=1)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    Q.evaluate_batch(jobs, workers=args.workers)
    pooled = time.perf_counter() - t0
    print(f"# evaluate_batch, {len(jobs)} grasps x 5 contacts, all metrics but synergy/kinematic:")
    print(
        f"#   serial {1e3 * serial / len(jobs):.1f} ms/grasp (compiled), "
        f"{args.workers} workers {1e3 * pooled / len(jobs):.1f} ms/grasp (incl. pool start "
        f"and per-worker compile)"
    )


if __name__ == "__main__":
    main()
