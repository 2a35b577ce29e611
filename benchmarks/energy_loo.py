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

Groups: by default one, ``pooled`` (every record, whatever its grasp type). With
``--by-type`` the paper's setting: one group per grasp type (``grasp_type`` of the
records, planners.energy.references; types with one object have nothing to train on
and are left to ``mixed``), trained and tested within the type (the planner is told
the type: it gets that type's model), plus ``mixed``, leave-one-object-out over
all types combined (a held-out object's references are its grasps of every type).
``--held-only`` keeps the records whose grasp held in physics (``source.held``).

Writes (every row has its ``group``)

* ``loo_curve.csv``: threshold_mm (0–25) and, per error above, the fraction of the key
  points of all folds of the group within it (``fraction_within_first``,
  ``_nearest``, ``_nearest_symmetric``); a fold without a grasp counts all its 7 key
  points as beyond every threshold;
* ``loo_objects.csv``: per fold, its symmetry, train and plan times, mean errors,
  contacts, force closure, ε;
* ``loo_reference_agreement.csv``: the same fractions for the references against one
  another (each reference of an object with several against the nearest other one,
  as is and up to symmetry): how consistent the references are, the score of a
  planner that returned another grasp of the object from the same source
  (``--references-only`` writes only this file);
* ``loo_summary.csv``: per group, folds, references, and the 10 / 25 mm fractions of
  the planner (nearest up to symmetry) beside the references' agreement;
* ``loo_curve.png``: the Fig. 7-style curves (nearest up to symmetry, one per group).

    python benchmarks/energy_loo.py planners/data/energy_default_grasps.jsonl \\
        --out loo_out --max-folds 10 --trees 30
    python benchmarks/energy_loo.py planners/data/energy_type_references.jsonl \\
        --by-type --held-only --out loo_types --workers 2
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from handsim.objects.symmetry import detect_symmetry, keypoint_errors, reference_agreement

THRESHOLDS = np.arange(0, 26)
ERRORS = ("first", "nearest", "nearest_symmetric")
#: Surface samples and geodesic graphs of the objects trained on, per process.
_CACHE: dict = {}

CURVE_LABELS = {
    "first": "first reference",
    "nearest": "nearest reference",
    "nearest_symmetric": "nearest reference up to object symmetry",
}


def fractions(e: np.ndarray, thresholds=THRESHOLDS) -> list[float]:
    """Fraction of the distances (m) within each threshold (mm); inf (no grasp) is
    beyond every threshold; an empty array gives NaN."""
    return [float((e <= t * 1e-3).mean()) if e.size else float("nan") for t in thresholds]


def write_curves(path: Path, groups: dict[str, dict[str, np.ndarray]]) -> None:
    """``group, threshold_mm, fraction_within_<name>...`` rows.

    groups : group -> (name -> (n, 7) distances, m).
    """
    names = list(next(iter(groups.values())))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["group", "threshold_mm", *(f"fraction_within_{n}" for n in names)])
        for group, curves in groups.items():
            fr = {n: fractions(curves[n]) for n in names}
            for i, t in enumerate(THRESHOLDS):
                w.writerow([group, int(t), *(round(fr[n][i], 4) for n in names)])


def make_groups(records, by_type: bool) -> dict[str, list]:
    """group name -> its records: ``pooled``, or one per grasp type plus ``mixed``."""
    if not by_type:
        return {"pooled": records}
    from planners.energy.references import by_type as group_by_type

    groups = {}
    for g, recs in group_by_type(records).items():
        if len({r.object_key for r in recs}) < 2:  # nothing to train on when it is held out
            print(f"type {g}: one object only, in 'mixed' alone", file=sys.stderr)
            continue
        groups[f"type {g}"] = recs
    return groups | {"mixed": records}


def run_fold(group: str, records, key: str, trees: int, samples, seed: int, params: dict):
    """Train on ``records`` without ``key``, plan ``key``, measure: (row, errors)."""
    from handsim.hand import load_hand
    from planners.energy import EnergyPlanner, train_model

    hand = load_hand("hand15")
    train = [r for r in records if r.object_key != key]
    refs = [r for r in records if r.object_key == key]
    obj = refs[0].load_object()
    symmetry = detect_symmetry(obj.mesh)
    row = {"group": group, "object": key, "n_train_grasps": len(train)}
    row |= {"n_reference_grasps": len(refs), "symmetry": symmetry.describe()}
    if not train:
        row["status"] = "no_training_grasps"
        return row, {n: np.full(7, np.inf) for n in ERRORS}
    t0 = time.perf_counter()
    model = train_model(train, n_trees=trees, n_samples=samples, seed=seed, cache=_CACHE)
    row["train_time_s"] = round(time.perf_counter() - t0, 2)
    planner = EnergyPlanner(model=model, **params)
    t0 = time.perf_counter()
    grasps = planner.plan(hand, obj, 1, seed=seed)
    row["plan_time_s"] = round(time.perf_counter() - t0, 2)
    if not grasps:  # no grasp: every key point counts as beyond every threshold
        row |= {"status": "no_grasp", "reason": grasps.reason}
        return row, {n: np.full(7, np.inf) for n in ERRORS}
    g = grasps[0]
    errors = dict(
        zip(ERRORS, keypoint_errors(hand, g.q, g.object_from_palm, refs, symmetry), strict=True)
    )
    row["status"] = "ok"
    row |= {f"mean_error_{n}_mm": round(float(e.mean()) * 1e3, 1) for n, e in errors.items()}
    row |= {"n_contacts": g.contacts.n, "force_closure": bool(g.metrics.force_closure)}
    row["epsilon_l1"] = round(float(g.metrics.epsilon_l1 or 0.0), 4)
    return row, errors


def agreement(groups: dict[str, list]) -> dict[str, dict[str, np.ndarray]]:
    """Per group, the references of each object against the nearest other one."""
    from handsim.hand import load_hand

    hand = load_hand("hand15")
    symmetries: dict[str, object] = {}
    out = {}
    for group, records in groups.items():
        plain, sym = [np.zeros((0, 7))], [np.zeros((0, 7))]
        for key in dict.fromkeys(r.object_key for r in records):
            refs = [r for r in records if r.object_key == key]
            if key not in symmetries:
                symmetries[key] = detect_symmetry(refs[0].load_object().mesh)
            a, a_sym = reference_agreement(hand, refs, symmetries[key])
            plain.append(a)
            sym.append(a_sym)
        out[group] = {"nearest_other": np.vstack(plain), "nearest_other_symmetric": np.vstack(sym)}
    return out


def run_folds(tasks, args, params, workers: int) -> list:
    """(row, errors) of every (group, records, key) task, in task order; each row is
    printed as its fold ends."""
    from handsim.pool import run_ordered

    fold_args = (args.trees, args.samples, args.seed, params)
    jobs = {i: (*t, *fold_args) for i, t in enumerate(tasks)}

    def show(_, result) -> None:
        print(result[0], file=sys.stderr, flush=True)

    return list(run_ordered(run_fold, jobs, workers, ("planners.energy",), None, show).values())


def plot(path: Path, curves: dict[str, dict[str, np.ndarray]], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    if len(curves) == 1:
        for name, e in next(iter(curves.values())).items():
            ax.plot(THRESHOLDS, fractions(e), label=CURVE_LABELS[name])
    else:
        for group, c in curves.items():
            style = "k--" if group == "mixed" else "-"
            label = group
            if group.startswith("type "):
                from handsim.motion.taxonomy import grasp_name

                label = f"{group} ({grasp_name(int(group[5:]))})"
            ax.plot(THRESHOLDS, fractions(c["nearest_symmetric"]), style, label=label)
    ax.set_xlabel("distance threshold (mm)")
    ax.set_ylabel("fraction of key points")
    ax.set_ylim(0, 1)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def summary_rows(curves, agree, rows) -> list[dict]:
    out = []
    for group, c in curves.items():
        planned, refs = (
            fractions(c["nearest_symmetric"]),
            fractions(agree[group]["nearest_other_symmetric"]),
        )
        folds = [r for r in rows if r["group"] == group]
        out.append(
            {
                "group": group,
                "folds": len(folds),
                "folds_with_grasp": sum(r["status"] == "ok" for r in folds),
                "references": sum(r["n_reference_grasps"] for r in folds),
                "within_10mm_symmetric": round(planned[10], 4),
                "within_25mm_symmetric": round(planned[25], 4),
                "within_10mm_nearest": round(fractions(c["nearest"])[10], 4),
                "references_within_10mm_symmetric": round(refs[10], 4),
                "references_within_25mm_symmetric": round(refs[25], 4),
            }
        )
    return out


def write_rows(path: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("data", nargs="+", help="annotated grasps (.jsonl)")
    ap.add_argument("--out", default="loo_out")
    ap.add_argument("--max-folds", type=int, default=None, help="first N objects per group only")
    ap.add_argument("--trees", type=int, default=30)
    ap.add_argument("--samples", type=int, default=None, help="surface samples per shape")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--by-type", action="store_true", help="within grasp type, plus 'mixed'")
    ap.add_argument("--held-only", action="store_true", help="records that held in physics")
    ap.add_argument("--no-mixed", action="store_true", help="with --by-type: no 'mixed' group")
    ap.add_argument("--workers", type=int, default=1, help="folds in parallel processes")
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

    from planners.dataset import read_jsonl
    from planners.energy.references import held_only

    records = [r for path in args.data for r in read_jsonl(path)]
    if args.held_only:
        records = held_only(records)
    groups = make_groups(records, args.by_type)
    if args.no_mixed:
        groups.pop("mixed", None)
    params = {}
    for item in args.param:
        k, v = item.split("=", 1)
        params[k] = float(v) if "." in v or "e" in v else int(v)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    agree = agreement(groups)
    write_curves(out / "loo_reference_agreement.csv", agree)
    if args.references_only:
        print(f"wrote {out}/loo_reference_agreement.csv")
        return 0
    tasks = []
    for group, recs in groups.items():
        keys = list(dict.fromkeys(r.object_key for r in recs))[: args.max_folds]
        tasks += [(group, recs, key) for key in keys]
    rows, errors = [], {g: {n: [] for n in ERRORS} for g in groups}
    for row, errs in run_folds(tasks, args, params, args.workers):
        rows.append(row)
        for n in ERRORS:
            errors[row["group"]][n].append(errs[n])
    curves = {g: {n: np.array(e).reshape(-1, 7) for n, e in c.items()} for g, c in errors.items()}
    write_curves(out / "loo_curve.csv", curves)
    write_rows(out / "loo_objects.csv", rows)
    summary = summary_rows(curves, agree, rows)
    write_rows(out / "loo_summary.csv", summary)
    plot(out / "loo_curve.png", curves, f"energy planner leave-one-out ({len(tasks)} folds)")
    for s in summary:
        print(s)
    print(f"wrote {out}/loo_curve.csv, loo_objects.csv, loo_summary.csv, loo_curve.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
