"""The planned-grasp set the speed benchmarks share: synergy grasps over the catalogue.

    python benchmarks/catalogue_grasps.py [--grasps 6] [--seed 0] [--workers 2]
        [--out benchmarks/results/speed/catalogue_grasps.json]

Plans ``--grasps`` grasps of every catalogue object with the default synergy planner
(seed 0), in ``--workers`` processes, and writes them as one grasps file
(``handsim.grasp.write_grasps``; each grasp names its object in ``object_spec``). The
verdict and quality benchmarks (bench_verdict.py, bench_quality.py --planned) read
it, so that every comparison runs on the same grasps; ``load_or_plan`` plans them
when the file is missing. Same seed, same grasps.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.grasp import read_grasps, write_grasps  # noqa: E402
from handsim.pool import process_pool  # noqa: E402

HERE = Path(__file__).resolve().parent
DEFAULT_PATH = HERE / "results" / "speed" / "catalogue_grasps.json"


@functools.cache
def worker_hand():
    """hand15, loaded once per (worker) process: the hand the shared set was planned for."""
    from handsim.hand import load_hand

    return load_hand("hand15")


@functools.cache
def worker_object(spec: str):
    """The object of a spec, loaded once per (worker) process."""
    from handsim.objects import load

    return load(spec)


def _plan(job: tuple[str, int, int]):
    spec, n, seed = job
    from handsim.hand import load_hand
    from handsim.objects import load
    from planners.base import get

    hand = load_hand("hand15")
    obj = load(spec)
    t0 = time.process_time()
    result = get("synergy").plan(hand, obj, n, seed)
    return spec, list(result), time.process_time() - t0, result.reason


def plan_set(n: int = 6, seed: int = 0, workers: int = 2, specs=None, log=print):
    """Grasps of every catalogue object (or ``specs``), in catalogue order."""
    from handsim.objects import catalogue_specs

    specs = list(specs or catalogue_specs())
    jobs = [(s, n, seed) for s in specs]
    out = {}
    with process_pool(workers) as pool:
        for spec, grasps, cpu, reason in pool.map(_plan, jobs):
            out[spec] = grasps
            log(f"{spec:<34} {len(grasps)} grasps, {cpu:5.1f} s CPU {reason}")
    return [g for s in specs for g in out[s]]


def load_or_plan(path: Path | str = DEFAULT_PATH, n: int = 6, seed: int = 0, workers: int = 2):
    """The grasp set at ``path``, planned (and written there) when missing."""
    path = Path(path)
    if path.is_file():
        return read_grasps(path)
    grasps = plan_set(n, seed, workers)
    write_grasps(path, grasps)
    return grasps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=6, help="grasps per object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(DEFAULT_PATH))
    args = ap.parse_args()
    t0 = time.perf_counter()
    grasps = plan_set(args.grasps, args.seed, args.workers)
    write_grasps(args.out, grasps)
    objects = len({g.object_spec for g in grasps})
    print(
        f"{len(grasps)} grasps of {objects} objects in {time.perf_counter() - t0:.0f} s "
        f"-> {args.out}"
    )


if __name__ == "__main__":
    main()
