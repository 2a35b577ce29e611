"""``handsim demo SPEC --out DIR``: plan (or read) a grasp, simulate it, write frames + GIF."""

from __future__ import annotations

import logging

from handsim.cli.options import add_object_options, add_sim_options
from handsim.cli.progress import add_quiet, steps
from handsim.errors import HandsimError

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="simulate one grasp and write PNG frames, a GIF and result.json",
        description="Render a grasp execution. Without --grasp the grasp comes from "
        "--planner; while no planner registry exists (planners.get) a built-in heuristic "
        "power grasp is used and logged.",
    )
    parser.add_argument(
        "object",
        help="object spec (ycb:055_baseball, primitive:sphere:0.0275:0.058 = radius m, mass kg)",
    )
    parser.add_argument("--planner", default="synergy")
    parser.add_argument("--grasp", default=None, help="grasps.json; its first grasp is used")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--size", default="640x480", help="WIDTHxHEIGHT, up to 1280x960")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--protocol", default="disturb", choices=["disturb", "lift"])
    add_sim_options(parser)
    parser.add_argument("--renderer", default="tiny", choices=["tiny", "egl"])
    add_object_options(parser)
    add_quiet(parser)
    parser.set_defaults(func=run)


def _plan(hand, obj, planner: str, seed: int):
    from handsim import pipeline

    result = pipeline.get(planner).plan(hand, obj, 1, seed)
    if not result:
        raise HandsimError(f"planner {planner!r} found no grasp for this object: {result.reason}")
    return result[0]


def run(args) -> int:
    from handsim.grasp import read_grasps
    from handsim.hand import load_hand
    from handsim.objects import load
    from handsim.sim.config import SimConfig
    from handsim.sim.demo import parse_size, run_demo

    size = parse_size(args.size)
    names = ["load", "grasp", "simulate and render"]
    with steps("demo", names, args.quiet) as step:
        step("load hand and object")
        hand = load_hand("hand15")
        obj = load(args.object, scale=args.scale)
        step("read grasp" if args.grasp else f"plan ({args.planner})")
        grasp = (
            read_grasps(args.grasp)[0] if args.grasp else _plan(hand, obj, args.planner, args.seed)
        )
        step(f"simulate ({args.protocol}) and render")
        out = run_demo(
            hand,
            obj,
            grasp,
            args.out,
            protocol=args.protocol,
            config=SimConfig.preset(args.preset),
            size=size,
            seed=args.seed,
            renderer=args.renderer,
            object_spec=args.object,
        )
    r = out.result
    print(f"{len(out.frames)} frames, {out.gif}, success={r.success} {r.reason}".rstrip())
    return 0
