"""The planner interface and the registry.

Planners behave like scikit-learn estimators: every hyper-parameter is a keyword
argument stored as given and listed in the class's ``rules`` (planners.params),
``__init__`` does no work, ``get_params()`` returns the parameters, ``check_params()``
validates them, and all randomness comes from ``np.random.default_rng(seed)``.
``plan(hand, obj, n_grasps, seed)`` returns a :class:`handsim.grasp.PlanResult`:
the grasps in the object's frame, best first, and the reason when there are fewer.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from handsim.errors import HandsimError
from handsim.grasp import Grasp, PlanResult
from planners.params import Rule

#: name -> "module:Class"; modules are imported on first use.
REGISTRY: dict[str, str] = {
    "synergy": "planners.synergy:SynergyPlanner",
    "anneal": "planners.anneal:AnnealPlanner",
    "energy": "planners.energy:EnergyPlanner",
    "primitives": "planners.primitives:PrimitivesPlanner",
}


@runtime_checkable
class Planner(Protocol):
    name: str

    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult: ...

    def get_params(self) -> dict[str, Any]: ...

    def check_params(self) -> None: ...


class PlannerBase:
    """Shared plumbing: parameter introspection and validation."""

    name = "base"
    #: one rule per constructor keyword (planners.params)
    rules: ClassVar[dict[str, Rule]] = {}

    def get_params(self) -> dict[str, Any]:
        """The constructor's keyword arguments and their current values."""
        sig = inspect.signature(type(self).__init__)
        return {k: getattr(self, k) for k in sig.parameters if k != "self"}

    def check_params(self) -> None:
        """Raise :class:`HandsimError` naming a bad hyper-parameter and its value.

        :func:`get` calls it, so a bad parameter fails before any work; ``plan`` calls
        it too, for planners built directly. Subclasses add cross-parameter checks."""
        for name, value in self.get_params().items():
            rule = self.rules.get(name)
            if rule is None:
                raise HandsimError(f"{type(self).__name__} has no rule for parameter {name!r}")
            rule.check(name, value)

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"


def planner_class(name: str) -> type:
    """The class behind a registry name or an import path ``module:Class``."""
    target = REGISTRY.get(name, name)
    if ":" not in target:
        raise HandsimError(f"planner must be one of {available()}, got {name!r}")
    module, cls = target.split(":", 1)
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise HandsimError(f"planner {name!r}: cannot import {target!r}: {exc}") from None


def available() -> list[str]:
    """Names of the registered planners."""
    return list(REGISTRY)


def get(name: str, **params: Any) -> Planner:
    """A planner by registry name (or ``module:Class``), parameters checked."""
    klass = planner_class(name)
    valid = set(inspect.signature(klass.__init__).parameters) - {"self"}
    unknown = sorted(set(params) - valid)
    if unknown:
        raise HandsimError(
            f"planner {name!r} has no parameter(s) {unknown}; valid: {sorted(valid)}"
        )
    planner = klass(**params)
    planner.check_params()
    return planner


def check_n_grasps(n_grasps: int) -> int:
    if isinstance(n_grasps, bool) or not isinstance(n_grasps, int | np.integer) or n_grasps < 1:
        raise HandsimError(f"n_grasps must be a positive integer, got {n_grasps!r}")
    return int(n_grasps)


def grasps_equal(a: Grasp, b: Grasp) -> bool:
    """Same pose, joints and synergy inputs (exact equality)."""
    return (
        np.array_equal(a.object_from_palm, b.object_from_palm)
        and np.array_equal(a.q, b.q)
        and np.array_equal(a.z, b.z)
    )
