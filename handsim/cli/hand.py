"""``handsim hand info`` and ``handsim hand render``."""

from __future__ import annotations

import argparse

import numpy as np

from handsim.errors import HandsimError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("hand", help="the hand model: joint table, pictures")
    hand_sub = parser.add_subparsers(dest="hand_command", metavar="SUBCOMMAND", required=True)

    info = hand_sub.add_parser("info", help="print the DOF table (joint, limits, coupling)")
    info.add_argument("--hand", default="hand15", help="model name or URDF path")
    info.set_defaults(func=_info)

    render = hand_sub.add_parser("render", help="render the hand off-screen to a PNG")
    render.add_argument("--hand", default="hand15", help="model name or URDF path")
    render.add_argument("--pose", default="mean", help="named pose (open, mean, power, pinch)")
    render.add_argument(
        "--synergy-z",
        default=None,
        help='synergy inputs "z1,z2,..." added to the mean posture (santello basis); '
        "overrides --pose",
    )
    render.add_argument("--size", default="480x360", help="WIDTHxHEIGHT of each view")
    render.add_argument("--out", required=True, help="output PNG path")
    render.set_defaults(func=_render)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise HandsimError(f"--size must be WIDTHxHEIGHT like 320x240, got {text!r}") from None
    return w, h


def parse_floats(text: str, name: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.replace(" ", "").split(",") if v != ""])
    except ValueError:
        raise HandsimError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise HandsimError(f"{name} must be finite comma-separated numbers, got {text!r}")
    return values


def _info(args: argparse.Namespace) -> int:
    from handsim.hand import load_hand

    hand = load_hand(args.hand)
    coupled = {m.joint: m for m in hand.tree.mimics}
    lower_all, upper_all = hand.tree.lower, hand.tree.upper
    print(
        f"hand {hand.name}: {len(hand.all_joint_names)} revolute joints, "
        f"{hand.n_dof} independent coordinates"
    )
    print(f"{'#':>3}  {'joint':<12} {'lower_deg':>9} {'upper_deg':>9}  coupling")
    for name, lo, hi in zip(hand.all_joint_names, lower_all, upper_all, strict=True):
        if name in hand.joint_names:
            idx = f"{hand.joint_names.index(name):>3}"
            note = "independent"
        elif name in coupled:
            idx = "  -"
            note = f"= {coupled[name].multiplier:.4g} * {coupled[name].leader}"
        else:
            idx = "  -"
            note = "fixed at 0"
        print(f"{idx}  {name:<12} {np.degrees(lo):9.1f} {np.degrees(hi):9.1f}  {note}")
    print(f"keypoints: {', '.join(hand.keypoint_names)}")
    return 0


def _render(args: argparse.Namespace) -> int:
    from handsim.hand import load_hand
    from handsim.render import render_hand, save_png

    hand = load_hand(args.hand)
    size = parse_size(args.size)
    if args.synergy_z is not None:
        from handsim.synergy import santello

        z = parse_floats(args.synergy_z, "--synergy-z")
        if z.size > hand.n_dof:
            raise HandsimError(f"--synergy-z must have 1 to {hand.n_dof} values, got {z.size}")
        q, clipped = santello(z.size, hand).to_joints(z)
        label = f"z = {z.tolist()}" + (" (clipped to the joint limits)" if clipped else "")
    else:
        q = hand.pose(args.pose)
        label = f"pose {args.pose}"
    path = save_png(render_hand(hand, q, size=size), args.out)
    print(f"wrote {path} ({label})")
    return 0
