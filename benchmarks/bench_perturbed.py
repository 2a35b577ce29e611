"""How well the planned-pose verdict predicts the same grasp with the palm slightly off.

    python benchmarks/bench_perturbed.py [--grasps FILE] [--workers 2] [--runs 3]
        [--noise 0.5 1 2] [--set KEY=VALUE ...] [--out benchmarks/results/perturbed]

Every grasp of the shared set (benchmarks/catalogue_grasps.py: 230 synergy grasps of
the 44 catalogue objects, seed 0) is validated with the default (strict) ``disturb``
verdict at its planned pose, then ``--runs`` times with the palm perturbed
(handsim.sim.robust: translation std N mm and rotation std N° per axis, for each N of
``--noise``), each grasp on its own grading seeds (key: its object and index in the
set), so the offsets differ from grasp to grasp and scale with the noise. Writes
``perturbed.csv`` (one row per grasp and run) and ``perturbed.md``: per noise level,
how many of the grasps that held at the planned pose held in 0 … runs of the
perturbed runs, and how many of the ones that failed held in at least one. A planner
that selects with the planned-pose verdict (handsim.pipeline.PhysicsRanked with no
trials) can only be as good as that verdict's agreement with its neighbours.
``--set`` changes SimConfig fields of every run (e.g. ``dt=0.0020833``), to see
whether a setting makes the verdict steadier.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_grasps import DEFAULT_PATH, load_or_plan, worker_hand, worker_object  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.cli.progress import bar  # noqa: E402
from handsim.pool import process_pool  # noqa: E402
from handsim.sim import robust  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "perturbed"
FIELDS = ("index", "object", "noise_mm_deg", "seed", "success", "reason")


def _run(job) -> dict:
    index, grasp, noise, seed, fields = job
    from handsim.sim.config import SimConfig
    from handsim.sim.validate import validate

    cfg = SimConfig(**fields)
    if noise:
        cfg = robust.perturbed_config(cfg, noise / 1000.0, math.radians(noise))
    r = validate(worker_hand(), worker_object(grasp.object_spec), grasp, seed=seed, config=cfg)
    return {
        "index": index,
        "object": grasp.object_spec.removeprefix("ycb:"),
        "noise_mm_deg": noise,
        "seed": seed,
        "success": bool(r.success),
        "reason": r.reason,
    }


def table(rows: list[dict], runs: int) -> list[str]:
    """The markdown table of :func:`main`'s summary."""
    planned = {r["index"]: r["success"] for r in rows if r["noise_mm_deg"] == 0}
    held = [i for i, ok in planned.items() if ok]
    lines = [
        f"{len(planned)} grasps; {len(held)} hold at the planned pose. Of those, how many "
        f"hold in k of {runs} perturbed runs; of the {len(planned) - len(held)} that fail, "
        "how many hold in at least one.",
        "",
        "| palm noise (std per axis) | "
        + " | ".join(f"held {k}/{runs}" for k in range(runs, -1, -1))
        + " | failed, held ≥ 1 | perturbed runs held |",
        "|---|" + "---:|" * (runs + 3),
    ]
    for noise in sorted({r["noise_mm_deg"] for r in rows} - {0}):
        wins: Counter[int] = Counter()
        for r in rows:
            if r["noise_mm_deg"] == noise:
                wins[r["index"]] += r["success"]
        dist = Counter(wins[i] for i in held)
        rescued = sum(wins[i] > 0 for i in planned if not planned[i])
        total = sum(wins.values())
        n_runs = sum(r["noise_mm_deg"] == noise for r in rows)
        lines.append(
            f"| {noise:g} mm, {noise:g}° | "
            + " | ".join(str(dist[k]) for k in range(runs, -1, -1))
            + f" | {rescued} | {total}/{n_runs} ({100 * total / n_runs:.1f} %) |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", default=str(DEFAULT_PATH))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--limit", type=int, default=None, help="the first N grasps only")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="SimConfig changes")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    from handsim.cli.options import parse_assignments
    from handsim.sim.config import SimConfig

    changes = parse_assignments(args.set, "--set")
    fields = SimConfig().replace(**changes).to_dict()  # checked here; plain data to pickle
    grasps = load_or_plan(Path(args.grasps))[: args.limit]
    jobs = [(i, g, 0.0, 0, fields) for i, g in enumerate(grasps)]
    for noise in args.noise:  # each grasp its own palm offsets, the same at every level
        for i, g in enumerate(grasps):
            seeds = robust.grading_seeds(f"{g.object_spec}#{i}", 0, args.runs)
            jobs += [(i, g, noise, s, fields) for s in seeds]
    with process_pool(args.workers) as pool, bar(len(jobs), "validations") as progress:
        rows = []
        for row in pool.map(_run, jobs, chunksize=2):
            rows.append(row)
            progress.update()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "perturbed.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    setting = ", ".join(args.set) or "the defaults (strict)"
    command = " ".join(["python benchmarks/bench_perturbed.py", *sys.argv[1:]])
    text = f"`{command}`; SimConfig: {setting}.\n\n" + "\n".join(table(rows, args.runs)) + "\n"
    (out / "perturbed.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
