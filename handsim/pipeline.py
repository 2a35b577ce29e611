"""The composition layer: planners combined with analysis and simulation.

Planners never touch PyBullet and the simulator never plans; what uses both lives
here. :class:`PhysicsRanked` wraps any planner with physics in the loop: it asks the
planner for ``budget`` candidates, validates the force-closure ones in PyBullet, best
first, until ``n_grasps`` hold or the budget is spent, attaches each verdict
(``Grasp.sim``) and returns the grasps that held first. :func:`get` builds a planner
by name, ``"<planner>-physics"`` giving the wrapped one (``synergy-physics``,
``anneal-physics``, ``energy-physics``). :class:`PredictorRanked` ranks any planner's
candidates by the robustness predictor instead (``"<planner>-ranked"``): no physics.
"""

from __future__ import annotations

import logging
from typing import Any

import planners
from handsim import robustness
from handsim.errors import HandsimError
from handsim.grasp import Grasp, PlanResult
from handsim.sim import robust
from handsim.sim.config import SimConfig
from handsim.sim.validate import PROTOCOLS, validate
from planners.base import check_n_grasps

log = logging.getLogger(__name__)

#: Suffix of a registry name that wraps the planner in :class:`PhysicsRanked`.
PHYSICS_SUFFIX = "-physics"
#: Suffix of a registry name that wraps the planner in :class:`PredictorRanked`.
RANKED_SUFFIX = "-ranked"


