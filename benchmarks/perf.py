"""handsim's performance numbers in one run: medians over repeats, with the machine.

    python benchmarks/perf.py [--quick] [--repeats 3] [--objects ycb:mug,ycb:banana]
                              [--only fk,queries,quality,planners,sim] [--json perf.json]
                              [--params anneal:steps=3000 ...]

Sections
  fk        keypoint forward kinematics throughput       (benchmarks/bench_fk.py)
  queries   signed-distance queries on catalogue objects (benchmarks/bench_queries.py
            when present, else measured here)
  quality   quality metrics per grasp                    (benchmarks/bench_quality.py)
  planners  planner time per object, every available planner (measured here; default
            parameters, or with --quick those of the default `handsim bench` run)
  sim       validation time per grasp, rendering time per frame (benchmarks/bench_sim.py)
  hull      L1 ε + GWS volume and the force-closure LP per grasp (benchmarks/bench_hull.py)
  verdict   strict physics verdict per grasp, agreement with the reference settings
            (benchmarks/bench_verdict.py, the reference verdicts from its cache)
  throughput force-closure and physics-validated grasps per second on 2 workers
            (benchmarks/bench_throughput.py; --quick: 2 objects, 1 grasp each)

The other scripts run as subprocesses on one core's worth of BLAS threads; their
output is printed as it is. Nothing here is a test: numbers depend on the machine.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent
SECTIONS = ("fk", "queries", "quality", "planners", "sim", "hull", "verdict", "throughput")
DEFAULT_OBJECTS = (
    "ycb:055_baseball",
    "ycb:005_tomato_soup_can",
    "ycb:004_sugar_box",
    "ycb:025_mug",
)


def machine() -> str:
    import numpy as np

    from handsim.bench.manifest import machine as machine_facts

    cpu = machine_facts()["cpu"]

    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )


def run_script(name: str, args: list[str], timeout: float = 1800) -> str:
    """Run benchmarks/<name> and return its output (or why it could not run)."""
    path = HERE / name
    if not path.is_file():
        return f"({name} not present)"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, str(path), *args], capture_output=True, text=True, timeout=timeout
    )
    lines = [ln for ln in proc.stdout.splitlines() if not ln.startswith("pybullet build time")]
    if proc.returncode != 0:
        lines.append(f"(exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]})")
    lines.append(f"({name}: {time.perf_counter() - t0:.1f} s)")
    return "\n".join(lines)


def median_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def queries_here(objects: list[str], repeats: int, n_points: int = 10_000) -> dict[str, float]:
    """Median µs per signed-distance query point, per object."""
    import numpy as np

    from handsim.objects import load

    out = {}
    rng = np.random.default_rng(0)
    for spec in objects:
        obj = load(spec)
        lo, hi = np.asarray(obj.mesh.bounds)
        pts = rng.uniform(lo - 0.02, hi + 0.02, size=(n_points, 3))
        obj.signed_distance(pts[:10])  # build caches
        out[spec] = 1e6 * median_s(lambda o=obj, x=pts: o.signed_distance(x), repeats) / n_points
    return out


def planner_params(quick: bool, overrides: list[str]) -> dict[str, dict[str, object]]:
    """Parameters per planner: the defaults, or with --quick those of the default
    ``handsim bench`` run (anneal on a short budget); ``NAME:key=value`` overrides
    (VALUE in TOML syntax, handsim.cli.options.parse_assignment)."""
    from handsim.cli.options import parse_assignment

    params: dict[str, dict[str, object]] = {}
    if quick:
        from handsim.bench import default_config

        params = {p.target: dict(p.params) for p in default_config().planners}
    for item in overrides:
        name, _, assignment = item.partition(":")
        if not name:
            raise SystemExit(f"--params must look like NAME:key=value, got {item!r}")
        key, value = parse_assignment(assignment, "--params")
        params.setdefault(name, {})[key] = value
    return params


def planners_here(
    objects: list[str], repeats: int, n_grasps: int, params: dict[str, dict[str, object]]
) -> dict[str, dict[str, object]]:
    """Median plan time (s) per planner and object, over seeds 0 … repeats-1 (or the
    error that stopped the planner on that object)."""
    from handsim.hand import load_hand
    from handsim.objects import load
    from planners import base

    hand = load_hand("hand15")
    out: dict[str, dict[str, object]] = {}
    for name in base.available():
        out[name] = {}
        for spec in objects:
            obj = load(spec)
            times = []
            try:
                for seed in range(repeats):
                    planner = base.get(name, **params.get(name, {}))
                    t0 = time.perf_counter()
                    planner.plan(hand, obj, n_grasps, seed)
                    times.append(time.perf_counter() - t0)
            except Exception as exc:  # report and go on: one planner must not stop the rest
                out[name][spec] = f"error: {type(exc).__name__}: {exc}"
                continue
            out[name][spec] = statistics.median(times)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller batches")
    ap.add_argument("--repeats", type=int, default=None, help="repeats per measurement")
    ap.add_argument(
        "--objects", default=",".join(DEFAULT_OBJECTS), help="object specs, comma-separated"
    )
    ap.add_argument("--grasps", type=int, default=3, help="grasps asked per plan call")
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"sections among {SECTIONS}")
    ap.add_argument(
        "--params",
        action="append",
        default=[],
        metavar="NAME:key=value",
        help="planner parameter (JSON value), e.g. anneal:steps=3000; repeatable",
    )
    ap.add_argument(
        "--json", default=None, help="also write the numbers measured here to this file"
    )
    args = ap.parse_args()
    repeats = args.repeats or (2 if args.quick else 5)
    objects = [s for s in args.objects.split(",") if s]
    only = [s for s in args.only.split(",") if s]
    unknown = sorted(set(only) - set(SECTIONS))
    if unknown:
        ap.error(f"--only: unknown section(s) {unknown}; choose from {list(SECTIONS)}")

    print(f"# handsim performance, {time.strftime('%Y-%m-%d %H:%M:%S')}")
    print(f"machine: {machine()}")
    print(f"medians over {repeats} repeats\n")
    measured: dict[str, object] = {"machine": machine(), "repeats": repeats}

    if "fk" in only:
        print("## FK throughput")
        n = "20000" if args.quick else "100000"
        print(run_script("bench_fk.py", ["--n", n, "--repeats", str(max(3, repeats))]), "\n")
    if "queries" in only:
        print("## Distance queries")
        if (HERE / "bench_queries.py").is_file():
            print(run_script("bench_queries.py", []), "\n")
        else:
            us = queries_here(objects, repeats)
            measured["signed_distance_us_per_point"] = us
            for spec, v in us.items():
                print(f"{spec:<28} signed distance: {v:8.2f} us/point (10k points per call)")
            print()
    if "quality" in only:
        print("## Quality metrics per grasp")
        grasps = "40" if args.quick else "200"
        print(run_script("bench_quality.py", ["--grasps", grasps, "--workers", "1"]), "\n")
    if "planners" in only:
        print(f"## Planner time per object ({args.grasps} grasps asked, seeds 0-{repeats - 1})")
        params = planner_params(args.quick, args.params)
        times = planners_here(objects, repeats, args.grasps, params)
        measured["plan_time_s"] = times
        measured["planner_params"] = params
        for name, p in params.items():
            if p:
                print(f"{name} parameters: {p}")
        for name, per in times.items():
            for spec, v in per.items():
                text = f"{v:8.2f} s/plan" if isinstance(v, float) else v
                print(f"{name:<10} {spec:<28} {text}")
            ok = [v for v in per.values() if isinstance(v, float)]
            if ok:
                print(f"{name:<10} {'median over objects':<28} {statistics.median(ok):8.2f} s/plan")
        print()
    if "sim" in only:
        print("## Validation per grasp and rendering per frame")
        print(run_script("bench_sim.py", ["--repeats", str(repeats)]), "\n")
    if "hull" in only:
        print("## ε + volume and the force-closure LP per grasp")
        print(run_script("bench_hull.py", ["--repeat", str(repeats)]), "\n")
    if "verdict" in only:
        print("## Strict physics verdict per grasp")
        print(run_script("bench_verdict.py", []), "\n")  # the reference verdicts are cached
    if "throughput" in only:
        print("## Throughput on 2 workers")
        few = ["--objects", *objects[:2], "--grasps", "1"] if args.quick else []
        print(run_script("bench_throughput.py", few), "\n")
    if args.json:
        Path(args.json).write_text(json.dumps(measured, indent=2) + "\n")


if __name__ == "__main__":
    main()
