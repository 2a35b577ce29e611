"""The composition layer: physics in the loop around any planner (handsim.pipeline)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from handsim import pipeline
from handsim.contacts import Contacts
from handsim.errors import HandsimError
from handsim.grasp import Grasp, PlanResult
from handsim.objects import load
from handsim.quality import evaluate_contacts
from handsim.sim.result import SimResult
from planners.base import PlannerBase


@pytest.fixture(scope="module")
def closure_report():
    """A real force-closure report (four contacts around a sphere)."""
    d = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0.2], [0, -1, -0.2]], float)
    contacts = Contacts(0.03 * d, -d, mu=0.6)
    report = evaluate_contacts(contacts, np.zeros(3), 0.03, mass=0.1)
    assert report.force_closure
    return report


def _grasp(i: int, report) -> Grasp:
    t = np.eye(4)
    t[0, 3] = i  # the index travels in the pose so the fake validator can read it
    return Grasp(object_from_palm=t, q=np.zeros(15), metrics=report)


def _fake_validate(holds: set[int], calls: list[int], perturbed_holds=None):
    """A validator: grasp i holds at its planned pose when i is in ``holds`` and, with
    the palm perturbed (seed s), when (i, s) is in ``perturbed_holds`` (default: as at
    the planned pose)."""

    def validate(hand, obj, grasp, protocol="disturb", seed=0, config=None):
        i = int(grasp.object_from_palm[0, 3])
        noisy = config is not None and config.pose_noise_m > 0
        calls.append((i, seed) if noisy else i)
        ok = (i, seed) in perturbed_holds if noisy and perturbed_holds is not None else i in holds
        return SimResult(success=ok, status="ok", reason="", protocol=protocol, seed=seed)

    return validate


def test_held_grasps_come_first_in_planner_order(monkeypatch, closure_report):
    calls: list[int] = []
    monkeypatch.setattr(pipeline, "validate", _fake_validate({1, 3}, calls))
    grasps = [_grasp(i, closure_report) for i in range(5)]
    ranked = pipeline.physics_rank(None, None, grasps, "disturb", 5, 5)
    assert [int(g.object_from_palm[0, 3]) for g in ranked] == [1, 3, 0, 2, 4]
    assert [g.sim.success for g in ranked] == [True, True, False, False, False]
    assert calls == [0, 1, 2, 3, 4]


def test_stops_at_n_grasps_held_respects_the_budget_and_skips_non_closure(
    monkeypatch, closure_report
):
    calls: list[int] = []
    monkeypatch.setattr(pipeline, "validate", _fake_validate({0, 1, 2}, calls))
    grasps = [_grasp(i, closure_report) for i in range(6)]
    ranked = pipeline.physics_rank(None, None, grasps, "lift", 2, 6)
    assert calls == [0, 1]  # two held: no more simulation
    assert [g.sim is None for g in ranked] == [False, False, True, True, True, True]
    calls.clear()
    monkeypatch.setattr(pipeline, "validate", _fake_validate(set(), calls))
    open_grasp = _grasp(9, None)  # no metrics: not force closure, never simulated
    ranked = pipeline.physics_rank(None, None, [open_grasp, *grasps], "disturb", 2, 3)
    assert calls == [0, 1, 2]
    assert int(ranked[-1].object_from_palm[0, 3]) == 9 and ranked[-1].sim is None


def test_with_trials_held_grasps_rank_by_their_perturbed_hold_rate(monkeypatch, closure_report):
    from handsim.sim import robust

    calls: list = []
    s1, s2 = robust.selection_seeds("", 0, 2)  # obj None: an empty key, plan seed 0
    # 1 and 3 hold at the planned pose; perturbed, 3 holds twice and 1 once; 0 fails
    # at the planned pose and is never perturbed, whatever it would do
    perturbed = {(1, s1), (3, s1), (3, s2), (0, s1), (0, s2)}
    fake = _fake_validate({1, 3}, calls, perturbed)
    monkeypatch.setattr(pipeline, "validate", fake)  # the planned pose
    monkeypatch.setattr("handsim.sim.validate.validate", fake)  # robust.perturbed_verdicts
    grasps = [_grasp(i, closure_report) for i in range(4)]
    ranked = pipeline.physics_rank(None, None, grasps, "disturb", 4, 4, trials=2)
    assert [int(g.object_from_palm[0, 3]) for g in ranked] == [3, 1, 0, 2]
    assert calls == [0, 1, (1, s1), (1, s2), 2, 3, (3, s1), (3, s2)]
    # the verdict attached is the planned pose's
    assert [g.sim.seed for g in ranked[:2]] == [0, 0] and ranked[0].sim.success
    # one grasp that held every run is enough for n_grasps = 1: the rest is not simulated
    calls.clear()
    ranked = pipeline.physics_rank(None, None, grasps[::-1], "disturb", 1, 4, trials=2)
    assert calls == [3, (3, s1), (3, s2)] and int(ranked[0].object_from_palm[0, 3]) == 3
    # the seeds are the selection range, never the bench's grading range
    assert max(s1, s2) < robust.GRADING_SEED_BASE
    # another plan seed draws other perturbations
    calls.clear()
    pipeline.physics_rank(None, None, grasps[3:], "disturb", 1, 1, trials=2, seed=1)
    assert [c[1] for c in calls[1:]] == list(robust.selection_seeds("", 1, 2)) != [s1, s2]


class _Fixed(PlannerBase):
    """A planner returning the grasps it was given (for the wrapper's contract)."""

    name = "fixed"
    rules: ClassVar[dict] = {}

    def __init__(self, grasps=()):
        self._grasps = tuple(grasps)

    def get_params(self):
        return {}

    def plan(self, hand, obj, n_grasps, seed):
        return PlanResult(self._grasps[:n_grasps], "" if self._grasps else "nothing here")


def test_wrapper_asks_for_the_budget_and_returns_n(monkeypatch, closure_report):
    calls: list[int] = []
    monkeypatch.setattr(pipeline, "validate", _fake_validate({4}, calls))
    inner = _Fixed([_grasp(i, closure_report) for i in range(10)])
    wrapped = pipeline.PhysicsRanked(inner, protocol="disturb", budget=6)
    out = wrapped.plan(None, None, 2, seed=0)
    assert [int(g.object_from_palm[0, 3]) for g in out] == [4, 0]
    assert calls == [0, 1, 2, 3, 4, 5]  # budget 6; one held, so all six were tried
    assert out.reason == ""
    assert wrapped.name == "fixed-physics"
    empty = pipeline.PhysicsRanked(_Fixed(), budget=3).plan(None, None, 1, 0)
    assert not empty and empty.reason == "nothing here"


def test_names_and_bad_parameters():
    assert set(pipeline.available()) >= {
        "synergy",
        "anneal",
        "energy",
        "synergy-physics",
        "anneal-physics",
        "energy-physics",
    }
    wrapped = pipeline.get("anneal-physics", steps=300, physics_budget=4)
    assert isinstance(wrapped, pipeline.PhysicsRanked) and wrapped.budget == 4
    assert wrapped.get_params()["steps"] == 300
    with pytest.raises(HandsimError, match="physics protocol must be one of"):
        pipeline.get("synergy-physics", physics_protocol="shake")
    with pytest.raises(HandsimError, match="physics_budget must be a positive integer"):
        pipeline.get("synergy-physics", physics_budget=0)
    with pytest.raises(HandsimError, match="physics_trials: perturbed executions must be"):
        pipeline.get("synergy-physics", physics_trials=-1)
    assert pipeline.get("synergy-physics", physics_trials=2).get_params()["physics_trials"] == 2
    with pytest.raises(HandsimError, match="has no parameter"):
        pipeline.get("synergy", physics_budget=3)  # only the -physics names take it


@pytest.mark.slow
def test_synergy_physics_attaches_verdicts(hand):
    obj = load("ycb:baseball")
    out = pipeline.get("synergy-physics", physics_budget=3).plan(hand, obj, 2, seed=0)
    assert out, out.reason
    checked = [g for g in out if g.sim is not None]
    assert checked and all(g.sim.protocol == "disturb" for g in checked)
    flags = [g.sim.success for g in checked]
    assert flags == sorted(flags, reverse=True)  # grasps that held come first
