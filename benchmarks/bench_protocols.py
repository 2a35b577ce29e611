"""The lenient and the strict verdict side by side, on the same planned grasps.

    python benchmarks/bench_protocols.py [--planners synergy anneal energy]
        [--objects ...] [--seeds 0] [--grasps 3] [--out rows.csv]

Each planner plans once per object and seed (the quick bench's objects by default);
every returned grasp is validated with ``disturb`` under ``SimConfig.preset("lenient")``
(motion from the closed state, 1 s pushes, no bound on penetration) and under the
default strict setting (motion from the planned pose, 2 s pushes,
penetration during the run ≤ 5 mm). Prints one line per grasp and the top-1 and
any-grasp success of each planner under both. The anneal planner runs the quick
bench's 300 steps.
"""

from __future__ import annotations

import argparse
import csv
import time

import handsim  # noqa: F401  (first: handsim.numerics pins the kernels)
from handsim import pipeline
from handsim.bench.config import DEFAULT
from handsim.hand import load_hand
from handsim.objects import load
from handsim.sim.config import SimConfig
from handsim.sim.validate import validate

PARAMS = {"anneal": {"steps": 300}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--planners", nargs="+", default=["synergy", "anneal", "energy"])
    ap.add_argument("--objects", nargs="+", default=list(DEFAULT["objects"]))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--grasps", type=int, default=3)
    ap.add_argument("--out", default=None, help="also write the rows as CSV")
    args = ap.parse_args()
    hand = load_hand("hand15")
    presets = {"lenient": SimConfig.preset("lenient"), "strict": SimConfig.preset("strict")}
    rows = []
    for name in args.planners:
        planner = pipeline.get(name, **PARAMS.get(name, {}))
        for spec in args.objects:
            obj = load(spec)
            for seed in args.seeds:
                t0 = time.perf_counter()
                result = planner.plan(hand, obj, args.grasps, seed)
                plan_s = time.perf_counter() - t0
                for rank, g in enumerate(result):
                    row = {"planner": name, "object": spec, "seed": seed, "rank": rank}
                    row["penetration_mm"] = round(g.penetration_mm or 0.0, 3)
                    row["plan_time_s"] = round(plan_s, 2)
                    for label, cfg in presets.items():
                        r = validate(hand, obj, g, "disturb", 0, cfg)
                        row[f"{label}_success"] = bool(r.success)
                        row[f"{label}_max_disp_mm"] = round(
                            max(r.displacement_mm.values(), default=0), 1
                        )
                        row[f"{label}_max_rot_deg"] = round(
                            max(r.rotation_deg.values(), default=0), 1
                        )
                        row[f"{label}_reason"] = r.reason
                    rows.append(row)
                    print(
                        f"{name:8s} {spec:26s} s{seed} r{rank} pen {row['penetration_mm']:.2f} mm"
                        f"  lenient {row['lenient_success']!s:5}"
                        f"  strict {row['strict_success']!s:5}"
                        f"  {row['strict_reason']}",
                        flush=True,
                    )
                if not result:
                    print(f"{name:8s} {spec:26s} s{seed} no grasp: {result.reason}", flush=True)
    print()
    for name in args.planners:
        mine = [r for r in rows if r["planner"] == name]
        runs = {(r["object"], r["seed"]) for r in mine}
        n = len(args.objects) * len(args.seeds)
        for label in presets:
            top = sum(r[f"{label}_success"] for r in mine if r["rank"] == 0)
            any_ = sum(
                any(r[f"{label}_success"] for r in mine if (r["object"], r["seed"]) == k)
                for k in runs
            )
            print(f"{name:8s} {label:8s} top-1 {top}/{n}  some grasp {any_}/{n}")
    if args.out and rows:
        with open(args.out, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
