"""Plan the initial hand placements of the glove's slip-grasp trials (cached fixture).

``handsim glove grasp`` places the hand with grasps planned by the project's synergy
planner. Planning takes minutes, so it is done once here and written, with its
provenance, to ``handsim/glove/data/grasps.json`` (read by
:func:`handsim.glove.placements.load_grasps`). Run from the repository root::

    python benchmarks/build_glove_grasps.py [--n 3] [--seed 0] [--budget 8] [--out PATH]

The ten objects stand in for the seed's (002, Table II): bottle, jar, tape, small box,
small ball, screwdriver, pen, flat box, bowl, ball.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import time
from pathlib import Path

import numpy as np

from handsim import load_hand
from handsim.glove.placements import GLOVE_OBJECTS
from handsim.objects import load
from handsim.pipeline import get

PLANNER = "synergy-physics"
PARAMS = {"k": 4, "physics_protocol": "lift", "physics_budget": 8}


def _params(budget: int) -> dict:
    return {**PARAMS, "physics_budget": int(budget)}


def _commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3, help="grasps per object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="handsim/glove/data/grasps.json")
    ap.add_argument(
        "--budget", type=int, default=PARAMS["physics_budget"], help="candidates simulated"
    )
    args = ap.parse_args()
    hand = load_hand("hand15")
    params = _params(args.budget)
    planner = get(PLANNER, **params)
    objects = []
    for spec, role, grasp_type in GLOVE_OBJECTS:
        t0 = time.perf_counter()
        grasps = planner.plan(hand, load(spec), args.n, args.seed)
        reason = grasps.reason
        took = time.perf_counter() - t0
        entries = []
        for g in grasps:
            sim = g.sim
            entries.append(
                {
                    "object_from_palm": g.object_from_palm.tolist(),
                    "q": g.q.tolist(),
                    "object_from_pregrasp": None
                    if g.object_from_pregrasp is None
                    else g.object_from_pregrasp.tolist(),
                    "q_pregrasp": None
                    if g.q_pregrasp is None
                    else np.asarray(g.q_pregrasp, float).tolist(),
                    "contact_links": list(g.contacts.links) if g.contacts is not None else [],
                    "planner_lift_success": None if sim is None else bool(sim.success),
                }
            )
        print(f"{spec}: {len(entries)} grasps in {took:.1f} s ({reason or 'ok'})")
        objects.append(
            {
                "object": spec,
                "role": role,
                "grasp_type": grasp_type,
                "plan_time_s": round(took, 2),
                "grasps": entries,
            }
        )
    out = {
        "provenance": {
            "script": "benchmarks/build_glove_grasps.py",
            "planner": PLANNER,
            "params": params,
            "n_grasps": args.n,
            "seed": args.seed,
            "git_commit": _commit(),
            "date": datetime.date.today().isoformat(),
            "frame": "object_from_palm: palm pose in the object frame (COM at the origin), m",
        },
        "objects": objects,
    }
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
