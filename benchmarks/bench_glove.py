"""Wall time of one slip-policy trial (target: <= 2 s on one core; issue 22).

A trial is approach, close, grip, lift 15 cm, hold, shake (docs/glove.md): 936 steps of
1/240 s with the hand on the object. Run pinned to one core and note the load::

    taskset -c 1 python benchmarks/bench_glove.py [--repeats 3] [--objects jar,ball]

Prints one row per object (median over repeats and the object's trial seeds) and the
overall median; writes benchmarks/results/glove/trial_time.csv with --save.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from handsim import load_hand
from handsim.glove.placements import load_grasps
from handsim.glove.slip import SlipPolicy, run_trial, trial_plan
from handsim.objects import load


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--trials", type=int, default=3, help="trial seeds per object")
    ap.add_argument("--objects", default=None, help="comma-separated roles or specs")
    ap.add_argument("--save", action="store_true")
    args = ap.parse_args()
    hand = load_hand("hand15")
    _, objects = load_grasps()
    if args.objects:
        wanted = set(args.objects.split(","))
        objects = [o for o in objects if o.role in wanted or o.spec in wanted]
    policy = SlipPolicy()
    rows = []
    load1 = os.getloadavg()[0]
    for obj, grasp, seed in trial_plan(objects, args.trials):
        body = load(obj.spec)
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            r = run_trial(hand, body, grasp, policy, seed=seed)
            rows.append((obj.role, time.perf_counter() - t0, r.sim_steps, r.success))
    print(f"load average at start: {load1:.2f}")
    print("object        median_wall_s  steps  steps_per_s")
    for role in dict.fromkeys(r[0] for r in rows):
        t = [r[1] for r in rows if r[0] == role]
        steps = rows[[r[0] for r in rows].index(role)][2]
        med = statistics.median(t)
        print(f"{role:13s} {med:13.2f} {steps:6d} {steps / med:12.0f}")
    overall = statistics.median(r[1] for r in rows)
    print(f"all           {overall:13.2f}  (n = {len(rows)}, target <= 2 s)")
    if args.save:
        from pathlib import Path

        out = Path("benchmarks/results/glove/trial_time.csv")
        out.parent.mkdir(parents=True, exist_ok=True)
        lines = ["object,wall_time_s,sim_steps,success"]
        lines += [f"{a},{b:.3f},{c},{int(d)}" for a, b, c, d in rows]
        out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
