"""L1 ε + GWS volume and the force-closure LP on the planned grasps: CPU time per grasp.

    python benchmarks/bench_hull.py [--grasps FILE] [--repeat 5] [--json out.json]

Every grasp of the shared set (benchmarks/catalogue_grasps.py) gives its primitive
wrenches (its contacts, 8 cone edges, about the object's centre of mass, torques over
the object's characteristic length, as the planners score them). On each:

* ``fc``: the force-closure LP (:func:`handsim.quality.closure.force_closure_wrenches`);
* ``hull``: ε and volume, :func:`handsim.quality.hull.hull_metrics` (qhull);
* ``wrenches``: building the primitive wrenches.

Each is timed with this process's CPU clock (``time.process_time``), the best of
``--repeat`` calls per grasp (the clock ticks coarsely), and the median over the
grasps printed, with the median number of hull facets. Issue 17's targets: ε + volume
≤ 2 ms, the FC LP ≤ 0.5 ms, results unchanged within solver tolerance.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from catalogue_grasps import DEFAULT_PATH, load_or_plan  # noqa: E402

import handsim  # noqa: E402, F401  (first: handsim.numerics pins the kernels)
from handsim.quality.closure import force_closure_wrenches  # noqa: E402
from handsim.quality.hull import hull_metrics  # noqa: E402
from handsim.quality.wrench import primitive_wrenches  # noqa: E402


@functools.cache
def _length(spec: str) -> float:
    from handsim.objects import load

    return float(load(spec).characteristic_length)


def _facets(W: np.ndarray) -> int:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return len(ConvexHull(W, qhull_options="Qt").equations)
    except (QhullError, ValueError):
        return 0


def best_cpu(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", default=str(DEFAULT_PATH))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    grasps = [g for g in load_or_plan(Path(args.grasps)) if g.contacts.n]
    sets = [primitive_wrenches(g.contacts, np.zeros(3), _length(g.object_spec)) for g in grasps]
    t = {"wrenches": [], "fc": [], "hull": []}
    for g, W in zip(grasps, sets, strict=True):
        L = _length(g.object_spec)
        t["wrenches"].append(
            best_cpu(lambda g=g, L=L: primitive_wrenches(g.contacts, np.zeros(3), L), args.repeat)
        )
        t["fc"].append(best_cpu(lambda W=W: force_closure_wrenches(W), args.repeat))
        t["hull"].append(best_cpu(lambda W=W: hull_metrics(W), args.repeat))
    med = {k: 1e3 * statistics.median(v) for k, v in t.items()}
    facets = statistics.median(_facets(W) for W in sets)
    print(
        f"# {len(grasps)} planned grasps, {statistics.median(len(W) for W in sets):.0f} "
        f"primitive wrenches (median); CPU ms per grasp, median of the best of {args.repeat}; "
        f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    print(
        f"FC LP {med['fc']:.3f} ms; eps + volume {med['hull']:.3f} ms; "
        f"wrenches {med['wrenches']:.3f} ms; {facets} hull facets (median)"
    )
    if args.json:
        out = {"grasps": len(grasps), "median_cpu_ms": med, "median_facets": facets}
        out |= {"repeat": args.repeat, "load_average": os.getloadavg()}
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
