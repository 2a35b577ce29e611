"""How the glove's results depend on the assumed transmission efficiency and backlash.

The drive's efficiency (0.9) and backlash (1.0 mm) are assumptions (docs/glove.md);
this reruns identify → estimate → control with other values and prints the headline
numbers, one row per setting::

    python benchmarks/glove_sensitivity.py [--efficiency 0.9 1.0] [--backlash 1.0] [--quick]
"""

from __future__ import annotations

import argparse
import math
import tempfile

from handsim import load_hand
from handsim.glove import experiments
from handsim.glove.bench import Bench
from handsim.sim.actuators import default_drives


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--efficiency", type=float, nargs="+", default=[0.9, 1.0])
    ap.add_argument("--backlash", type=float, nargs="+", default=[1.0], help="mm")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    hand = load_hand("hand15")
    print(
        "efficiency backlash_mm  mb_test_n2 mf_test_n2 ratio  ctrl_mf_steady_n2 ctrl_mb_steady_n2"
    )
    for eff in args.efficiency:
        for back in args.backlash:
            drives = default_drives(hand, efficiency=eff, backlash=back * 1e-3)
            kw = {}
            if args.quick:
                kw = {
                    "postures": tuple(math.radians(v) for v in (12, 19, 25)),
                    "repeats": 2,
                    "n_pushes": 2,
                    "ident_sets": 1,
                }
            bench = Bench(drives=drives, **kw)
            with tempfile.TemporaryDirectory() as out:
                experiments.identify(hand, bench, out)
                est = experiments.estimate(hand, bench, out)
                ctrl = experiments.control(hand, bench, out, fit=est["fit"])
            s = est["summary"]
            mf = next(r for r in ctrl["overall"] if r["controller"] == "model-free")
            mb = next(r for r in ctrl["overall"] if r["controller"] == "model-based")
            print(
                f"{eff:10.2f} {back:11.2f} {s[0]['mse_test']:11.3f} {s[1]['mse_test']:10.3f} "
                f"{est['ratio_test']:5.1f} {mf['mse_load_cell_steady_n2']:18.3f} "
                f"{mb['mse_load_cell_steady_n2']:18.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
