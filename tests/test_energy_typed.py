"""The energy planner told the grasp type (planners.energy.typed): checked parameters,
the per-type models from the reference grasps, the shape-based guess, and typed plans
that carry their type and pass the same certificate."""

from __future__ import annotations

import pytest

from handsim.errors import HandsimError
from handsim.hand import load_hand
from handsim.objects import load
from planners import get
from planners.energy import EnergyPlanner, typed


def test_grasp_type_is_checked_before_any_work():
    with pytest.raises(HandsimError, match="model or a grasp_type, not both"):
        EnergyPlanner(model="x.npz", grasp_type=27).check_params()
    with pytest.raises(HandsimError, match=r"no reference grasp of type 11 \(Power Sphere\)"):
        get("energy", grasp_type=11)
    with pytest.raises(HandsimError, match="Feix grasp number"):
        get("energy", grasp_type=34)
    for bad in (True, "Auto", 27.0):
        with pytest.raises(HandsimError, match=r"None \(the pooled model\), 'auto'"):
            get("energy", grasp_type=bad)
    get("energy", grasp_type="auto")  # accepted: the guess happens per object


def test_only_held_references_train_a_type_model_once_per_process():
    refs = typed.references()
    assert refs and all(r.source["held"] for rs in refs.values() for r in rs)
    assert all(r.grasp_type == g for g, rs in refs.items() for r in rs)
    model = typed.type_model(27)
    assert model.metadata["grasp_type"] == 27
    assert typed.type_model(27) is model  # trained once per process


def test_the_guess_follows_the_nearest_reference_object_by_shape():
    refs = typed.references()
    owners = {}
    for g, rs in refs.items():
        for r in rs:
            owners.setdefault(r.object, set()).add(g)
    bigger_ball = load("ycb:056_tennis_ball", scale=1.05)  # no reference object is this size
    assert set(typed.guess_types(bigger_ball)) == owners["ycb:056_tennis_ball"]
    rod = load("primitive:cylinder:0.006,0.15")  # a thin rod: the markers and tools
    guessed = set(typed.guess_types(rod))
    spheres = {11, 13, 26, 27, 28, 33}
    assert guessed and not guessed & spheres


@pytest.mark.slow
def test_a_typed_plan_names_its_type_and_is_certified():
    hand = load_hand("hand15")
    obj = load("ycb:057_racquetball")
    res = EnergyPlanner(grasp_type=27).plan(hand, obj, 1, seed=0)
    assert len(res) == 1 and res.reason == ""
    g = res[0]
    assert g.params["grasp_type"] == 27 and g.trace[-1].scores["grasp_type"] == 27
    rebuilt = get("energy", **g.params)  # the recorded params rebuild the planner
    assert rebuilt.get_params() == EnergyPlanner(grasp_type=27).get_params()
    assert g.penetration is not None and g.penetration <= 1e-3
    again = EnergyPlanner(grasp_type=27).plan(hand, obj, 1, seed=0)[0]
    assert (again.q == g.q).all() and (again.object_from_palm == g.object_from_palm).all()


@pytest.mark.slow
def test_force_closure_first_puts_closed_grasps_ahead_in_energy_order():
    hand = load_hand("hand15")
    obj = load("ycb:025_mug")
    plain = EnergyPlanner().plan(hand, obj, 4, seed=0)
    first = EnergyPlanner(force_closure_first=True).plan(hand, obj, 4, seed=0)
    closed = [bool(g.metrics.force_closure) for g in first]
    assert closed[0] and closed == sorted(closed, reverse=True)  # closed ones before the rest
    energies = [g.trace[-1].scores["energy"] for g in first]
    for a, b, ca, cb in zip(energies, energies[1:], closed, closed[1:], strict=False):
        assert ca != cb or a <= b
    n_closed_plain = sum(bool(g.metrics.force_closure) for g in plain)
    assert sum(closed) >= n_closed_plain  # the closed ones are taken from deeper down
