"""The ``handsim`` command line.

Each command group lives in its own module ``handsim.cli.<name>`` exposing
``register(subparsers)``; a group whose module is absent is simply not offered, so
features land independently. Bad input is reported as one line on stderr with exit
status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import os
import re
import sys
from collections.abc import Sequence

import handsim
from handsim.errors import HandsimError
from handsim.quiet import import_pybullet_quietly

#: Command modules in the order they appear in ``handsim --help``.
COMMAND_MODULES = (
    "hand",
    "synergies",
    "objects",
    "quality",
    "plan",
    "simulate",
    "demo",
    "dataset",
    "bench",
    "report",
    "motion",
    "intent",
    "glove",
    "robustness",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handsim",
        description="Grasp planning, analysis and physics validation for a 15-DOF "
        "synergy-driven hand.",
    )
    parser.add_argument("--version", action="version", version=f"handsim {handsim.__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        module_name = f"handsim.cli.{name}"
        if importlib.util.find_spec(module_name) is None:
            continue
        importlib.import_module(module_name).register(sub)
    return parser


_NEGATIVE_LIST = re.compile(r"^-[0-9.]+(e-?[0-9]+)?(,.*)?$")


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--synergy-z -1,0.5`` through: argparse would read "-1,0.5" as an option."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_LIST.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    if getattr(args, "func", None):
        import_pybullet_quietly()
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (HandsimError, ValueError, FileNotFoundError, KeyError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"handsim {args.command}: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and closed early
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"handsim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
