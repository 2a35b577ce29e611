"""Compare a fresh quick run against the committed one (a release check).

    handsim bench --out /tmp/quick && python benchmarks/compare_quick.py /tmp/quick

Compares each planner's overall rates (summary.csv rows with object ``ALL``) with
``benchmarks/results/quick/summary.csv``. A rate agrees when the two differ by no more
than what the spread over seeds explains: twice the larger standard error of the
per-seed rates (sd / sqrt(seeds)), and never less than one trial's share. Exits 1 if
any rate disagrees, or if the runs differ in sweep (objects, planners, seeds). Also
says whether the rows are identical (timing columns aside): on two x86-64 machines
with the same package versions they should be (handsim.numerics).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

from handsim.bench.tables import TIMING_COLUMNS

REFERENCE = Path(__file__).resolve().parent / "results" / "quick"
RATES = ("force_closure_rate", "top1_sim_success", "topk_sim_success", "top1_heldout_success")


def read_summary(run: Path) -> dict[str, dict[str, str]]:
    with (run / "summary.csv").open(newline="", encoding="utf-8") as fh:
        return {r["planner"]: r for r in csv.DictReader(fh) if r["object"] == "ALL"}


def read_rows(run: Path) -> list[dict[str, str]]:
    with (run / "trials.csv").open(newline="", encoding="utf-8") as fh:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(fh)]


def tolerance(a: dict[str, str], b: dict[str, str], rate: str, seeds: int) -> float:
    """Twice the larger standard error over seeds, at least one trial's share."""
    floor = 1.0 / max(1, int(a["trials"]))
    sds = [float(r[f"{rate}_seed_sd"]) for r in (a, b) if r.get(f"{rate}_seed_sd")]
    se = max(sds, default=0.0) / math.sqrt(max(1, seeds))
    return max(2.0 * se, floor)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="output folder of `handsim bench`")
    parser.add_argument("--reference", type=Path, default=REFERENCE)
    args = parser.parse_args(argv)
    meta = [json.loads((d / "manifest.json").read_text()) for d in (args.run, args.reference)]
    if meta[0]["sweep"] != meta[1]["sweep"]:
        print("the runs differ in sweep (objects, planners, parameters, seeds or protocol)")
        return 1
    seeds = len(meta[0]["seeds"])
    mine, ref = read_summary(args.run), read_summary(args.reference)
    bad = 0
    print(f"{'planner':<16} {'rate':<20} {'run':>6} {'reference':>9} {'|diff|':>6} {'tol':>5}")
    for planner, row in ref.items():
        for rate in RATES:
            if not row.get(rate):
                continue
            a, b = float(mine[planner][rate]), float(row[rate])
            tol = tolerance(mine[planner], row, rate, seeds)
            ok = abs(a - b) <= tol + 1e-12
            bad += not ok
            print(
                f"{planner:<16} {rate:<20} {a:>6.3f} {b:>9.3f} {abs(a - b):>6.3f} {tol:>5.3f}"
                f"{'' if ok else '  DISAGREES'}"
            )
    identical = read_rows(args.run) == read_rows(args.reference)
    print(f"trials.csv rows identical to the reference (timing aside): {identical}")
    for label, m in (("run", meta[0]), ("reference", meta[1])):
        blas = [
            f"{p['kernel']}×{p['threads']}"
            for p in m.get("numerics", {}).get("main", {}).get("blas", [])
        ]
        print(f"{label}: {m['machine']['cpu']}; BLAS {', '.join(blas) or 'not recorded'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
