"""Simulation speed: wall time per grasp (disturb, lift), per rendered frame, steps/s.

Run on one core:  taskset -c 0 python benchmarks/bench_sim.py [--repeats 3]
Prints medians; the grasp is the built-in heuristic power grasp of a 55 mm ball.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    from handsim.hand import load_hand
    from handsim.sim.bodies import Sphere
    from handsim.sim.demo import FrameRecorder
    from handsim.sim.execute import StepEvent
    from handsim.sim.heuristic import power_grasp
    from handsim.sim.validate import validate
    from handsim.sim.world import World

    hand = load_hand("hand15")
    ball = Sphere(radius=0.0275, mass=0.058)
    grasp = power_grasp(hand, ball)
    rows = {}
    for protocol in ("disturb", "lift"):
        times, sims = [], []
        for _ in range(args.repeats):
            r = validate(hand, ball, grasp, protocol=protocol)
            times.append(r.wall_time_s)
            sims.append(r.sim_time_s)
        rows[f"{protocol} wall s/grasp"] = statistics.median(times)
        rows[f"{protocol} sim s/grasp"] = statistics.median(sims)
        rows[f"{protocol} success"] = r.success

    with World() as world:
        sim_obj = world.add_object(ball, np.eye(4))
        sim_hand = world.add_hand(hand, grasp.world_from_palm, grasp.q)
        world.step(60)  # settle into contact
        n = 480
        for label, kw in (("hand+object", {}),):
            t0 = time.perf_counter()
            world.step(n, **kw)
            rows[f"steps/s {label} (in contact)"] = n / (time.perf_counter() - t0)
        for size in ((320, 240), (640, 480)):
            rec = FrameRecorder(size=size)
            ev = StepEvent("bench", 0, 1, world, sim_hand, sim_obj)
            rec.render(ev)  # warm-up
            ts = []
            for _ in range(max(3, args.repeats)):
                t0 = time.perf_counter()
                rec.render(ev)
                ts.append(time.perf_counter() - t0)
            rows[f"frame {size[0]}x{size[1]} s"] = statistics.median(ts)
    for k, v in rows.items():
        print(f"{k:<36} {v:.4g}" if isinstance(v, float) else f"{k:<36} {v}")


if __name__ == "__main__":
    main()
