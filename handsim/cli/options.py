"""Options shared by the commands (and benchmark scripts): the object options every
command that takes an object has, and the one NAME=VALUE grammar for parameters."""

from __future__ import annotations

import argparse
import math
import tomllib
from collections.abc import Iterable
from typing import Any

from handsim.errors import HandsimError


def _scale(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def add_object_options(parser: argparse.ArgumentParser) -> None:
    """``--scale``: the factor `handsim.objects.load` applies (0.001 for a mesh in mm)."""
    parser.add_argument(
        "--scale",
        type=_scale,
        default=1.0,
        help="uniform scale applied to the object's geometry (0.001 for a mesh in mm; "
        "a catalogue object's mass scales with its volume)",
    )


def parse_assignment(item: str, option: str = "--param") -> tuple[str, Any]:
    """``NAME=VALUE`` with VALUE in TOML's grammar (``k=4``, ``mu=0.3``,
    ``seeds=[0, 1]``, ``basis="santello"``); a VALUE that is no TOML value is taken as
    a string (``basis=santello``)."""
    name, sep, text = str(item).partition("=")
    name = name.strip()
    if not sep or not name.isidentifier():
        raise HandsimError(f"{option} must be NAME=VALUE, got {item!r}")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    return name, value


def parse_assignments(items: Iterable[str], option: str = "--param") -> dict[str, Any]:
    """Several ``NAME=VALUE`` (see :func:`parse_assignment`); a repeated NAME is an error."""
    out: dict[str, Any] = {}
    for item in items:
        name, value = parse_assignment(item, option)
        if name in out:
            raise HandsimError(f"{option} gives {name!r} twice")
        out[name] = value
    return out


def add_param_option(parser: argparse.ArgumentParser, what: str = "planner") -> None:
    """``--param NAME=VALUE`` (repeatable): keyword arguments of the ``what``."""
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"a {what} parameter (repeatable; VALUE in TOML syntax, e.g. k=4, "
        'contact_model="soft")',
    )


def add_sim_options(parser: argparse.ArgumentParser) -> None:
    """``--preset``: the simulator's named protocol setting (handsim.sim.config)."""
    parser.add_argument(
        "--preset",
        default="strict",
        choices=["strict", "lenient", "dexgraspbench"],
        help="protocol setting: strict (default: motion from the planned pose, fingers "
        "press, 2 s pushes), lenient (the earlier verdict, for comparison), dexgraspbench",
    )


def add_hand_option(parser: argparse.ArgumentParser, default: str | None = "hand15") -> None:
    """``--hand NAME``: the hand model (a folder of ``urdf/``, or a URDF path)."""
    from handsim.hand import available_hands

    names = ", ".join(available_hands())
    if default is None:
        text = f"hand model ({names}, or a URDF path); default: the hand the grasp was planned for"
    else:
        text = f"hand model ({names}, or a URDF path; default {default})"
    parser.add_argument("--hand", default=default, help=text)
