"""A fair race: the synergy planner and GraspIt!'s annealing, each as it actually runs.

    python benchmarks/bench_race.py [--objects ...] [--seeds 0 1 2]
        [--budgets 300 1000 3000 10000 70000] [--workers 2] [--out race.csv]

For every object and seed, both planners run to completion at several budgets, each
call timed with its own process's CPU clock (``time.process_time``), and the grasps
count only when the call returns them (no credit for states found before the end):

* anneal at ``--budgets`` annealing steps (GraspIt!'s default is 70,000), 5 grasps;
* synergy (default parameters) asked for 1 and for 5 grasps.

A run's ε is the best ``epsilon_l1`` of the force-closure grasps it returned (0 when
none). Per object and seed:

* ``anneal_to_syn``: the CPU time of the cheapest anneal run whose ε reaches the
  synergy planner's (its 5-grasp run), over the CPU time of the cheapest synergy run
  reaching that same ε — how many times longer anneal takes to the synergy planner's
  ε ("never" when no budget reaches it, counted as infinite in the medians);
* ``syn_to_anneal``: the same the other way round, at the best ε any anneal budget
  reached: the cheapest anneal run to it over the cheapest synergy run to it
  ("never" when no synergy run reaches it: counted as 0, anneal infinitely faster).

The summary gives each object's median ratio over the seeds with its range, and the
median over all. Issue 17's goal: ≥ 10× at equal ε on every object. Rows go to
``--out`` (CSV) as they finish; runs spread over ``--workers`` processes.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.pool import process_pool  # noqa: E402

DEFAULT_OBJECTS = (
    "ycb:005_tomato_soup_can",
    "ycb:056_tennis_ball",
    "ycb:009_gelatin_box",
    "ycb:025_mug",
    "ycb:011_banana",
    "ycb:055_baseball",
)
BUDGETS = (300, 1000, 3000, 10000, 70000)
SYNERGY_BUDGETS = (1, 5)  # grasps asked
FIELDS = ("object", "seed", "planner", "budget", "cpu_s", "eps", "n_fc", "n")


def _run(job: tuple[str, int, str, int]) -> dict:
    spec, seed, planner, budget = job
    import numpy as np

    from handsim.hand import load_hand
    from handsim.objects import load
    from planners.base import get

    hand = load_hand("hand15")
    obj = load(spec)
    obj.signed_distance(np.zeros((1, 3)))  # distance structures off the clock
    obj.closest(np.zeros((1, 3)))
    if planner == "anneal":
        p, n = get("anneal", steps=budget), 5
    else:
        p, n = get("synergy"), budget
    t0 = time.process_time()
    grasps = p.plan(hand, obj, n, seed)
    cpu = time.process_time() - t0
    fc = [g.metrics.epsilon_l1 for g in grasps if g.metrics.force_closure]
    eps = max((e for e in fc if np.isfinite(e)), default=0.0)
    return {
        "object": spec.removeprefix("ycb:"),
        "seed": seed,
        "planner": planner,
        "budget": budget,
        "cpu_s": round(cpu, 3),
        "eps": round(float(eps), 6),
        "n_fc": len(fc),
        "n": len(grasps),
    }


def cheapest(runs: list[dict], eps: float) -> float | None:
    """CPU time of the cheapest run whose ε reaches ``eps`` (None: none does)."""
    times = [r["cpu_s"] for r in runs if r["eps"] >= eps - 1e-12 and r["eps"] > 0]
    return min(times) if times else None


def ratios(rows: list[dict]) -> list[dict]:
    """Per object and seed: anneal_to_syn and syn_to_anneal (see the module docstring)."""
    out = []
    keys = sorted({(r["object"], int(r["seed"])) for r in rows})
    for obj, seed in keys:
        mine = [r for r in rows if r["object"] == obj and int(r["seed"]) == seed]
        syn = [r for r in mine if r["planner"] == "synergy"]
        ann = [r for r in mine if r["planner"] == "anneal"]
        top = max(SYNERGY_BUDGETS)
        syn_eps = max((r["eps"] for r in syn if int(r["budget"]) == top), default=0.0)
        ann_eps = max((r["eps"] for r in ann), default=0.0)
        row = {"object": obj, "seed": seed, "syn_eps": syn_eps, "ann_eps": ann_eps}
        if syn_eps > 0:
            t_a, t_s = cheapest(ann, syn_eps), cheapest(syn, syn_eps)
            row["anneal_to_syn"] = math.inf if t_a is None else t_a / t_s
        else:
            row["anneal_to_syn"] = None  # the synergy planner found nothing to race to
        if ann_eps > 0:
            t_a, t_s = cheapest(ann, ann_eps), cheapest(syn, ann_eps)
            row["syn_to_anneal"] = 0.0 if t_s is None else t_a / t_s
        else:
            row["syn_to_anneal"] = math.inf if syn_eps > 0 else None
        out.append(row)
    return out


def fmt(x) -> str:
    if x is None:
        return "–"
    if math.isinf(x):
        return "never"
    if x == 0:
        return "0 (syn never)"
    return f"{x:.1f}"


def summary(rows: list[dict]) -> str:
    """The per-object medians and ranges, and the overall medians (markdown)."""
    per = ratios(rows)
    lines = [
        "| object | anneal time to synergy's ε ÷ synergy's, per seed | median | "
        "synergy time to anneal's best ε ÷ anneal's, per seed | median |",
        "|---|---|---:|---|---:|",
    ]
    for obj in dict.fromkeys(r["object"] for r in per):
        mine = [r for r in per if r["object"] == obj]
        a = [r["anneal_to_syn"] for r in mine if r["anneal_to_syn"] is not None]
        b = [r["syn_to_anneal"] for r in mine if r["syn_to_anneal"] is not None]
        lines.append(
            f"| {obj} | {', '.join(fmt(x) for x in a)} | {fmt(_median(a))} | "
            f"{', '.join(fmt(x) for x in b)} | {fmt(_median(b))} |"
        )
    a = [r["anneal_to_syn"] for r in per if r["anneal_to_syn"] is not None]
    b = [r["syn_to_anneal"] for r in per if r["syn_to_anneal"] is not None]
    lines.append(
        f"| **all** ({len(per)} runs) | range {fmt(min(a, default=None))}–"
        f"{fmt(max(a, default=None))} | {fmt(_median(a))} | range "
        f"{fmt(min(b, default=None))}–{fmt(max(b, default=None))} | {fmt(_median(b))} |"
    )
    return "\n".join(lines)


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def read_rows(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["budget"], r["seed"] = int(r["budget"]), int(r["seed"])
        r["cpu_s"], r["eps"] = float(r["cpu_s"]), float(r["eps"])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(DEFAULT_OBJECTS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--budgets", nargs="+", type=int, default=list(BUDGETS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/results/speed/race.csv")
    ap.add_argument("--summary-only", action="store_true", help="summarise --out only")
    ap.add_argument("--no-synergy", action="store_true", help="anneal runs only (to add to a CSV)")
    args = ap.parse_args()
    out = Path(args.out)
    if args.summary_only:
        print(summary(read_rows(out)))
        return
    jobs = [
        (spec, seed, "anneal", b)
        for b in sorted(args.budgets, reverse=True)
        for spec in args.objects
        for seed in args.seeds
    ]
    jobs += (
        []
        if args.no_synergy
        else [
            (spec, seed, "synergy", b)
            for spec in args.objects
            for seed in args.seeds
            for b in SYNERGY_BUDGETS
        ]
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    with out.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        with process_pool(args.workers) as pool:
            for row in pool.map(_run, jobs):
                rows.append(row)
                w.writerow(row)
                fh.flush()
                print(", ".join(f"{k}={row[k]}" for k in FIELDS), flush=True)
    print(summary(rows))


if __name__ == "__main__":
    main()
