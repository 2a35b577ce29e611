"""Leave-one-out evaluation of the energy planner (seed 004, Fig. 7).

For each object of an annotated-grasp dataset: train on the grasps of all other
objects, plan the held-out object (one grasp), and measure the distances between the
7 key points of the predicted grasp and those of the object's reference grasps (the
dataset's grasps of that object). Three errors, each (7,) distances in metres:

* ``first``: to the dataset's first grasp of the object;
* ``nearest``: to the reference grasp with the smallest mean key-point distance;
* ``nearest_symmetric``: as ``nearest``, but each reference may first be moved by a
  rotational symmetry of the object (about its centre of mass), so that a prediction
  that is a reference turned about a can's axis, or a box flipped end over end,
  counts as that reference. Symmetries come from the mesh
  (:func:`handsim.objects.symmetry.detect_symmetry`):
  continuous ones ("radial": every turn about an axis; "spherical": every rotation)
  and discrete ones (half turns about the principal and bounding-box axes, quarter
  turns about an axis with two equal extents, and their products). Only proper rotations: a mirrored
  grasp would need the other hand.

Writes

* ``loo_curve.csv``: threshold_mm (0–25) and, per error above, the fraction of the key
  points of all folds within it (``fraction_within_first``, ``_nearest``,
  ``_nearest_symmetric``); a fold without a grasp counts all its 7 key points as
  beyond every threshold;
* ``loo_objects.csv``: per object, its symmetry, train and plan times, mean errors,
  contacts, force closure, ε, the mean agreement of its references up to symmetry;
* ``loo_reference_agreement.csv``: the same fractions for the references against one
  another (each reference of an object with several against the nearest other one,
  as is and up to symmetry): how consistent the references are, the score of a
  planner that returned another grasp of the object from the same source
  (``--references-only`` writes only this file);
* ``loo_curve.png``: the Fig. 7-style curves.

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

from handsim.objects.symmetry import detect_symmetry, keypoint_errors, reference_agreement


def write_curves(path: Path, thresholds: np.ndarray, curves: dict[str, np.ndarray]) -> dict:
    """Write ``threshold_mm, fraction_within_<name>...`` rows; returns the fractions.

    curves : name -> (n, 7) distances (m); inf (no grasp) counts as beyond every
    threshold; an empty array gives NaN.
    """
    fractions = {
        name: [float((e <= t * 1e-3).mean()) if e.size else float("nan") for t in thresholds]
        for name, e in curves.items()
    }
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["threshold_mm", *(f"fraction_within_{name}" for name in curves)])
        for i, t in enumerate(thresholds):
            w.writerow([int(t), *(round(fractions[name][i], 4) for name in curves)])
    return fractions


CURVE_LABELS = {
    "first": "first reference",
    "nearest": "nearest reference",
    "nearest_symmetric": "nearest reference up to object symmetry",
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("data", nargs="+", help="annotated grasps (.jsonl)")
    ap.add_argument("--out", default="loo_out")
    ap.add_argument("--max-folds", type=int, default=None, help="first N objects only")
    ap.add_argument("--trees", type=int, default=30)
    ap.add_argument("--samples", type=int, default=None, help="surface samples per shape")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--references-only",
        action="store_true",
        help="only write loo_reference_agreement.csv (no training or planning)",
    )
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
    first_all, near_all, sym_all, rows = [], [], [], []
    agree, agree_sym = [], []
    for key in objects:
        train = [r for r in records if r.object_key != key]
        refs = [r for r in records if r.object_key == key]
        obj = load_object(refs[0].object, refs[0].mesh)
        symmetry = detect_symmetry(obj.mesh)
        a, a_sym = reference_agreement(hand, refs, symmetry)
        agree.append(a)
        agree_sym.append(a_sym)
        if args.references_only:
            continue
        t0 = time.perf_counter()
        model = train_model(
            train, n_trees=args.trees, n_samples=args.samples, seed=args.seed, cache=cache
        )
        train_s = time.perf_counter() - t0
        planner = EnergyPlanner(model=model, **params)
        t0 = time.perf_counter()
        grasps = planner.plan(hand, obj, 1, seed=args.seed)
        plan_s = time.perf_counter() - t0
        row = {
            "object": key,
            "n_train_grasps": len(train),
            "n_reference_grasps": len(refs),
            "symmetry": symmetry.describe(),
            "train_time_s": round(train_s, 2),
            "plan_time_s": round(plan_s, 2),
        }
        if grasps:
            g = grasps[0]
            e_first, e_near, e_sym = keypoint_errors(hand, g.q, g.world_from_palm, refs, symmetry)
            first_all.append(e_first)
            near_all.append(e_near)
            sym_all.append(e_sym)
            row |= {
                "status": "ok",
                "mean_error_first_mm": round(float(e_first.mean()) * 1e3, 1),
                "mean_error_nearest_mm": round(float(e_near.mean()) * 1e3, 1),
                "mean_error_nearest_symmetric_mm": round(float(e_sym.mean()) * 1e3, 1),
                "n_contacts": g.contacts.n,
                "force_closure": bool(g.metrics.force_closure),
                "epsilon_l1": round(float(g.metrics.epsilon_l1 or 0.0), 4),
            }
        else:
            # no grasp: every key point counts as beyond every threshold
            first_all.append(np.full(7, np.inf))
            near_all.append(np.full(7, np.inf))
            sym_all.append(np.full(7, np.inf))
            row |= {"status": "no_grasp", "reason": planner.reason_}
        if len(refs) > 1:
            row["reference_agreement_symmetric_mm"] = round(float(a_sym.mean()) * 1e3, 1)
        rows.append(row)
        print(row, file=sys.stderr, flush=True)
    write_curves(
        out / "loo_reference_agreement.csv",
        thresholds,
        {"nearest_other": np.vstack(agree), "nearest_other_symmetric": np.vstack(agree_sym)},
    )
    if args.references_only:
        print(f"wrote {out}/loo_reference_agreement.csv")
        return 0
    curves = {
        "first": np.array(first_all),
        "nearest": np.array(near_all),
        "nearest_symmetric": np.array(sym_all),
    }
    fractions = write_curves(out / "loo_curve.csv", thresholds, curves)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "loo_objects.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for name, frac in fractions.items():
        ax.plot(thresholds, frac, label=CURVE_LABELS[name])
    ax.set_xlabel("distance threshold (mm)")
    ax.set_ylabel("fraction of key points")
    ax.set_ylim(0, 1)
    ax.set_title(f"energy planner leave-one-out ({len(objects)} objects)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "loo_curve.png", dpi=120)
    print(f"wrote {out}/loo_curve.csv, loo_objects.csv, loo_reference_agreement.csv, loo_curve.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
