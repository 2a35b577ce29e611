"""Throughput of the whole machine: force-closure grasps per second, and physics-
validated grasps per second, over the catalogue.

    python benchmarks/bench_throughput.py [--workers 2] [--grasps 5] [--seed 0]
        [--objects ...] [--no-physics] [--profile ycb:025_mug] [--out rows.csv]

``--workers`` processes plan every catalogue object with the default synergy planner
(``--grasps`` per object) and then validate every returned grasp with the default
(strict) ``disturb`` verdict. Counted:

* force-closure grasps with exact penetration ≤ 1 mm (``Grasp.penetration``, from
  ``handsim.penetration``) per second of wall time for planning the catalogue;
* validated grasps (the strict verdict holds) per second of wall time for planning
  and validating.

Wall time of the whole run, because the figure is the machine's; each row also has
its process's CPU time, and the CPU rates are printed too: grasps per CPU second times
``--workers``, the machine's figure when its cores are not shared with other work.
``--profile SPEC`` instead prints the cProfile (CPU clock) of
one plan call, the top functions by own time. Issue 17's goals on 2 cores: ≥ 50
force-closure grasps/s and ≥ 5 validated grasps/s.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import time  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.pool import process_pool  # noqa: E402

FIELDS = ("object", "grasps", "fc", "held", "plan_cpu_s", "sim_cpu_s")


def _object_job(job: tuple[str, int, int, bool]) -> dict:
    spec, n, seed, physics = job
    from handsim.hand import load_hand
    from handsim.objects import load
    from handsim.sim.validate import validate
    from planners.base import get

    hand = load_hand("hand15")
    obj = load(spec)
    t0 = time.process_time()
    grasps = list(get("synergy").plan(hand, obj, n, seed))
    plan_cpu = time.process_time() - t0
    fc = [
        g
        for g in grasps
        if g.metrics.force_closure and g.penetration is not None and g.penetration <= 1e-3
    ]
    held = 0
    t1 = time.process_time()
    if physics:
        held = sum(validate(hand, obj, g).success for g in grasps)
    return {
        "object": spec.removeprefix("ycb:"),
        "grasps": len(grasps),
        "fc": len(fc),
        "held": held,
        "plan_cpu_s": round(plan_cpu, 3),
        "sim_cpu_s": round(time.process_time() - t1, 3),
    }


def throughput(specs, n: int, seed: int, workers: int, physics: bool = True):
    """(rows, wall seconds of planning, wall seconds of everything)."""
    t0 = time.perf_counter()
    with process_pool(workers) as pool:
        rows = list(pool.map(_object_job, [(s, n, seed, False) for s in specs]))
    plan_wall = time.perf_counter() - t0
    if not physics:
        return rows, plan_wall, plan_wall
    t0 = time.perf_counter()
    with process_pool(workers) as pool:
        rows = list(pool.map(_object_job, [(s, n, seed, True) for s in specs]))
    return rows, plan_wall, time.perf_counter() - t0


def profile(spec: str, n: int, seed: int, top: int = 25) -> None:
    import cProfile
    import pstats

    from handsim.hand import load_hand
    from handsim.objects import load
    from planners.base import get

    hand = load_hand("hand15")
    obj = load(spec)
    get("synergy").plan(hand, obj, 1, seed)  # warm caches (SDF grid, compiled problems)
    prof = cProfile.Profile(time.process_time)
    prof.enable()
    get("synergy").plan(hand, obj, n, seed)
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grasps", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", nargs="*", default=None)
    ap.add_argument("--no-physics", action="store_true")
    ap.add_argument("--profile", default=None, metavar="SPEC")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if args.profile:
        profile(args.profile, args.grasps, args.seed)
        return
    from handsim.objects import catalogue_specs

    specs = args.objects or catalogue_specs()
    rows, plan_wall, wall = throughput(
        specs, args.grasps, args.seed, args.workers, not args.no_physics
    )
    fc = sum(r["fc"] for r in rows)
    held = sum(r["held"] for r in rows)
    print(f"# {len(specs)} objects, {args.grasps} grasps asked each, {args.workers} workers")
    print(
        f"force-closure grasps with exact penetration <= 1 mm: {fc} in {plan_wall:.1f} s "
        f"wall = {fc / plan_wall:.2f} /s"
    )
    plan_cpu = sum(r["plan_cpu_s"] for r in rows)
    print(
        f"  by CPU time: {fc} in {plan_cpu:.1f} s CPU = {args.workers * fc / plan_cpu:.2f} /s "
        f"on {args.workers} unshared cores"
    )
    if not args.no_physics:
        print(
            f"validated (strict verdict held): {held} of {sum(r['grasps'] for r in rows)} "
            f"in {wall:.1f} s wall (planning and validation) = {held / wall:.3f} /s"
        )
        cpu = plan_cpu + sum(r["sim_cpu_s"] for r in rows)
        print(
            f"  by CPU time: {held} in {cpu:.1f} s CPU = {args.workers * held / cpu:.3f} /s "
            f"on {args.workers} unshared cores"
        )
    if args.out:
        with open(args.out, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
