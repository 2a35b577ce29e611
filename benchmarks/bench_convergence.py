"""Has the physics verdict converged? Planned-pose verdicts over a grid of engine settings.

    python benchmarks/bench_convergence.py [--grasps FILE] [--workers 2]
        [--settings 240:50 240:100 ... 240:1600] [--limit N]
        [--out benchmarks/results/convergence]

Every grasp of the shared set (benchmarks/catalogue_grasps.py: 230 synergy grasps of
the 44 catalogue objects, seed 0) is validated with the strict ``disturb`` verdict at
its planned pose under each setting ``RATE:ITERATIONS`` (time step 1/RATE s,
``solver_iterations`` constraint-solver iterations per step; every other SimConfig
field at its default). A gauge that has converged gives the same verdicts when the
engine resolves the contacts more finely (half the step or twice the iterations);
one that has not keeps changing them. Writes ``convergence.csv`` (one row per setting
and grasp: success, reason, CPU seconds of the validate call) and ``convergence.md``:
per setting, the grasps that hold, the median and mean CPU per verdict, and the
agreement with the last setting listed (the finest) and with the one listed just
before it. Settings already in ``convergence.csv`` for the same number of grasps are
read back, not re-run (delete the file after the simulator or the objects change).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_verdict import verdicts  # noqa: E402
from catalogue_grasps import DEFAULT_PATH, load_or_plan  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.errors import HandsimError  # noqa: E402
from handsim.sim.config import SimConfig  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "convergence"
FIELDS = ("setting", "index", "object", "success", "reason", "cpu_s")
#: Ordered by solver iterations per simulated second (12k … 384k), the finest last.
DEFAULT_SETTINGS = (
    "240:50",
    "240:100",
    "240:200",
    "480:100",
    "240:400",
    "480:200",
    "960:100",
    "240:800",
    "240:1600",
)


def parse_setting(text: str) -> tuple[int, int]:
    """``"RATE:ITERATIONS"`` → (steps per second, solver iterations)."""
    try:
        rate, iterations = (int(part) for part in text.split(":"))
    except ValueError:
        raise HandsimError(f"a setting is RATE:ITERATIONS (e.g. 480:100), got {text!r}") from None
    if rate < 1 or iterations < 1:
        raise HandsimError(f"rate and iterations must be positive, got {text!r}")
    return rate, iterations


def read_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with path.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["index"], r["cpu_s"] = int(r["index"]), float(r["cpu_s"])
        r["success"] = r["success"] == "True"
    return rows


def agreement(a: list[dict], b: list[dict]) -> float:
    """Fraction of grasps with the same verdict in two settings' rows (same order)."""
    return statistics.fmean(x["success"] == y["success"] for x, y in zip(a, b, strict=True))


def table(by_setting: dict[str, list[dict]]) -> list[str]:
    """The markdown table of :func:`main`: one line per setting, in the grid's order."""
    names = list(by_setting)
    finest = by_setting[names[-1]]
    lines = [
        f"| setting (dt, iterations) | held of {len(finest)} | median CPU s | mean CPU s "
        f"| agrees with {names[-1]} | agrees with the previous line |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for k, name in enumerate(names):
        rows = by_setting[name]
        rate, iterations = parse_setting(name)
        previous = f"{100 * agreement(by_setting[names[k - 1]], rows):.1f} %" if k else "–"
        lines.append(
            f"| 1/{rate} s, {iterations} | {sum(r['success'] for r in rows)} "
            f"| {statistics.median(r['cpu_s'] for r in rows):.3f} "
            f"| {statistics.fmean(r['cpu_s'] for r in rows):.3f} "
            f"| {100 * agreement(finest, rows):.1f} % | {previous} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", default=str(DEFAULT_PATH))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--settings", nargs="+", default=list(DEFAULT_SETTINGS))
    ap.add_argument("--limit", type=int, default=None, help="the first N grasps only")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    grid = [parse_setting(s) for s in args.settings]
    grasps = load_or_plan(Path(args.grasps))[: args.limit]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "convergence.csv"
    done: dict[str, list[dict]] = {}
    for r in read_rows(path):
        done.setdefault(r["setting"], []).append(r)
    done = {k: v for k, v in done.items() if len(v) == len(grasps)}
    for rate, iterations in grid:
        name = f"{rate}:{iterations}"
        if name in done:
            continue
        print(f"# setting {name}: {len(grasps)} verdicts", flush=True)
        cfg = SimConfig(dt=1.0 / rate, solver_iterations=iterations)
        rows = verdicts(grasps, cfg, args.workers)
        done[name] = [{"setting": name, **{k: r[k] for k in FIELDS[1:]}} for r in rows]
        with path.open("w", newline="", encoding="utf-8") as fh:  # after each setting
            w = csv.DictWriter(fh, fieldnames=FIELDS)
            w.writeheader()
            for setting_rows in done.values():
                w.writerows(setting_rows)
    command = " ".join(["python benchmarks/bench_convergence.py", *sys.argv[1:]])
    lines = table({f"{rate}:{it}": done[f"{rate}:{it}"] for rate, it in grid})
    text = (
        f"`{command}`; planned-pose strict `disturb` verdicts of the shared set, every "
        "other SimConfig field at its default.\n\n" + "\n".join(lines) + "\n"
    )
    (out / "convergence.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
