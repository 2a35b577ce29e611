"""``handsim synergies fit`` and ``handsim synergies show``."""

from __future__ import annotations

import argparse

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("synergies", help="postural synergy bases: fit, show")
    syn_sub = parser.add_subparsers(dest="synergies_command", metavar="SUBCOMMAND", required=True)

    fit = syn_sub.add_parser("fit", help="fit a basis by PCA from a posture CSV")
    fit.add_argument("postures", help="CSV with a header of joint names, one posture per row (rad)")
    fit.add_argument(
        "--k", type=int, default=None, help="number of synergies (default: by variance)"
    )
    fit.add_argument("--variance", type=float, default=0.95, help="variance fraction to explain")
    fit.add_argument("--out", required=True, help="output basis file (.npz or .json)")
    fit.set_defaults(func=_fit)

    show = syn_sub.add_parser("show", help="print a basis (built-in 'santello' or a file)")
    show.add_argument("basis", nargs="?", default="santello")
    show.add_argument("--k", type=int, default=None)
    show.set_defaults(func=_show)


def _fit(args: argparse.Namespace) -> int:
    from handsim.synergy import fit

    basis = fit(args.postures, k=args.k, variance=args.variance)
    path = basis.save(args.out)
    cum = np.cumsum(basis.explained_variance_ratio)
    print(f"fitted k = {basis.k} synergies; cumulative explained variance {cum[-1]:.3f}")
    for i, (r, c) in enumerate(zip(basis.explained_variance_ratio, cum, strict=True), 1):
        print(f"  z{i}: {r:.3f} (cumulative {c:.3f})")
    print(f"wrote {path}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from handsim.synergy import load_basis

    basis = load_basis(args.basis, args.k)
    print(f"basis {basis.name}: k = {basis.k}")
    header = " ".join(f"{'z' + str(i + 1):>7}" for i in range(basis.k))
    print(f"{'joint':<12} {'mean':>7} {header}")
    for j, name in enumerate(basis.joint_names):
        row = " ".join(f"{v:7.3f}" for v in basis.S[j])
        print(f"{name:<12} {basis.mean[j]:7.3f} {row}")
    return 0
