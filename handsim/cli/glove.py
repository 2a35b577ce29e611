"""``handsim glove identify | estimate | control | grasp`` (docs/glove.md)."""

from __future__ import annotations

import contextlib
import math


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "glove",
        help="SEA-driven fingers (seed 002): backlash identification, force estimation, "
        "force control, slip-grasp policy",
        description="Simulate the exoskeleton glove's series elastic drives on hand15 and "
        "write CSV tables, a markdown summary and PNG plots (and a GIF for grasp) into --out.",
    )
    sub = p.add_subparsers(dest="glove_command", metavar="STEP", required=True)
    common = {
        "identify": "no-load sinusoidal excitation; fit the backlash model",
        "estimate": "load-cell pushes; model-based vs LASSO force and motor-position "
        "prediction with the order and λ sweeps",
        "control": "static force control every newton 5-8 N at three postures",
        "grasp": "lift-and-hold trials: slip policy vs fixed 3 N and fixed max force",
    }
    for name, text in common.items():
        s = sub.add_parser(name, help=text, description=text)
        s.add_argument("--out", required=True, help="output folder")
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--quiet", action="store_true", help="no progress bar")
        if name != "grasp":
            s.add_argument("--finger", default="index", help="the linear drive under test")
            s.add_argument(
                "--quick",
                action="store_true",
                help="three postures, two repeats, two pushes (a fast smoke run)",
            )
        else:
            s.add_argument("--trials", type=int, default=15, help="trials per object")
            s.add_argument(
                "--objects", default=None, help="comma-separated specs or roles (default: all 10)"
            )
            s.add_argument("--grasps", default=None, help="grasps file (default: the shipped one)")
            s.add_argument("--no-gif", action="store_true")
        s.set_defaults(func=run)


@contextlib.contextmanager
def _bar(quiet: bool, desc: str):
    if quiet:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(desc=desc, unit="run", leave=False)

    def progress(done, total):
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        yield progress
    finally:
        bar.close()


def _bench(args):
    from handsim.glove.bench import Bench

    if args.quick:
        return Bench(
            finger=args.finger,
            postures=tuple(math.radians(v) for v in (12.0, 19.0, 25.0)),
            repeats=2,
            n_pushes=2,
            ident_sets=1,
            seed=args.seed,
        )
    return Bench(finger=args.finger, seed=args.seed)


def run(args) -> int:
    from handsim.errors import HandsimError
    from handsim.glove import experiments, grasping
    from handsim.hand import load_hand

    hand = load_hand("hand15")
    step = args.glove_command
    if step == "grasp" and args.trials < 1:
        raise HandsimError(f"--trials must be >= 1, got {args.trials}")
    with _bar(args.quiet, f"glove {step}") as progress:
        if step == "identify":
            r = experiments.identify(hand, _bench(args), args.out, progress)
            print(
                f"dead band {r['dead_band_mm']:.3f} mm (true {r['dead_band_true_mm']:.3f}), "
                f"motor position RMSE {r['motor_rmse_mm']:.3f} mm -> {args.out}"
            )
        elif step == "estimate":
            r = experiments.estimate(hand, _bench(args), args.out, progress=progress)
            mb, mf = r["summary"][0], r["summary"][1]
            print(
                f"force test MSE: model-based {mb['mse_test']:.3f} N², model-free "
                f"{mf['mse_test']:.3f} N² ({r['ratio_test']:.1f}x) -> {args.out}"
            )
        elif step == "control":
            r = experiments.control(hand, _bench(args), args.out, progress=progress)
            for row in r["overall"]:
                print(
                    f"{row['controller']}: MSE {row['mse_load_cell_all_n2']:.3f} N² (all), "
                    f"{row['mse_load_cell_steady_n2']:.3f} N² (steady)"
                )
        else:
            objects = None if args.objects is None else [s for s in args.objects.split(",") if s]
            r = grasping.grasp(
                hand,
                args.out,
                grasps_path=args.grasps,
                trials=args.trials,
                objects=objects,
                gif=not args.no_gif,
                progress=progress,
            )
            for row in r["summary"]:
                if row["object"] == "all":
                    print(
                        f"{row['policy']}: success {row['success_rate']:.2f} over "
                        f"{row['trials']} trials, final force {row['final_force_n']:.1f} N"
                    )
    return 0
