"""``handsim simulate grasps.json [--protocol disturb|lift]``: validate grasps, print a table."""

from __future__ import annotations

import json
import logging

from handsim.cli.options import add_object_options, add_sim_options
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
    add_object_options(parser)
    parser.add_argument("--json", default=None, help="also write the results to this file")
    add_quiet(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    from handsim.grasp import read_grasps
    from handsim.hand import load_hand
    from handsim.objects import load
    from handsim.sim.config import SimConfig
    from handsim.sim.validate import validate

    grasps = read_grasps(args.grasps)
    config = SimConfig.preset(args.preset)
    hand = load_hand("hand15")
    cache: dict[str, object] = {}
    rows = []
    header = (
        f"{'#':>3} {'object':<18} {'success':<7} {'status':<8} {'max_disp_mm':>11} "
        f"{'max_rot_deg':>11} {'contacts':>8} {'wall_s':>7}  reason"
    )
    print(header)
    progress = bar(len(grasps), desc="simulate", unit="grasp", quiet=args.quiet)
    for i, grasp in enumerate(grasps):
        spec = grasp.object_spec or args.object
        if not spec:
            raise HandsimError(f"grasp {i} has no object; pass --object SPEC")
        if spec not in cache:
            cache[spec] = load(spec, scale=args.scale)
        r = validate(hand, cache[spec], grasp, args.protocol, args.seed, config)
        progress.update(1)
        disp = max(r.displacement_mm.values(), default=float("nan"))
        rot = max(r.rotation_deg.values(), default=float("nan"))
        write(
            f"{i:>3} {spec[:18]:<18} {r.success!s:<7} {r.status:<8} {disp:>11.1f} "
            f"{rot:>11.1f} {r.n_contacts:>8} {r.wall_time_s:>7.2f}  {r.reason}"
        )
        rows.append({"index": i, "object": spec, **r.to_dict()})
    progress.close()
    n_ok = sum(row["success"] for row in rows)
    print(f"{n_ok}/{len(rows)} grasps succeeded ({args.protocol}, {args.preset})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0