def _check_budget(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise HandsimError(f"{name} must be a positive integer, got {value!r}")


def _closed(grasp: Grasp) -> bool:
    """The planner scored ``grasp`` as force closure."""
    return grasp.metrics is not None and grasp.metrics.force_closure


class PhysicsRanked:
    """``planner`` with physics in the loop (see the module docstring).

    protocol : "disturb" or "lift" (handsim.sim.validate).
    budget : candidates asked of the planner and simulated at most (at least
        ``n_grasps`` are asked for).
    sim : SimConfig of the validation (None: the defaults).
    trials : perturbed executions (handsim.sim.robust, on selection seeds) of each
        candidate that holds at its planned pose; the held ones are then
        ranked by the fraction of all its runs that held. 0: the planned pose only.
    Within each group (held, failed, not simulated) and rate the planner's order is
    kept. Each run is deterministic; its time is plan time. The verdict attached
    (``Grasp.sim``) is the planned pose's.
    """

    def __init__(
        self, planner, protocol: str = "disturb", budget: int = 8, sim=None, trials: int = 0
    ):
        self.planner = planner
        self.protocol = protocol
        self.budget = budget
        self.sim = sim
        self.trials = trials

    @property
    def name(self) -> str:
        return f"{self.planner.name}{PHYSICS_SUFFIX}"

    def get_params(self) -> dict[str, Any]:
        return {
            **self.planner.get_params(),
            "physics_protocol": self.protocol,
            "physics_budget": self.budget,
            "physics_trials": self.trials,
        }

    def check_params(self) -> None:
        self.planner.check_params()
        if self.protocol not in PROTOCOLS:
            raise HandsimError(
                f"physics protocol must be one of {list(PROTOCOLS)}, got {self.protocol!r}"
            )
        _check_budget("physics_budget", self.budget)
        try:
            robust.check_runs(self.trials)
        except HandsimError as exc:
            raise HandsimError(f"physics_trials: {exc}") from None
        if self.sim is not None and not isinstance(self.sim, SimConfig):
            raise HandsimError(f"sim must be a SimConfig or None, got {type(self.sim).__name__}")

    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        n_grasps = check_n_grasps(n_grasps)
        self.check_params()
        found = self.planner.plan(hand, obj, max(n_grasps, self.budget), seed)
        ranked = physics_rank(
            hand,
            obj,
            list(found),
            self.protocol,
            n_grasps,
            self.budget,
            self.sim,
            self.trials,
            seed,
        )[:n_grasps]
        reason = found.reason if not ranked else ""
        if ranked and len(ranked) < n_grasps:
            reason = f"found {len(ranked)} of {n_grasps} grasps"
        return PlanResult(tuple(ranked), reason, found.stats)


def physics_rank(
    hand,
    obj,
    grasps: list[Grasp],
    protocol: str,
    n_grasps: int,
    budget: int,
    sim=None,
    trials: int = 0,
    seed: int = 0,
) -> list[Grasp]:
    """The force-closure grasps validated in order, those that held first; grasps
    without force closure last. At most ``budget`` are simulated. With ``trials``, a
    grasp that holds at its planned pose is run again that many times perturbed
    (the selection seeds of the object's spec and the plan ``seed``) and the held ones
    are ordered by the fraction of runs held; the simulation stops once ``n_grasps``
    have held every run."""
    closed = [g for g in grasps if _closed(g)]
    others = [g for g in grasps if not _closed(g)]
    held, failed, rest = [], [], []
    key = getattr(obj, "spec", None) or getattr(obj, "name", "")
    seeds = robust.selection_seeds(key, seed, trials)
    for i, grasp in enumerate(closed):
        if i >= budget or sum(rate == 1.0 for rate, _ in held) >= n_grasps:
            rest.append(grasp)
            continue
        result = validate(hand, obj, grasp, protocol=protocol, seed=0, config=sim)
        checked = grasp.replace(sim=result)
        if not result.success:
            failed.append(checked)
            continue
        runs = [result, *robust.perturbed_verdicts(hand, obj, grasp, seeds, protocol, sim)]
        held.append((robust.hold_rate(runs), checked))
    log.info(
        "physics check (%s): %d of %d simulated grasps held at the planned pose",
        protocol,
        len(held),
        len(held) + len(failed),
    )
    held.sort(key=lambda item: -item[0])  # stable: the planner's order among equals
    return [g for _, g in held] + failed + rest + others


class PredictorRanked:
    """``planner`` ranked by the robustness predictor (:mod:`handsim.robustness`):
    ``budget`` candidates asked of the planner, the force-closure ones ordered by the
    predicted probability of holding, the others after them in the planner's order.
    No simulation: a few milliseconds per candidate on top of planning them.

    model : a :class:`handsim.robustness.RobustnessModel`, or None for the one fitted
        to the shipped table of the hand being planned for.
    """

    def __init__(self, planner, budget: int = 8, model=None):
        self.planner = planner
        self.budget = budget
        self.model = model

    @property
    def name(self) -> str:
        return f"{self.planner.name}{RANKED_SUFFIX}"

    def get_params(self) -> dict[str, Any]:
        return {**self.planner.get_params(), "rank_budget": self.budget}

    def check_params(self) -> None:
        self.planner.check_params()
        _check_budget("rank_budget", self.budget)

    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        n_grasps = check_n_grasps(n_grasps)
        self.check_params()
        found = self.planner.plan(hand, obj, max(n_grasps, self.budget), seed)
        model = self.model or robustness.default_model(hand.name)
        scorable = [g for g in found if _closed(g) and g.contacts is not None and g.contacts.n > 0]
        others = [g for g in found if not any(g is c for c in scorable)]
        probs = model.score(scorable, obj) if scorable else []
        order = sorted(range(len(scorable)), key=lambda i: -probs[i])  # stable on ties
        ranked = ([scorable[i] for i in order] + others)[:n_grasps]
        reason = found.reason if not ranked or len(ranked) < n_grasps else ""
        return PlanResult(tuple(ranked), reason, found.stats)


def available() -> list[str]:
    """Planner names :func:`get` builds: the registry's, and each with ``-physics``
    and ``-ranked``."""
    names = planners.available()
    return names + [f"{n}{PHYSICS_SUFFIX}" for n in names] + [f"{n}{RANKED_SUFFIX}" for n in names]


def get(name: str, sim: SimConfig | None = None, **params: Any):
    """A planner by name, parameters checked; ``"<name>-physics"`` wraps it in
    :class:`PhysicsRanked`, which also takes ``physics_protocol`` ("disturb"),
    ``physics_budget`` (8), ``physics_trials`` (0) and the ``sim`` config of its
    validation;
    ``"<name>-ranked"`` in :class:`PredictorRanked`, which takes ``rank_budget`` (8)."""
    if name.endswith(RANKED_SUFFIX):
        budget = params.pop("rank_budget", 8)
        wrapped = PredictorRanked(planners.get(name[: -len(RANKED_SUFFIX)], **params), budget)
        wrapped.check_params()
        return wrapped
    if not name.endswith(PHYSICS_SUFFIX):
        return planners.get(name, **params)
    protocol = params.pop("physics_protocol", "disturb")
    budget = params.pop("physics_budget", 8)
    trials = params.pop("physics_trials", 0)
    inner = planners.get(name[: -len(PHYSICS_SUFFIX)], **params)
    wrapped = PhysicsRanked(inner, protocol, budget, sim, trials)
    wrapped.check_params()
    return wrapped
