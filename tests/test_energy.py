"""Energy planner (seed 004): energy terms on known cases, forest, prior, model I/O,
the planner's Jacobians and greedy alignment bounds."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from handsim.errors import HandsimError
from handsim.objects import load
from planners import energy
from planners.dataset import AnnotatedGrasp
from planners.energy import (
    PARTS,
    EnergyModel,
    PosePrior,
    e_dist,
    e_feat,
    e_isect,
    e_stab,
    force_directions,
    train_model,
)
from planners.energy import align as energy_align

I_THUMB, I_INDEX, I_MIDDLE = PARTS.index("thumb_tip"), PARTS.index("index_tip"), 2


# ---------------------------------------------------------------------- E_stab
def _pair(thumb_side: float, index_side: float):
    r = 0.04
    kp = np.zeros((7, 3))
    tg = np.zeros((7, 3))
    nin = np.zeros((7, 3))
    assigned = np.zeros(7, bool)
    for i, side in ((I_THUMB, thumb_side), (I_INDEX, index_side)):
        kp[i] = [side * (r + 0.01), 0, 0]
        tg[i] = [side * r, 0, 0]
        nin[i] = [-side, 0, 0]
        assigned[i] = True
    return kp, tg, nin, assigned


def test_stability_antipodal_pair_is_minus_one():
    kp, tg, nin, assigned = _pair(+1, -1)
    assert e_stab(force_directions(kp, tg, nin), assigned) == pytest.approx(-1.0)


def test_stability_same_side_pair_is_plus_one_and_same_group_ignored():
    kp, tg, nin, assigned = _pair(+1, +1)
    assert e_stab(force_directions(kp, tg, nin), assigned) == pytest.approx(1.0)
    # index and middle are in the same group: no term between them
    assigned2 = np.zeros(7, bool)
    assigned2[[I_INDEX, I_MIDDLE]] = True
    f = np.zeros((7, 3))
    f[I_INDEX], f[I_MIDDLE] = [1, 0, 0], [-1, 0, 0]
    assert e_stab(f, assigned2) == 0.0


def test_stability_perpendicular_forces_cancel_to_zero():
    f = np.zeros((7, 3))
    f[I_THUMB], f[I_INDEX] = [1, 0, 0], [0, 1, 0]
    assigned = np.zeros(7, bool)
    assigned[[I_THUMB, I_INDEX]] = True
    assert e_stab(f, assigned) == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------------- E_isect
@pytest.fixture(scope="module")
def cube():
    return trimesh.creation.box((0.1, 0.1, 0.1))


def test_isect_orthogonal_bone_is_one(cube):
    bone = np.array([[[0.0, 0.0, 0.06], [0.0, 0.0, 0.04]]])
    assert e_isect(cube, bone, np.zeros((0, 3))) == pytest.approx(1.0)


def test_isect_oblique_bone_is_cosine_and_max_per_bone(cube):
    c = np.cos(np.radians(60))
    d = np.array([np.sin(np.radians(60)), 0.0, -c])  # 60° from the top face normal
    start = np.array([0.0, 0.0, 0.05]) - 0.01 * d
    bone = np.array([[start, start + 0.02 * d]])
    assert e_isect(cube, bone, np.zeros((0, 3))) == pytest.approx(c, abs=1e-9)
    # a bone through the whole cube crosses twice (both orthogonal): max is 1, not 2
    through = np.array([[[0.0, 0.0, 0.07], [0.0, 0.0, -0.07]]])
    assert e_isect(cube, through, np.zeros((0, 3))) == pytest.approx(1.0)


def test_isect_ignores_crossing_near_contact_and_clear_bones(cube):
    bone = np.array([[[0.0, 0.0, 0.06], [0.0, 0.0, 0.04]]])
    assert e_isect(cube, bone, np.array([[0.0, 0.003, 0.05]])) == 0.0
    outside = np.array([[[0.0, 0.0, 0.07], [0.0, 0.0, 0.06]]])
    assert e_isect(cube, outside, np.zeros((0, 3))) == 0.0
    # two bones crossing: the sum of their per-bone maxima
    two = np.concatenate([bone, np.array([[[0.06, 0.0, 0.0], [0.04, 0.0, 0.0]]])])
    assert e_isect(cube, two, np.zeros((0, 3))) == pytest.approx(2.0)


# ---------------------------------------------------------------------- E_dist, E_feat
def test_dist_in_units_and_ground():
    kp = np.zeros((7, 3))
    tg = np.zeros((7, 3))
    tg[0] = [0.01, 0, 0]  # 1 cm
    tg[1] = [0, 0.02, 0]  # 2 cm, but unassigned
    assigned = np.zeros(7, bool)
    assigned[0] = True
    assert e_dist(kp, tg, assigned) == pytest.approx(1.0)
    ground = np.zeros(7, bool)
    ground[3] = True
    kp[3] = [0, 0, 0.03]
    assert e_dist(kp, tg, assigned, ground=ground, ground_height=0.0) == pytest.approx(10.0)


def test_feat_lower_bound_and_unassigned_statistics():
    v = np.array([1.0, 0.01, 0.5, 0, 0, 0, 0])
    assigned = np.array([1, 1, 1, 0, 0, 0, 0], bool)
    unassigned_v = np.array([0.0, 0, 0, 1.0, 0.5, 0.05, 1.0])
    expected = 0 - np.log(0.1) - np.log(0.5) + 0 - np.log(0.5) - np.log(0.1) + 0
    assert e_feat(v, assigned, unassigned_v) == pytest.approx(expected)


# ---------------------------------------------------------------------- prior
NAMES = (
    "thumb_1", "thumb_2", "thumb_3", "thumb_4", "index_abd", "index_mcp", "index_pip",
    "middle_mcp", "middle_pip", "ring_abd", "ring_mcp", "ring_pip", "little_abd",
    "little_mcp", "little_pip", "tilt_x", "tilt_y", "tilt_z",
)  # fmt: skip


def test_prior_energy_known_value_and_symmetry():
    mu = np.linspace(0.1, 0.5, len(NAMES))
    sigma = np.full(len(NAMES), 0.2)
    sym = np.array([[NAMES.index("ring_mcp"), NAMES.index("middle_mcp")]])
    prior = PosePrior(NAMES, np.array([1.0]), mu[None], sigma[None], sym,
                      np.array([0.1]), np.array([0.05]))  # fmt: skip
    x = mu.copy()
    x[0] += 0.2  # one sigma on one joint: contributes 1
    d_sym = abs(x[sym[0, 0]] - x[sym[0, 1]])
    expected = 1.0 + ((d_sym - 0.1) / 0.05) ** 2
    assert prior.energy(x)[0] == pytest.approx(expected)
    # the min over clusters picks the nearer cluster
    two = (np.stack([mu, mu + 1.0]), np.stack([sigma, sigma]))
    prior2 = PosePrior(NAMES, np.array([0.5, 0.5]), *two, sym, np.array([0.1]), np.array([0.05]))
    assert prior2.energy(x)[0] == pytest.approx(expected)


def test_prior_samples_reproduce_training_means():
    rng = np.random.default_rng(3)
    centres = rng.uniform(0.2, 0.8, size=(3, len(NAMES)))
    x = np.concatenate([c + 0.03 * rng.standard_normal((60, len(NAMES))) for c in centres])
    prior = PosePrior.fit(x, NAMES, n_clusters=3, seed=0)
    assert len(prior.weights) == 3
    samples, labels = prior.sample(30000, np.random.default_rng(1))
    np.testing.assert_allclose(samples.mean(axis=0), x.mean(axis=0), atol=0.01)
    # each cluster's samples centre on one of the training clusters
    for c in range(3):
        m = samples[labels == c].mean(axis=0)
        assert np.min(np.abs(centres - m).max(axis=1)) < 0.02
    # the symmetry Gaussian matches the training |ring_mcp - middle_mcp|
    i, j = NAMES.index("ring_mcp"), NAMES.index("middle_mcp")
    k = [tuple(p) for p in prior.sym].index((i, j))
    assert prior.sym_mu[k] == pytest.approx(np.abs(x[:, i] - x[:, j]).mean())


def test_split_yaw_recovers_rotation():
    from scipy.spatial.transform import Rotation

    r = Rotation.from_euler("zyx", [0.7, 0.3, -0.4]).as_matrix()
    psi, tilt = energy.split_yaw(r)
    np.testing.assert_allclose(energy.rot_z(psi) @ tilt, r, atol=1e-12)
    # yaw about the up axis does not change the tilt
    _, tilt2 = energy.split_yaw(energy.rot_z(1.1) @ r)
    np.testing.assert_allclose(tilt2, tilt, atol=1e-12)


# ---------------------------------------------------------------------- forest + model I/O
@pytest.fixture(scope="module")
def toy():
    """A cylinder whose thumb is always on the top cap centre, index on the side."""
    obj = load("primitive:cylinder:0.03,0.12")
    rng = np.random.default_rng(0)
    records = []
    for k in range(6):
        a = rng.uniform(0, 2 * np.pi)
        side = np.array([0.03 * np.cos(a), 0.03 * np.sin(a), rng.uniform(-0.03, 0.03)])
        q = rng.uniform(0.1, 0.6, size=15)
        t = np.eye(4)
        t[:3, :3] = energy.rot_z(a)
        records.append(
            AnnotatedGrasp(
                object="toy",
                world_from_palm=t,
                q=q,
                joint_names=(),
                contacts={"thumb_tip": np.array([0.0, 0.0, 0.06]), "index_tip": side},
                source={"k": k},
            )
        )
    model = train_model(records, n_trees=10, n_samples=200, seed=0, objects={"toy": obj})
    return obj, model, records


def test_forest_high_near_annotation_low_far(toy):
    obj, model, _ = toy
    from planners.features import surface_samples

    s = surface_samples(obj.mesh, seed=5, n=200)  # other samples than in training
    v = model.predict(s.features)
    thumb = v[PARTS.index("thumb_tip")]
    d = np.linalg.norm(s.points - [0, 0, 0.06], axis=1)
    near, far = thumb[d < 0.01], thumb[d > 0.06]
    assert near.size and far.size
    assert near.mean() > 0.6
    assert far.mean() < 0.05
    # no training contact at all for the palm centre: no forest, V = 0
    assert model.forests["palm_centre"] is None
    assert np.all(v[PARTS.index("palm_centre")] == 0)
    np.testing.assert_allclose(model.unassigned_v[[0, 1]], 0.0)
    np.testing.assert_allclose(model.unassigned_v[2:], 1.0)


def test_model_save_load_predicts_the_same(toy, tmp_path):
    obj, model, _ = toy
    from planners.features import surface_samples

    path = tmp_path / "model.npz"
    model.save(path)
    again = EnergyModel.load(path)
    s = surface_samples(obj.mesh, seed=9, n=100)
    np.testing.assert_array_equal(again.predict(s.features), model.predict(s.features))
    np.testing.assert_array_equal(again.prior.mu, model.prior.mu)
    np.testing.assert_array_equal(again.prior.sigma, model.prior.sigma)
    np.testing.assert_array_equal(again.unassigned_v, model.unassigned_v)
    assert again.metadata["n_grasps"] == 6
    # the sklearn forest and its exported node arrays agree
    assert again.prior.names == model.prior.names


def test_exported_forest_matches_sklearn():
    from sklearn.ensemble import RandomForestRegressor

    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 5))
    y = np.sin(x[:, 0]) + x[:, 1] ** 2
    rf = RandomForestRegressor(n_estimators=7, max_leaf_nodes=32, random_state=0).fit(x, y)
    xt = rng.normal(size=(100, 5))
    np.testing.assert_allclose(
        energy.Forest.from_sklearn(rf).predict(xt), rf.predict(xt), rtol=1e-5, atol=1e-6
    )


def test_bad_model_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(HandsimError, match="not an energy model"):
        EnergyModel.load(bad)
    with pytest.raises(HandsimError, match="not found"):
        energy.resolve_model(tmp_path / "missing.npz")


def test_planner_parameters_are_stored_and_validated():
    p = energy.EnergyPlanner(n_rotations=4, w_stab=0.0)
    params = p.get_params()
    assert params["n_rotations"] == 4 and params["w_stab"] == 0.0
    assert params["w_dist"] == 1000.0 and params["w_isect"] == 0.3
    with pytest.raises(HandsimError, match="n_rotations"):
        energy.EnergyPlanner(n_rotations=0).check_params()
    with pytest.raises(HandsimError, match="w_feat"):
        energy.EnergyPlanner(w_feat=-1.0).check_params()


# ---------------------------------------------------------------------- planner internals
def test_solve_keypoint_jacobians_match_finite_differences(hand):
    """The θ solve's key-part Jacobians (the hand's, from the link poses it has)."""
    q = 0.5 * (hand.lower + hand.upper) + 0.1 * (hand.upper - hand.lower)
    t = np.eye(4)
    t[:3, :3] = energy.rot_z(0.7) @ Rotation.from_rotvec([0.3, -0.2, 0.1]).as_matrix()
    t[:3, 3] = [0.01, -0.02, 0.05]
    poses = hand.link_poses(q, t)
    frames = np.array([hand.link_index(k) for k in PARTS])
    kp = poses[frames, :3, 3]
    jac = hand.jacobian_at(poses, frames, kp)[:, :3]  # (7, 3, 15)
    h = 1e-6
    fd = np.zeros_like(jac)
    for k in range(hand.n_dof):
        dq = np.zeros(hand.n_dof)
        dq[k] = h
        plus, _ = hand.keypoints(q + dq, t)
        minus, _ = hand.keypoints(q - dq, t)
        fd[:, :, k] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(jac, fd, atol=1e-7)
    # the same numbers as the hand's keypoint Jacobians (one implementation)
    np.testing.assert_array_equal(jac, hand.keypoint_jacobians(q, t))


def _greedy_bound_case(seed: int):
    """A small synthetic alignment problem: samples on a sphere, random costs and a
    random prior sample set; signed distances all positive (no penetration term)."""
    rng = np.random.default_rng(seed)
    n_pts = 60
    nrm = rng.normal(size=(n_pts, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    pts = 0.04 * nrm
    cost = rng.uniform(0.0, 2.5, size=(len(PARTS), n_pts))
    unassigned = rng.uniform(0.1, 0.4, size=len(PARTS))
    u_cost = energy.feature_cost(unassigned)
    cand = [np.flatnonzero(cost[p] < u_cost[p])[:12] for p in range(len(PARTS))]
    kp_canon = rng.normal(scale=0.03, size=(50, len(PARTS), 3))
    e_pose = rng.uniform(0.0, 5.0, size=50)
    return pts, nrm, cost, unassigned, cand, kp_canon, e_pose


@pytest.mark.parametrize("seed", [0, 1])
def test_greedy_bounds_are_their_assignments_energy_and_greedy_stops(seed):
    """Every alignment's bound is w_feat E_feat + w_stab E_stab (from the inward
    normals) + w_pose E_pose of its assignment, and no unassigned part whose aligned
    voxel holds a candidate would lower it (the greedy stopping rule)."""
    pts, nrm, cost, unassigned, cand, kp_canon, e_pose = _greedy_bound_case(seed)
    planner = energy.EnergyPlanner(
        n_rotations=6, n_anchors=5, n_poses_per_anchor=20, n_refine=40, reach=0.01
    )

    class Outside:  # the grids' penetration lookup: everything is outside
        @staticmethod
        def signed_distance(p):
            return np.ones(len(p))

    grids = energy_align.voxel_grids(planner, Outside, pts, cost, cand)
    lo, shape, _, arg, _ = grids
    cands, n_anchor = energy_align.greedy_alignments(
        planner,
        np.random.default_rng(seed),
        kp_canon,
        e_pose,
        grids,
        pts,
        nrm,
        cost,
        cand,
        unassigned,
    )
    assert n_anchor == 5 and len(cands) > 0
    assert [c.bound for c in cands] == sorted(c.bound for c in cands)
    wf, ws = planner.w_feat, planner.w_stab
    u = wf * energy.feature_cost(unassigned)
    ga = [PARTS.index(p) for p in energy.GROUP_FINGERS]
    gb = [PARTS.index(p) for p in energy.GROUP_OPPOSED]

    def energy_of(assigned, sample):
        e = sum(wf * cost[p, sample[p]] if assigned[p] else u[p] for p in range(len(PARTS)))
        e += ws * sum(
            float(nrm[sample[a]] @ nrm[sample[b]])
            for a in ga
            for b in gb
            if assigned[a] and assigned[b]
        )
        return e

    for c in cands:
        assert c.assigned[c.part] and c.sample[c.part] >= 0
        assert np.all((c.sample >= 0) == c.assigned)
        e = energy_of(c.assigned, c.sample)
        assert c.bound == pytest.approx(e + planner.w_pose * e_pose[c.pose], abs=1e-3)
        for p in np.flatnonzero(~c.assigned):
            v = np.floor((c.targets[p] - lo) / planner.voxel).astype(int)
            if np.any(v < 0) or np.any(v >= shape):
                continue
            s = arg[p, np.ravel_multi_index(v, shape)]
            if s < 0:
                continue
            a2, s2 = c.assigned.copy(), c.sample.copy()
            a2[p], s2[p] = True, s
            assert energy_of(a2, s2) >= e - 1e-3
