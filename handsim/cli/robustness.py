"""``handsim robustness``: the robustness predictor's table and its evaluation.

``handsim robustness build --hand hand15`` plans every catalogue object with the
synergy planner (seeds 0 and 1, 8 grasps each), simulates every grasp under the strict
``disturb`` protocol and writes the features and verdicts (handsim.robustness) to the
shipped table ``handsim/data/robustness_<hand>.csv``, or ``--out``; finished runs are
journalled beside it (``<out>.partial.jsonl``), so an interrupted build resumes.
``handsim robustness evaluate [TABLE] [--test TABLE]`` reports the ROC AUC on objects
the model was not trained on (grouped folds by object; and on a second table, e.g. of
imported meshes, with the model fitted to the first) and how often the predictor's
first choice holds per object and seed, against the planner's own first choice.
"""

from __future__ import annotations

import argparse
import subprocess
import time
from pathlib import Path

from handsim.cli.dataset import object_specs
from handsim.cli.journal import Journal
from handsim.cli.progress import add_quiet, bar, write


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "robustness",
        help="build and evaluate the robustness predictor (will a grasp hold?)",
        description="Build the table of grasp features and strict physics verdicts the "
        "robustness predictor is fitted to, or evaluate the predictor on it.",
    )
    sub = p.add_subparsers(dest="robustness_command", metavar="ACTION")
    b = sub.add_parser("build", help="plan, simulate and write the features-and-verdicts table")
    b.add_argument("--hand", default="hand15", help="hand model (default hand15)")
    b.add_argument(
        "--objects",
        action="append",
        default=None,
        metavar="SPECS",
        help="object specs separated by ';' (repeatable), 'catalogue' (default) or "
        "'imported' (20 pybullet_data objects)",
    )
    b.add_argument("--seeds", default="0,1", help="planner seeds, comma separated (default 0,1)")
    b.add_argument("--planner", default="synergy", help="registered planner (default synergy)")
    b.add_argument("--budget", type=int, default=8, help="grasps planned per object and seed")
    b.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    b.add_argument("--out", default=None, help="output CSV (default: the shipped table)")
    add_quiet(b)
    b.set_defaults(func=run_build)
    e = sub.add_parser("evaluate", help="ROC AUC on unseen objects, top-1 holds when ranked")
    e.add_argument("table", nargs="?", default=None, help="table (default: the shipped one)")
    e.add_argument("--hand", default="hand15", help="hand whose shipped table is the default")
    e.add_argument("--test", default=None, help="a second table to test on (e.g. imported)")
    e.add_argument("--out", default=None, help="also write the report as markdown")
    e.set_defaults(func=run_evaluate)
    p.set_defaults(func=lambda args: p.print_help() or 0)


def _specs(values: list[str] | None) -> list[str]:
    from planners.dataset import imported_specs

    values = values or ["catalogue"]
    out: list[str] = []
    for value in values:
        if value == "imported":
            out.extend(imported_specs())
        else:
            out.extend(object_specs([value]))
    return out


def _commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def run_build(args: argparse.Namespace) -> int:
    from handsim import datasets, robustness
    from handsim.errors import HandsimError
    from handsim.pool import default_workers

    specs = _specs(args.objects)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise HandsimError(
            f"--seeds must be integers separated by commas, got {args.seeds!r}"
        ) from None
    if args.budget < 1:
        raise HandsimError(f"--budget must be >= 1, got {args.budget}")
    workers = default_workers() if args.workers is None else args.workers
    t0 = time.perf_counter()
    out = Path(args.out or robustness.table_path(args.hand))
    journal = Journal(
        out.with_name(out.name + ".partial.jsonl"),
        {"hand": args.hand, "planner": args.planner, "budget": args.budget},
    )
    done = {(spec, int(seed)): rows for (spec, seed), rows in journal.read().items()}
    if done:
        write(f"resuming: {len(done)} (object, seed) runs already in {journal.path}")
    todo = sum((spec, s) not in done for spec in specs for s in seeds)
    progress = bar(todo, "robustness build", "run", args.quiet)

    def tick(n: int, total: int) -> None:
        progress.update(n - progress.n)

    rows = datasets.robustness_table(
        args.hand,
        specs,
        seeds,
        args.planner,
        args.budget,
        workers,
        tick,
        done,
        lambda spec, seed, rows: journal.add((spec, seed), rows),
    )
    progress.close()
    command = (
        f"handsim robustness build --hand {args.hand} --planner {args.planner} "
        f"--budget {args.budget} --seeds {args.seeds} --objects "
        f"{';'.join(args.objects or ['catalogue'])}"
    )
    provenance = (
        f"provenance: {command} (commit {_commit() or 'unknown'}); strict disturb "
        "verdicts of handsim.sim.validate"
    )
    robustness.write_table(out, rows, provenance)
    journal.finish()
    held = sum(r["held"] for r in rows)
    write(
        f"{len(rows)} grasps of {len(specs)} objects, {held} held "
        f"({time.perf_counter() - t0:.0f} s) -> {out}"
    )
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from handsim.robustness import evaluation_report

    text = evaluation_report(args.table, args.hand, args.test)
    write(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    return 0
