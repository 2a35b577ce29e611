"""``handsim simulate grasps.json [--protocol disturb|lift] [--perturbed N]``: validate
grasps, print a table."""

from __future__ import annotations

import json
import logging

from handsim.cli.options import add_hand_option, add_object_options, add_sim_options
from handsim.cli.progress import add_quiet, bar, write
from handsim.errors import HandsimError

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="validate grasps from a grasps.json file in PyBullet",
        description="Simulate each grasp of a grasps.json file (schema in docs/simulation.md) "
        "and print one row per grasp.",
    )
    parser.add_argument("grasps", help="grasps.json")
    parser.add_argument("--protocol", default="disturb", choices=["disturb", "lift"])
    add_sim_options(parser)
    parser.add_argument(
        "--object",
        default=None,
        help="object spec for grasps without one (e.g. ycb:055_baseball, "
        "primitive:sphere:0.0275:0.058 = radius m, mass kg)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--perturbed",
        type=int,
        default=0,
        metavar="N",
        help="also run each grasp N times with the palm perturbed (1 mm, 1 degree std "
        "per axis; handsim.sim.robust) and print how often it held",
    )
    add_hand_option(parser, default=None)
    add_object_options(parser)
    parser.add_argument("--json", default=None, help="also write the results to this file")
    add_quiet(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    from handsim.grasp import read_grasps
    from handsim.hand import load_hand
    from handsim.objects import load
    from handsim.sim import robust
    from handsim.sim.config import SimConfig
    from handsim.sim.validate import validate

    n_perturbed = robust.check_runs(args.perturbed)
    grasps = read_grasps(args.grasps)
    config = SimConfig.preset(args.preset)
    hands = {}  # each grasp runs on --hand, or on the hand it was planned for
    cache: dict[str, object] = {}
    rows = []
    header = (
        f"{'#':>3} {'object':<18} {'success':<7} {'status':<8} {'max_disp_mm':>11} "
        f"{'max_rot_deg':>11} {'contacts':>8} {'wall_s':>7}"
        + (f" {'perturbed':>9}" if n_perturbed else "")
        + "  reason"
    )
    print(header)
    runs = len(grasps) * (1 + n_perturbed)
    progress = bar(runs, desc="simulate", unit="run", quiet=args.quiet)
    for i, grasp in enumerate(grasps):
        spec = grasp.object_spec or args.object
        if not spec:
            raise HandsimError(f"grasp {i} has no object; pass --object SPEC")
        if spec not in cache:
            cache[spec] = load(spec, scale=args.scale)
        name = args.hand or grasp.hand
        if name not in hands:
            hands[name] = load_hand(name)
        r = validate(hands[name], cache[spec], grasp, args.protocol, args.seed, config)
        progress.update(1)
        extra, held = "", []
        # the grading seeds of this grasp (file index) and --seed: its own palm offsets
        seeds = robust.grading_seeds(f"{spec}#{i}", args.seed, n_perturbed)
        if seeds:
            for seed in seeds:  # one at a time, for the progress bar
                held += robust.perturbed_verdicts(
                    hands[name], cache[spec], grasp, [seed], args.protocol, config
                )
                progress.update(1)
            extra = f" {sum(h.success for h in held):>5}/{len(seeds):<3}"
        disp = max(r.displacement_mm.values(), default=float("nan"))
        rot = max(r.rotation_deg.values(), default=float("nan"))
        write(
            f"{i:>3} {spec[:18]:<18} {r.success!s:<7} {r.status:<8} {disp:>11.1f} "
            f"{rot:>11.1f} {r.n_contacts:>8} {r.wall_time_s:>7.2f}{extra}  {r.reason}"
        )
        row = {"index": i, "object": spec, **r.to_dict()}
        if seeds:
            row["perturbed_seeds"] = list(seeds)
            row["perturbed_success"] = [bool(h.success) for h in held]
            row["perturbed_hold_rate"] = robust.hold_rate(held)
        rows.append(row)
    progress.close()
    n_ok = sum(row["success"] for row in rows)
    print(f"{n_ok}/{len(rows)} grasps succeeded ({args.protocol}, {args.preset})")
    if n_perturbed:
        n_held = sum(sum(row["perturbed_success"]) for row in rows)
        print(f"perturbed: {n_held}/{len(rows) * n_perturbed} runs held (palm 1 mm, 1° std)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0
