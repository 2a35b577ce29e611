"""Leave-one-out evaluation of the energy planner (seed 004, Fig. 7).

For each object of an annotated-grasp dataset: train on the grasps of all other
objects, plan the held-out object, and measure the distances between the 7 key points
of the predicted grasp and those of the reference grasps of that object (the
dataset's first grasp of the object, and the nearest one). Writes

* ``loo_curve.csv``: threshold_mm (0–25), fraction of key points within it
  (reference = first grasp, and = nearest grasp);
* ``loo_objects.csv``: per object, plan time, errors, contacts, force closure, ε;
* ``loo_curve.png``: the Fig. 7-style curve.

    python benchmarks/energy_loo.py planners/data/energy_default_grasps.jsonl \\
        --out loo_out --max-folds 10 --trees 30
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np


def keypoint_errors(hand, grasp_q, grasp_t, refs) -> tuple[np.ndarray, np.ndarray]:
    """(7,) distances to the first reference and (7,) to the nearest (by mean)."""
    kp, _ = hand.keypoints(grasp_q, grasp_t)
    errs = []
    for r in refs:
        kr, _ = hand.keypoints(r.q, r.world_from_palm)
        errs.append(np.linalg.norm(kp - kr, axis=1))
    errs = np.array(errs)
    return errs[0], errs[int(np.argmin(errs.mean(axis=1)))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("data", nargs="+", help="annotated grasps (.jsonl)")
    ap.add_argument("--out", default="loo_out")
    ap.add_argument("--max-folds", type=int, default=None, help="first N objects only")
    ap.add_argument("--trees", type=int, default=30)
    ap.add_argument("--samples", type=int, default=None, help="surface samples per shape")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="EnergyPlanner parameter (repeatable)",
    )
    args = ap.parse_args(argv)

    from handsim.hand import load_hand
    from planners.dataset import load_object, read_jsonl
    from planners.energy import EnergyPlanner, train_model

    hand = load_hand("hand15")
    records = [r for path in args.data for r in read_jsonl(path)]
    objects = list(dict.fromkeys(r.object_key for r in records))
    if args.max_folds:
        objects = objects[: args.max_folds]
    params = {}
    for item in args.param:
        k, v = item.split("=", 1)
        params[k] = float(v) if "." in v or "e" in v else int(v)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cache: dict = {}
    thresholds = np.arange(0, 26)
    first_all, near_all, rows = [], [], []
    for key in objects:
        train = [r for r in records if r.object_key != key]
        refs = [r for r in records if r.object_key == key]
        t0 = time.perf_counter()
        model = train_model(
            train, n_trees=args.trees, n_samples=args.samples, seed=args.seed, cache=cache
        )
        train_s = time.perf_counter() - t0
        obj = load_object(refs[0].object, refs[0].mesh)
        planner = EnergyPlanner(model=model, **params)
        t0 = time.perf_counter()
        grasps = planner.plan(hand, obj, 1, seed=args.seed)
        plan_s = time.perf_counter() - t0
        row = {
            "object": key,
            "n_train_grasps": len(train),
            "n_reference_grasps": len(refs),
            "train_time_s": round(train_s, 2),
            "plan_time_s": round(plan_s, 2),
        }
        if grasps:
            g = grasps[0]
            e_first, e_near = keypoint_errors(hand, g.q, g.world_from_palm, refs)
            first_all.append(e_first)
            near_all.append(e_near)
            row |= {
                "status": "ok",
                "mean_error_first_mm": round(e_first.mean() * 1e3, 1),
                "mean_error_nearest_mm": round(e_near.mean() * 1e3, 1),
                "n_contacts": g.contacts.n,
                "force_closure": bool(g.metrics.force_closure),
                "epsilon_l1": round(float(g.metrics.epsilon_l1 or 0.0), 4),
            }
        else:
            # no grasp: every key point counts as beyond every threshold
            first_all.append(np.full(7, np.inf))
            near_all.append(np.full(7, np.inf))
            row |= {"status": "no_grasp", "reason": planner.reason_}
        rows.append(row)
        print(row, file=sys.stderr, flush=True)
    first_all, near_all = np.array(first_all), np.array(near_all)
    with open(out / "loo_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["threshold_mm", "fraction_within_first", "fraction_within_nearest"])
        for t in thresholds:
            w.writerow(
                [
                    int(t),
                    round(float((first_all <= t * 1e-3).mean()), 4),
                    round(float((near_all <= t * 1e-3).mean()), 4),
                ]
            )
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "loo_objects.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(
        thresholds, [(first_all <= t * 1e-3).mean() for t in thresholds], label="first reference"
    )
    ax.plot(
        thresholds, [(near_all <= t * 1e-3).mean() for t in thresholds], label="nearest reference"
    )
    ax.set_xlabel("distance threshold (mm)")
    ax.set_ylabel("fraction of key points")
    ax.set_ylim(0, 1)
    ax.set_title(f"energy planner leave-one-out ({len(objects)} objects)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "loo_curve.png", dpi=120)
    print(f"wrote {out}/loo_curve.csv, loo_objects.csv, loo_curve.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
