"""Hyper-parameter rules: one validator for every planner.

Each planner class declares ``rules = {name: Rule, ...}``, one rule per keyword
argument of its constructor (the conformance test checks that none is missing);
:meth:`planners.base.PlannerBase.check_params` applies them and raises a
:class:`~handsim.errors.HandsimError` naming the parameter, the rule and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsim.errors import HandsimError


@dataclass(frozen=True)
class Rule:
    """What values a parameter takes.

    kind : "int", "float", "choice", "str", "bool", "ints" (a list of integers),
        "range" (two finite numbers, the first not above the second, both within
        ``low`` and ``high``) or "any" (checked by the planner itself).
    low, high : inclusive bounds of a number (``low_open``: low itself excluded).
    choices : the allowed values of a "choice".
    optional : None is allowed too.
    unit : shown in the message ("m", "rad", ...).
    """

    kind: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[Any, ...] = ()
    optional: bool = False
    unit: str = ""

    def describe(self) -> str:
        unit = f" ({self.unit})" if self.unit else ""
        if self.kind == "choice":
            text = f"one of {list(self.choices)}"
        elif self.kind in ("int", "float"):
            what = "an integer" if self.kind == "int" else "a finite number"
            if self.low is not None and self.high is not None:
                text = f"{what} from {self.low:g} to {self.high:g}{unit}"
            elif self.low is not None:
                text = f"{what} {'>' if self.low_open else '>='} {self.low:g}{unit}"
            elif self.high is not None:
                text = f"{what} <= {self.high:g}{unit}"
            else:
                text = what + unit
        elif self.kind == "ints":
            text = "a list of integers"
        elif self.kind == "range":
            text = "two numbers [low, high] with low <= high"
            if self.low is not None and self.high is not None:
                text += f", from {self.low:g} to {self.high:g}"
            text += unit
        elif self.kind == "bool":
            text = "true or false"
        elif self.kind == "str":
            text = "a string"
        else:
            text = "a value"
        return text + (" or None" if self.optional else "")

    def ok(self, value: Any) -> bool:
        if self.kind == "any":
            return True
        if value is None:
            return self.optional
        if self.kind == "bool":
            return isinstance(value, bool | np.bool_)
        if self.kind == "str":
            return isinstance(value, str)
        if self.kind == "choice":
            return any(value == c and type(value) is type(c) for c in self.choices)
        if self.kind == "ints":
            return isinstance(value, list | tuple) and all(
                isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value
            )
        if self.kind == "range":
            if not (isinstance(value, list | tuple) and len(value) == 2):
                return False
            number = Rule("float", self.low, self.high)
            return all(number.ok(v) for v in value) and float(value[0]) <= float(value[1])
        if isinstance(value, bool | np.bool_):
            return False
        if self.kind == "int" and not isinstance(value, int | np.integer):
            return False
        if self.kind == "float" and not isinstance(value, int | float | np.number):
            return False
        x = float(value)
        if not math.isfinite(x):
            return False
        if self.low is not None and (x <= self.low if self.low_open else x < self.low):
            return False
        return self.high is None or x <= self.high

    def check(self, name: str, value: Any) -> None:
        if not self.ok(value):
            raise HandsimError(f"{name} must be {self.describe()}, got {value!r}")


def Int(low: float | None = None, high: float | None = None, **kw: Any) -> Rule:
    return Rule("int", low, high, **kw)


def Float(low: float | None = None, high: float | None = None, **kw: Any) -> Rule:
    return Rule("float", low, high, **kw)


def Positive(unit: str = "", **kw: Any) -> Rule:
    return Rule("float", 0.0, None, low_open=True, unit=unit, **kw)


def Choice(*choices: Any) -> Rule:
    return Rule("choice", choices=tuple(choices))


#: Rules shared by every planner that plans with friction and a contact model.
MU = Float(0.0)
CONTACT_MODEL = Choice("hard", "soft")
K = Int(1, 15)
