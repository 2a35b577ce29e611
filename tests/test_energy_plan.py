"""Energy planner end to end on a cylinder: the shipped default model (fast) and a small
model trained here from synergy-planner grasps (slow: it runs the synergy planner)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from planners.base import grasps_equal
from planners.dataset import MeshObject, build
from planners.energy import EnergyPlanner, default_model_path, train_model

SMALL = dict(
    n_samples=200,
    n_prior_samples=1500,
    n_rotations=8,
    n_anchors=16,
    n_poses_per_anchor=300,
    n_refine=8,
    solve_iters=20,
    n_reassign=1,
)


@pytest.fixture(scope="module")
def trained(hand):
    specs = ["primitive:cylinder:0.033,0.101", "primitive:box:0.06,0.06,0.09"]
    records = build(
        hand,
        specs,
        n_per_object=3,
        seed=0,
        planner_params={"n_candidates": 32, "n_optimise": 6, "refine_iters": 0},
    )
    assert len(records) >= 3
    return train_model(records, n_trees=10, n_samples=200, seed=0)


@pytest.fixture(scope="module")
def cylinder():
    return MeshObject(trimesh.creation.cylinder(radius=0.035, height=0.11, sections=40), "cyl")


@pytest.fixture(scope="module", params=["default", pytest.param("trained", marks=pytest.mark.slow)])
def model(request):
    if request.param == "default":
        assert default_model_path().is_file()
        return None
    return request.getfixturevalue("trained")


def test_cylinder_grasp_has_contacts_metrics_and_synergy(hand, model, cylinder):
    planner = EnergyPlanner(model=model, **SMALL)
    grasps = planner.plan(hand, cylinder, 2, seed=0)
    assert grasps, planner.reason_
    g = grasps[0]
    assert g.contacts.n >= 3
    assert set(g.contacts.links) <= set(hand.link_names)
    assert "thumb_tip" in g.contacts.keypoints or g.contacts.n >= 4
    # inward normals: against the outward normal at the contact point
    _, _, outward = cylinder.closest(g.contacts.points)
    assert np.all(np.einsum("ij,ij->i", g.contacts.normals, outward) < -0.9)
    assert g.metrics is not None and g.metrics.n_contacts == g.contacts.n
    assert g.z.shape == (4,)
    assert np.all(g.q >= hand.lower - 1e-9) and np.all(g.q <= hand.upper + 1e-9)
    assert [s.stage for s in g.trace] == ["alignment", "solve", "rank"]
    energies = [gr.trace[-1].scores["energy"] for gr in grasps]
    assert energies == sorted(energies)
    # the solved contacts sit on the surface: keypoints within contact_tol
    assert np.all(np.abs(cylinder.signed_distance(g.contacts.points)) < 1e-3)


def test_same_seed_same_grasps(hand, cylinder):
    a = EnergyPlanner(**SMALL).plan(hand, cylinder, 2, seed=3)
    b = EnergyPlanner(**SMALL).plan(hand, cylinder, 2, seed=3)
    assert len(a) == len(b) and a
    assert all(grasps_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize(
    "mesh, words",
    [
        (trimesh.creation.box((1.0, 1.0, 1.0)), "too large"),
        (trimesh.creation.icosphere(subdivisions=2, radius=0.0015), "too small"),
    ],
)
def test_ungraspable_objects_give_no_grasp_with_reason(hand, mesh, words):
    class Stub:  # the size check needs only the mesh
        pass

    obj = Stub()
    obj.mesh = mesh
    planner = EnergyPlanner(**SMALL)
    assert planner.plan(hand, obj, 1, seed=0) == []
    assert words in planner.reason_
