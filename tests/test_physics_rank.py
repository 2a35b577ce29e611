"""Physics in the loop (planners.physics): ranking by the simulator's verdict."""

from __future__ import annotations

import numpy as np
import pytest

import handsim.sim.validate as sim_validate
from handsim.errors import HandsimError
from handsim.objects import load
from planners.grasp import Grasp
from planners.physics import physics_rank
from planners.synergy import SynergyPlanner


def _grasp(i: int) -> Grasp:
    t = np.eye(4)
    t[0, 3] = i  # the index travels in the pose so the fake validator can read it
    return Grasp(world_from_palm=t, q=np.zeros(15))


def _fake_validate(holds: set[int], calls: list[int]):
    def validate(hand, obj, grasp, protocol="disturb", seed=0):
        i = int(grasp.world_from_palm[0, 3])
        calls.append(i)
        return sim_validate.SimResult(
            success=i in holds, status="ok", reason="", protocol=protocol, seed=seed
        )

    return validate


def test_held_grasps_come_first_in_planner_order(monkeypatch):
    calls: list[int] = []
    monkeypatch.setattr(sim_validate, "validate", _fake_validate({1, 3}, calls))
    ranked = physics_rank(None, None, [_grasp(i) for i in range(5)], "disturb", 5, 5)
    assert [int(g.world_from_palm[0, 3]) for g in ranked] == [1, 3, 0, 2, 4]
    assert [g.sim.success for g in ranked] == [True, True, False, False, False]
    assert calls == [0, 1, 2, 3, 4]


def test_stops_at_n_grasps_held_and_respects_the_budget(monkeypatch):
    calls: list[int] = []
    monkeypatch.setattr(sim_validate, "validate", _fake_validate({0, 1, 2}, calls))
    ranked = physics_rank(None, None, [_grasp(i) for i in range(6)], "lift", 2, 6)
    assert calls == [0, 1]  # two held: no more simulation
    assert [g.sim is None for g in ranked] == [False, False, True, True, True, True]
    calls.clear()
    monkeypatch.setattr(sim_validate, "validate", _fake_validate(set(), calls))
    ranked = physics_rank(None, None, [_grasp(i) for i in range(6)], "disturb", 2, 3)
    assert calls == [0, 1, 2]
    assert sum(g.sim is not None for g in ranked) == 3


def test_bad_physics_parameters_are_rejected(hand):
    obj = load("ycb:baseball")
    with pytest.raises(HandsimError, match="physics must be"):
        SynergyPlanner(physics="shake").plan(hand, obj, 1, 0)
    with pytest.raises(HandsimError, match="physics_budget"):
        SynergyPlanner(physics="disturb", physics_budget=0).plan(hand, obj, 1, 0)


@pytest.mark.slow
def test_synergy_planner_with_physics_check_attaches_verdicts(hand):
    obj = load("ycb:baseball")
    planner = SynergyPlanner(physics="disturb", physics_budget=3)
    grasps = planner.plan(hand, obj, 2, seed=0)
    assert grasps, planner.reason_
    checked = [g for g in grasps if g.sim is not None]
    assert checked and all(g.sim.protocol == "disturb" for g in checked)
    flags = [g.sim.success for g in checked]
    assert flags == sorted(flags, reverse=True)  # grasps that held come first
