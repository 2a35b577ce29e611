"""``handsim plan SPEC --planner NAME``: plan grasps, print them ranked, save them."""

from __future__ import annotations

import argparse
import time

from handsim.cli.options import (
    add_hand_option,
    add_object_options,
    add_param_option,
    parse_assignments,
)
from handsim.cli.progress import add_quiet, steps


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("plan", help="plan grasps of an object and print them ranked")
    parser.add_argument("spec", help="object: ycb:<name>, pybullet:<name>, primitive:... or a file")
    parser.add_argument(
        "--planner",
        default="synergy",
        help="synergy, anneal, energy, or any of them with -physics (default synergy)",
    )
    parser.add_argument(
        "--k", type=int, default=None, help="synergy inputs (1-15), for planners that take k"
    )
    add_param_option(parser)
    parser.add_argument("--n", type=int, default=5, help="grasps to return")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="write the grasps as JSON here")
    add_hand_option(parser)
    add_object_options(parser)
    add_quiet(parser)
    parser.set_defaults(func=_run)


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _run(args: argparse.Namespace) -> int:
    from handsim import pipeline
    from handsim.grasp import write_grasps
    from handsim.hand import load_hand
    from handsim.objects import load

    params = parse_assignments(args.param)
    if args.k is not None:
        params["k"] = args.k
    planner = pipeline.get(args.planner, **params)  # a bad parameter fails before loading
    with steps("plan", ["load hand", "load object", args.planner], args.quiet) as step:
        step("load hand")
        hand = load_hand(args.hand)
        step("load object")
        obj = load(args.spec, scale=args.scale)
        step(f"{args.planner}: planning {args.n} grasps")
        t0 = time.perf_counter()
        result = planner.plan(hand, obj, args.n, args.seed)
        elapsed = time.perf_counter() - t0
    print(f"{args.planner} on {args.spec} ({hand.name}): {len(result)} grasp(s) in {elapsed:.2f} s")
    if not result:
        print(f"no grasp: {result.reason or 'no reason given'}")
        return 1
    print(
        f"{'rank':>4} {'fc':>5} {'epsilon_l1':>10} {'gws_volume':>10} {'contacts':>8} "
        f"{'penetration_mm':>14} {'time_s':>7}"
    )
    for rank, g in enumerate(result):
        m = g.metrics
        print(
            f"{rank:>4} {bool(m.force_closure)!s:>5} {_fmt(m.epsilon_l1, '10.4f')} "
            f"{_fmt(m.gws_volume, '10.4g')} {g.contacts.n:>8} {_fmt(g.penetration_mm, '14.2f')} "
            f"{sum(g.stage_times.values()):7.2f}"
        )
    if result.reason:
        print(f"note: {result.reason}")
    if args.out:
        print(f"wrote {write_grasps(args.out, list(result))}")
    return 0
