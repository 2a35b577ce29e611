"""Energy planner runtime and quality per object (one core).

    python benchmarks/bench_energy.py [--objects SPECS] [--out bench_energy.csv]

Plans each object once with the default model and parameters and reports the time per
stage, contacts, force closure and ε; ``--validate`` adds the physics check (slow).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

DEFAULT_OBJECTS = (
    "ycb:005_tomato_soup_can;ycb:025_mug;ycb:006_mustard_bottle;ycb:055_baseball;"
    "ycb:004_sugar_box;ycb:011_banana;ycb:062_dice;ycb:048_hammer"
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--objects", default=DEFAULT_OBJECTS, help="';'-separated specs")
    ap.add_argument("--grasps", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--validate", action="store_true")
    ap.add_argument("--out", default="bench_energy.csv")
    args = ap.parse_args(argv)

    from handsim.hand import load_hand
    from planners.dataset import load_object
    from planners.energy import EnergyPlanner

    hand = load_hand("hand15")
    rows = []
    for spec in [s for s in args.objects.split(";") if s.strip()]:
        obj = load_object(spec.strip())
        planner = EnergyPlanner()
        t0 = time.perf_counter()
        grasps = planner.plan(hand, obj, args.grasps, seed=args.seed)
        wall = time.perf_counter() - t0
        row = {
            "object": spec,
            "time_s": round(wall, 2),
            "n_grasps": len(grasps),
            "reason": planner.reason_,
        }
        if grasps:
            g = grasps[0]
            row |= {f"{k}_s": round(v, 2) for k, v in g.stage_times.items()}
            row |= {
                "n_contacts": g.contacts.n,
                "force_closure": bool(g.metrics.force_closure),
                "epsilon_l1": round(float(g.metrics.epsilon_l1 or 0.0), 4),
                "energy": round(g.trace[-1].scores["energy"], 1),
            }
            if args.validate:
                from handsim.sim.validate import validate

                res = validate(hand, obj, g, protocol="disturb")
                row["physics_success"] = bool(res.success)
        rows.append(row)
        print(row, file=sys.stderr, flush=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(args.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
