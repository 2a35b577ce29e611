"""Energy planner end to end on a cylinder: the shipped default model (fast) and a small
model trained here from synergy-planner grasps (slow: it runs the synergy planner)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from handsim.datasets import build
from handsim.objects import load
from planners.base import grasps_equal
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


#: The test cylinder (m): z axis, centred at the origin.
CYL_RADIUS, CYL_HALF_HEIGHT, CYL_SECTIONS = 0.035, 0.055, 48  # a primitive cylinder


def outward_normal_cone_holds(points, outward, radius, half_height, sections, tol=1e-3):
    """Each ``outward`` (the negated inward contact normal) is an outward normal of the
    z-axis cylinder at its point: radial on the side, axial on a cap, and in the cone
    between the two on a rim, where the surface normal is not unique."""
    rho = np.linalg.norm(points[:, :2], axis=1)
    on_side = rho > radius * np.cos(np.pi / sections) - tol
    on_cap = np.abs(np.abs(points[:, 2]) - half_height) < tol
    # a point on the axis (a cap's centre) has no radial direction and is not on the side
    xy = np.divide(
        points[:, :2], rho[:, None], out=np.zeros_like(points[:, :2]), where=rho[:, None] > 0
    )
    radial = np.c_[xy, np.zeros(len(points))]
    axial = np.c_[np.zeros((len(points), 2)), np.sign(points[:, 2])]
    for n, r, a, side, cap in zip(outward, radial, axial, on_side, on_cap, strict=True):
        if side and cap:  # rim: n = α·radial + β·axial with α, β >= 0
            (alpha, beta), *_ = np.linalg.lstsq(np.c_[r, a], n, rcond=None)
            residual = np.linalg.norm(n - alpha * r - beta * a)
            ok = alpha > -0.05 and beta > -0.05 and residual < 0.1
        elif side or cap:
            ok = n @ (r if side else a) > 0.9
        else:
            ok = False  # not on the surface at all
        if not ok:
            return False
    return True


def test_normal_cone_check_rejects_wrong_normals():
    pts = np.array([[0.035, 0.0, 0.0], [0.0, 0.0, 0.055], [0.035, 0.0, 0.055]])
    good = np.array([[1.0, 0, 0], [0, 0, 1.0], [0.6, 0, 0.8]])
    assert outward_normal_cone_holds(pts, good, 0.035, 0.055, 40)
    for i, bad in enumerate([[0, 0, 1.0], [1.0, 0, 0], [-0.6, 0, 0.8]]):
        wrong = good.copy()
        wrong[i] = bad
        assert not outward_normal_cone_holds(pts, wrong, 0.035, 0.055, 40)
    assert not outward_normal_cone_holds(np.array([[0.01, 0.0, 0.0]]), good[:1], 0.035, 0.055, 40)


@pytest.fixture(scope="module")
def cylinder():
    return load(f"primitive:cylinder:{CYL_RADIUS},{2 * CYL_HALF_HEIGHT}")


@pytest.fixture(scope="module", params=["default", pytest.param("trained", marks=pytest.mark.slow)])
def model(request):
    if request.param == "default":
        assert default_model_path().is_file()
        return None
    return request.getfixturevalue("trained")


def test_cylinder_grasp_has_contacts_metrics_and_synergy(hand, model, cylinder):
    planner = EnergyPlanner(model=model, **SMALL)
    grasps = planner.plan(hand, cylinder, 2, seed=0)
    assert grasps, grasps.reason
    g = grasps[0]
    assert g.contacts.n >= 3
    assert set(g.contacts.links) <= set(hand.link_names)
    assert "thumb_tip" in g.contacts.keypoints or g.contacts.n >= 4
    assert outward_normal_cone_holds(
        g.contacts.points, -g.contacts.normals, CYL_RADIUS, CYL_HALF_HEIGHT, CYL_SECTIONS
    )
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
    out = EnergyPlanner(**SMALL).plan(hand, obj, 1, seed=0)
    assert len(out) == 0 and words in out.reason
