"""The physics verdict: CPU time per grasp, and agreement with the reference settings.

    python benchmarks/bench_verdict.py [--grasps FILE] [--workers 2]
        [--fast strict] [--reference reference] [--set KEY=VALUE ...] [--limit N]
        [--csv out.csv]

Every grasp of the shared set (benchmarks/catalogue_grasps.py: the synergy planner's
grasps of every catalogue object, planned when the file is missing) is validated with
``disturb`` under two settings: ``--reference`` (default the ``reference`` preset: the
strict protocol with every push simulated in full) and ``--fast`` (default the
``strict`` preset, handsim's default, with ``--set`` changes on top). Prints the
median CPU time per grasp of each (each worker process times its own validate calls
with ``time.process_time``), the agreement of the verdicts (``success``) over all
grasps, the confusion counts and every grasp on which they disagree. Issue 17's
targets: median ≤ 0.3 s CPU per grasp, agreement ≥ 98 % on ≥ 200 grasps.

The reference verdicts cost minutes; they are kept in
``benchmarks/results/speed/verdicts-<digest>.csv`` (digest of the grasps file and the
settings) and read back when both are unchanged. The digest does not cover the object
models (decompositions, masses) or the simulator code: delete the cache file after
either changes.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalogue_grasps import DEFAULT_PATH, load_or_plan, worker_hand, worker_object  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.pool import process_pool  # noqa: E402
from handsim.sim.config import SimConfig  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "speed"
FIELDS = ("index", "object", "success", "status", "cpu_s", "steps", "reason")


def _validate(job) -> dict:
    index, grasp, fields = job
    from handsim.sim.validate import validate

    cfg = SimConfig(**fields)  # a SimConfig does not pickle (its torque-cap mapping)

    obj = worker_object(grasp.object_spec)
    t0 = time.process_time()
    r = validate(worker_hand(), obj, grasp, protocol="disturb", config=cfg)
    cpu = time.process_time() - t0
    return {
        "index": index,
        "object": grasp.object_spec.removeprefix("ycb:"),
        "success": bool(r.success),
        "status": r.status,
        "cpu_s": cpu,
        "steps": round(r.sim_time_s / cfg.dt),
        "reason": r.reason,
    }


def verdicts(grasps, cfg: SimConfig, workers: int, log=print) -> list[dict]:
    """One row per grasp (input order): success, status, CPU seconds, steps, reason."""
    jobs = [(i, g, cfg.to_dict()) for i, g in enumerate(grasps)]
    if workers <= 1:
        return [_validate(j) for j in jobs]
    with process_pool(workers) as pool:
        return list(pool.map(_validate, jobs, chunksize=2))


def digest(grasps_path: Path, cfg: SimConfig, n: int) -> str:
    h = hashlib.sha256(grasps_path.read_bytes())
    h.update(json.dumps(cfg.to_dict(), sort_keys=True, default=str).encode())
    h.update(str(n).encode())
    return h.hexdigest()[:12]


def cached_verdicts(grasps, path: Path, cfg: SimConfig, workers: int) -> list[dict]:
    """:func:`verdicts`, read from (or written to) the cache file for these settings."""
    cache = RESULTS / f"verdicts-{digest(path, cfg, len(grasps))}.csv"
    if cache.is_file():
        with cache.open(encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        for r in rows:
            r["index"], r["steps"] = int(r["index"]), int(r["steps"])
            r["success"], r["cpu_s"] = r["success"] == "True", float(r["cpu_s"])
        return rows
    rows = verdicts(grasps, cfg, workers)
    write_csv(cache, rows)
    return rows


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)


def compare(ref: list[dict], fast: list[dict]) -> dict:
    """Agreement, confusion counts, medians and the disagreeing rows."""
    both = sum(a["success"] and b["success"] for a, b in zip(ref, fast, strict=True))
    neither = sum(not a["success"] and not b["success"] for a, b in zip(ref, fast, strict=True))
    differ = [(a, b) for a, b in zip(ref, fast, strict=True) if a["success"] != b["success"]]
    return {
        "grasps": len(ref),
        "agreement": (both + neither) / len(ref),
        "both_held": both,
        "both_failed": neither,
        "only_reference_held": sum(a["success"] for a, _ in differ),
        "only_fast_held": sum(b["success"] for _, b in differ),
        "reference_median_cpu_s": statistics.median(r["cpu_s"] for r in ref),
        "fast_median_cpu_s": statistics.median(r["cpu_s"] for r in fast),
        "reference_mean_cpu_s": statistics.fmean(r["cpu_s"] for r in ref),
        "fast_mean_cpu_s": statistics.fmean(r["cpu_s"] for r in fast),
        "reference_median_steps": statistics.median(r["steps"] for r in ref),
        "fast_median_steps": statistics.median(r["steps"] for r in fast),
        "differ": differ,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", default=str(DEFAULT_PATH), help="grasps file")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--fast", default="strict", help="preset of the fast verdict")
    ap.add_argument("--reference", default="reference", help="preset of the reference")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="fast changes")
    ap.add_argument("--limit", type=int, default=None, help="only the first N grasps")
    ap.add_argument("--csv", default=None, help="also write the fast rows here")
    ap.add_argument("--json", default=None, help="write the summary here")
    args = ap.parse_args()

    from handsim.cli.options import parse_assignments

    path = Path(args.grasps)
    grasps = load_or_plan(path)[: args.limit]
    ref_cfg = SimConfig.preset(args.reference)
    fast_cfg = SimConfig.preset(args.fast).replace(**parse_assignments(args.set, "--set"))
    ref = cached_verdicts(grasps, path, ref_cfg, args.workers)
    t0 = time.perf_counter()
    fast = verdicts(grasps, fast_cfg, args.workers)
    wall = time.perf_counter() - t0
    if args.csv:
        write_csv(Path(args.csv), fast)
    s = compare(ref, fast)
    print(f"# {len(grasps)} grasps of {len({g.object_spec for g in grasps})} objects")
    print(f"# reference: preset {args.reference!r}; fast: preset {args.fast!r} + {args.set}")
    print(
        f"median CPU per grasp: reference {s['reference_median_cpu_s']:.3f} s "
        f"({s['reference_median_steps']:.0f} steps), fast {s['fast_median_cpu_s']:.3f} s "
        f"({s['fast_median_steps']:.0f} steps); means {s['reference_mean_cpu_s']:.3f} / "
        f"{s['fast_mean_cpu_s']:.3f} s"
    )
    print(
        f"agreement {100 * s['agreement']:.1f} % ({s['both_held']} both held, "
        f"{s['both_failed']} both failed, {s['only_reference_held']} only the reference "
        f"held, {s['only_fast_held']} only the fast verdict held); fast run {wall:.0f} s "
        f"wall on {args.workers} workers"
    )
    for a, b in s["differ"]:
        print(
            f"  differ #{a['index']} {a['object']}: reference {a['reason'] or 'held'} | "
            f"fast {b['reason'] or 'held'}"
        )
    if args.json:
        out = {k: v for k, v in s.items() if k != "differ"}
        out["differ"] = [a["index"] for a, _ in s["differ"]]
        out["fast_settings"] = {"preset": args.fast, "set": args.set}
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
