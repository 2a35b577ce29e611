"""The conformance check of every registered planner (and its physics-ranked wrapper).

Every planner: a rule for each parameter; bad parameters fail with a message naming
the parameter and the value before any work; ``plan`` returns a PlanResult of Grasps
in the object frame with their context, respects ``n_grasps``, is deterministic for a
seed, returns no grasp with a reason for an ungraspable object, and every returned
grasp carries every metric and stays within 1 mm of penetration.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import planners
from handsim import pipeline
from handsim.collision import clearance
from handsim.errors import HandsimError
from handsim.grasp import Grasp, PlanResult
from handsim.objects import load
from planners.base import grasps_equal, planner_class

#: Small budgets so the check stays fast; the defaults are exercised by the benchmarks.
FAST = {
    "anneal": {"steps": 2000, "n_close": 6},
    "synergy": {"n_candidates": 24, "n_optimise": 4, "refine_iters": 1, "optimise_evals": 60},
    "energy": {
        "n_samples": 200,
        "n_prior_samples": 1500,
        "n_rotations": 8,
        "n_anchors": 16,
        "n_poses_per_anchor": 300,
        "n_refine": 8,
        "solve_iters": 20,
        "n_reassign": 1,
    },
    "primitives": {"n_candidates": 4},
}

#: A bad value for one parameter of each planner, and the message it must give.
BAD = {
    "synergy": ("k", 0, "k must be an integer from 1 to 15, got 0"),
    "anneal": ("contact_model", "squishy", "contact_model must be one of ['hard', 'soft'], "),
    "energy": ("mu", -0.1, "mu must be a finite number >= 0, got -0.1"),
    "primitives": ("squeeze", -1.0, "squeeze must be a finite number >= 0, got -1.0"),
}

UNGRASPABLE = ("primitive:box:1,1,1:50", "primitive:sphere:0.0015:0.0001")


@pytest.fixture(scope="module")
def can():
    return load("ycb:005_tomato_soup_can")


def test_the_registry_lists_the_four_planners():
    assert planners.available() == ["synergy", "anneal", "energy", "primitives"]
    assert set(FAST) == set(BAD) == set(planners.available())


@pytest.mark.parametrize("name", planners.available())
def test_parameters_have_rules_and_bad_values_fail_before_work(name):
    klass = planner_class(name)
    keywords = set(inspect.signature(klass.__init__).parameters) - {"self"}
    assert keywords == set(klass.rules), f"{name}: parameters without a rule or rules without one"
    planner = planners.get(name)
    assert planner.get_params().keys() == keywords
    for rule_name, rule in klass.rules.items():  # the defaults obey their own rules
        rule.check(rule_name, planner.get_params()[rule_name])
    key, value, message = BAD[name]
    with pytest.raises(HandsimError) as exc:
        planners.get(name, **{key: value})
    assert str(exc.value).startswith(message)
    with pytest.raises(HandsimError, match="has no parameter"):
        planners.get(name, no_such_parameter=1)
    stored = klass(**{key: value})  # stored as given: checks happen in get() and plan()
    assert stored.get_params()[key] == value


@pytest.mark.parametrize("name", planners.available())
def test_plan_result_contract(name, hand, can):
    planner = planners.get(name, **FAST[name])
    result = planner.plan(hand, can, 2, seed=7)
    assert isinstance(result, PlanResult)
    assert 1 <= len(result) <= 2, result.reason
    if len(result) < 2:
        assert result.reason
    for g in result:
        assert isinstance(g, Grasp)
        assert g.planner == name and g.params == planner.get_params()
        assert g.mu == planner.mu and g.contact_model == planner.contact_model
        assert g.basis == planner.basis and g.k == planner.k and g.z.shape == (g.k,)
        assert g.object_spec == can.spec and g.hand == hand.name == "hand15"
        assert g.contacts.mu == g.mu
        # the grasp is in the object frame: contacts lie on the object's surface
        assert np.abs(can.signed_distance(g.contacts.points, exact=True)).max() < 2e-3
        # planners may search with a few metrics; what they return has them all
        skipped = [m for m, status in g.metrics.status.items() if status.startswith("skipped")]
        assert not skipped, skipped
        poses = hand.link_poses(g.q, g.object_from_palm)
        assert clearance(hand, can, poses).penetration <= 1e-3 + 1e-6
    for bad in (0, -1, 1.5, True):
        with pytest.raises(HandsimError, match="n_grasps"):
            planner.plan(hand, can, bad, seed=7)
    one = planner.plan(hand, can, 1, seed=7)
    assert len(one) <= 1


@pytest.mark.parametrize("name", planners.available())
def test_ungraspable_objects_give_no_grasp_and_a_reason(name, hand):
    planner = planners.get(name, **FAST[name])
    for spec in UNGRASPABLE:
        out = planner.plan(hand, load(spec), 1, seed=7)
        assert len(out) == 0 and isinstance(out.reason, str) and out.reason, spec


def _same(a: PlanResult, b: PlanResult) -> bool:
    return len(a) == len(b) and all(grasps_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("name", planners.available())
def test_same_seed_same_grasps(name, hand, can):
    for seed in (0, 7):
        a = planners.get(name, **FAST[name]).plan(hand, can, 2, seed)
        b = planners.get(name, **FAST[name]).plan(hand, can, 2, seed)
        assert _same(a, b), seed


@pytest.mark.slow
@pytest.mark.parametrize("name", planners.available())
def test_seeds_0_to_9_are_deterministic(name, hand, can):
    for seed in range(10):
        a = planners.get(name, **FAST[name]).plan(hand, can, 1, seed)
        b = planners.get(name, **FAST[name]).plan(hand, can, 1, seed)
        assert _same(a, b), seed


@pytest.mark.slow
@pytest.mark.parametrize("name", planners.available())
def test_physics_wrapper_keeps_the_contract(name, hand):
    ball = load("ycb:055_baseball")
    wrapped = pipeline.get(f"{name}-physics", physics_budget=2, **FAST[name])
    result = wrapped.plan(hand, ball, 1, seed=0)
    assert isinstance(result, PlanResult) and len(result) <= 1
    for g in result:
        assert g.sim is not None or not g.metrics.force_closure
