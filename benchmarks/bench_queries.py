"""Throughput and accuracy of GraspObject distance queries (one core).

    python benchmarks/bench_queries.py [--n 100000] [--objects ycb:mug ycb:banana ...]

Prints, per object: grid build time (first use; then cached on disk), fast
signed-distance queries per second, exact queries per second, and the maximum error
of the fast path against the exact one for points within 2 mm of the surface.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from handsim.objects import load

DEFAULT = [
    "ycb:mug",
    "ycb:banana",
    "ycb:cracker_box",
    "ycb:spatula",
    "ycb:power_drill",
    "ycb:softball",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--objects", nargs="+", default=DEFAULT)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(
        "object,grid_build_s,fast_queries_per_s,exact_queries_per_s,max_err_near_mm,p99_err_near_mm"
    )
    for spec in args.objects:
        obj = load(spec)
        rng = np.random.default_rng(args.seed)
        t = time.perf_counter()
        _ = obj.sdf_grid
        build = time.perf_counter() - t
        pts, nrm = obj.sample_surface(2000, seed=args.seed)
        near = pts + rng.uniform(-2e-3, 2e-3, (len(pts), 1)) * nrm
        box = rng.uniform(obj.bounds[0] - 0.03, obj.bounds[1] + 0.03, (args.n, 3))
        t = time.perf_counter()
        obj.signed_distance(box)
        fast = args.n / (time.perf_counter() - t)
        m = min(args.n, 20_000)
        t = time.perf_counter()
        obj.signed_distance(near[:m], exact=True)
        exact_rate = len(near[:m]) / (time.perf_counter() - t)
        err = np.abs(obj.signed_distance(near) - obj.signed_distance(near, exact=True)) * 1e3
        print(
            f"{spec},{build:.2f},{fast:.0f},{exact_rate:.0f},"
            f"{err.max():.3f},{np.percentile(err, 99):.3f}"
        )


if __name__ == "__main__":
    main()
