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
    get("energy", grasp_type="auto")  # accepted: the guess happens per object


def test_only_held_references_train_a_type_model_once_per_process():
    refs = typed.references()
    assert refs and all(r.source["held"] for rs in refs.values() for r in rs)
    assert all(r.grasp_type == g for g, rs in refs.items() for r in rs)
    model = typed.type_model(27)
    assert model.metadata["grasp_type"] == 27
    assert typed.type_model(27) is model  # trained once per process


def test_a_reference_object_guesses_its_own_types():
    ball = load("ycb:056_tennis_ball")
    own = {g for g, rs in typed.references().items() if any(r.object == ball.spec for r in rs)}
    assert set(typed.guess_types(ball)) == own


@pytest.mark.slow
def test_a_typed_plan_names_its_type_and_is_certified():
    hand = load_hand("hand15")
    obj = load("ycb:057_racquetball")
    res = EnergyPlanner(grasp_type=27).plan(hand, obj, 1, seed=0)
    assert len(res) == 1 and res.reason == ""
    g = res[0]
    assert g.params["grasp_type"] == 27 and g.params["grasp_type_used"] == 27
    assert g.penetration is not None and g.penetration <= 1e-3
    again = EnergyPlanner(grasp_type=27).plan(hand, obj, 1, seed=0)[0]
    assert (again.q == g.q).all() and (again.object_from_palm == g.object_from_palm).all()
