"""GraspIt!'s simulated-annealing planner, and the conformance check of every planner."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from handsim.errors import HandsimError
from handsim.objects.queries import MeshQuery, QuerySettings, SDFGrid
from planners import base
from planners.anneal import (
    ANNEAL_DEFAULT,
    AnnealPlanner,
    StateSpace,
    contact_energy,
    cooling,
    ingber_step,
    metropolis_probability,
    neighbours,
    potential_quality_energy,
    potential_quality_factor,
    rotations_from_state,
    segment_distances,
    state_distance,
    state_from_rotation,
)
from planners.closing import min_clearance, opposition
from planners.grasp import Grasp


class MeshObject:
    """An object adapter over handsim.objects.queries for shapes outside the catalogue
    (object frame = centre of the mesh).

    The query structures are built on first use, so planners that reject an object
    from its mesh alone never pay for them.
    """

    def __init__(self, mesh: trimesh.Trimesh, mass: float, spec: str):
        self.mesh = mesh
        self.mass = mass
        self.spec = spec
        self.center_mass = np.zeros(3)
        self.characteristic_length = float(np.linalg.norm(mesh.vertices, axis=1).max())

    @functools.cached_property
    def _query(self) -> MeshQuery:
        return MeshQuery(self.mesh)

    @functools.cached_property
    def _grid(self) -> SDFGrid:
        return SDFGrid.build(self._query, QuerySettings(grid_spacing=2e-3))

    def signed_distance(self, points):
        return self._grid.signed_distance(np.asarray(points, float).reshape(-1, 3))

    def closest(self, points):
        c, d, n, _ = self._query.query(np.asarray(points, float).reshape(-1, 3))
        return c, np.abs(d), n

    def sample_surface(self, n, seed=0):
        pts, fid = trimesh.sample.sample_surface(self.mesh, n, seed=seed)
        return pts, self.mesh.face_normals[fid]


@pytest.fixture(scope="module")
def can():
    """The catalogue's tomato soup can (object frame at its centre of mass)."""
    from handsim.objects import load

    return load("ycb:005_tomato_soup_can")


UNGRASPABLE = {
    "box_1m": lambda: MeshObject(trimesh.creation.box((1.0, 1.0, 1.0)), 50.0, "test:box_1m"),
    "bead_3mm": lambda: MeshObject(
        trimesh.creation.icosphere(subdivisions=2, radius=0.0015), 1e-4, "test:bead"
    ),
}

#: Small budgets so the conformance check stays fast; other planners run as registered.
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
}


# ====================================================================== conformance
@pytest.mark.parametrize("name", base.available())
def test_check_planner(name, hand, can):
    """Every registered planner: Grasp objects, n_grasps respected, deterministic,
    ungraspable objects give [] with a reason."""
    params = FAST.get(name, {})
    planner = base.get(name, **params)
    assert isinstance(planner, base.Planner)
    got = planner.get_params()
    assert isinstance(got, dict)
    for key, value in params.items():
        assert got[key] == value

    first = planner.plan(hand, can, 2, seed=7)
    assert 1 <= len(first) <= 2, planner.reason_
    assert all(isinstance(g, Grasp) for g in first)
    for g in first:
        assert g.world_from_palm.shape == (4, 4)
        assert g.q.shape == (hand.n_dof,)
        assert g.planner == name
        # Planners may search with a few metrics, but what they return has them all.
        skipped = [m for m, status in g.metrics.status.items() if status.startswith("skipped")]
        assert not skipped, skipped
    if len(first) < 2:
        assert planner.reason_

    again = base.get(name, **params).plan(hand, can, 2, seed=7)
    assert len(again) == len(first)
    assert all(base.grasps_equal(a, b) for a, b in zip(first, again, strict=True))

    one = planner.plan(hand, can, 1, seed=7)
    assert len(one) <= 1
    assert all(isinstance(g, Grasp) for g in one)

    for bad in (0, -1, 1.5):
        with pytest.raises(HandsimError, match="n_grasps"):
            planner.plan(hand, can, bad, seed=7)

    for key, make in UNGRASPABLE.items():
        out = planner.plan(hand, make(), 1, seed=7)
        assert out == [], key
        assert isinstance(planner.reason_, str) and planner.reason_, key


# ====================================================================== schedule
def test_cooling_is_ingbers_schedule():
    t0, c, d = ANNEAL_DEFAULT.t0, ANNEAL_DEFAULT.yc, ANNEAL_DEFAULT.ydims
    assert cooling(t0, c, 0, d) == pytest.approx(t0)
    # k = 2^8 makes k^(1/8) = 2: T = t0 e^(-14)
    assert math.log(t0 / cooling(t0, c, 256, d)) == pytest.approx(2 * c)
    ks = [ANNEAL_DEFAULT.k0, 50000, 100000]
    temps = [cooling(t0, c, k, d) for k in ks]
    assert temps[0] > temps[1] > temps[2] > 0


def test_ingber_step_distribution():
    rng = np.random.default_rng(0)
    temp = 1e-4
    u = rng.random(200_000)
    y = ingber_step(u, temp)
    assert np.all(np.abs(y) <= 1.0 + 1e-12)
    assert ingber_step(np.array([1.0]), temp)[0] == pytest.approx(1.0)
    assert ingber_step(np.array([0.0]), temp)[0] == pytest.approx(-1.0)
    assert ingber_step(np.array([0.5]), temp)[0] == pytest.approx(0.0)
    assert abs(np.mean(y > 0) - 0.5) < 0.01
    # P(|y| <= a) = log(1 + a/T) / log(1 + 1/T): log-uniform between T and 1
    for a in (1e-4, 1e-3, 1e-2, 0.1, 0.5):
        expected = math.log1p(a / temp) / math.log1p(1 / temp)
        assert np.mean(np.abs(y) <= a) == pytest.approx(expected, abs=0.005)


def test_metropolis_probability():
    assert metropolis_probability(5.0, 4.0, 1e-3) == 1.0
    assert metropolis_probability(4.0, 5.0, 2.0) == pytest.approx(math.exp(-0.5))
    assert metropolis_probability(4.0, 5.0, 1e-6) < 1e-100


def test_neighbours_stay_in_range_and_wrap():
    space = StateSpace(
        lower=np.array([-1.0, -np.pi, 0.0]),
        upper=np.array([1.0, np.pi, 1.0]),
        jump=np.array([0.5, np.pi / 2, 0.5]),
        circular=np.array([False, True, False]),
    )
    rng = np.random.default_rng(1)
    x = np.array([0.99, 3.1, 0.0])
    out = neighbours(x, space, np.full(500, 1.0), rng)
    assert np.all(out >= space.lower) and np.all(out <= space.upper)
    assert np.all(out != x)  # every variable moves
    # the circular variable wraps: values near -pi appear from x = 3.1
    assert np.any(out[:, 1] < -2.5)
    cold = neighbours(x, space, np.full(500, 1e-6), rng)
    assert np.median(np.abs(cold[:, 0] - x[0])) < 0.01 * space.jump[0]


def test_axis_angle_round_trip():
    rng = np.random.default_rng(2)
    rots = Rotation.random(50, random_state=rng).as_matrix()
    states = np.zeros((50, 6))
    for i, r in enumerate(rots):
        theta, phi, alpha = state_from_rotation(r)
        assert 0.0 <= theta <= np.pi and -np.pi <= phi <= np.pi and 0.0 <= alpha <= np.pi
        states[i, 3:6] = theta, phi, alpha
    assert np.allclose(rotations_from_state(states), rots, atol=1e-9)


def test_state_distance():
    r = np.eye(3)
    flip = Rotation.from_rotvec([0, 0, np.pi]).as_matrix()
    t = np.zeros(3)
    assert state_distance(t, r, t, r, 0.05) == 0.0
    assert state_distance(t, r, t, flip, 0.05) == pytest.approx(0.5)
    assert state_distance(t, r, np.array([0.05, 0, 0]), r, 0.05) == pytest.approx(1.0)


def test_segment_distances_match_dense_sampling():
    rng = np.random.default_rng(3)
    a0, a1, b0, b1 = (rng.normal(size=(40, 3)) * 0.02 for _ in range(4))
    b1[:5] = b0[:5] + (a1[:5] - a0[:5])  # parallel pairs
    exact = segment_distances(a0, a1, b0, b1)
    s = np.linspace(0, 1, 301)
    for i in range(40):
        pa = a0[i] + s[:, None] * (a1[i] - a0[i])
        pb = b0[i] + s[:, None] * (b1[i] - b0[i])
        brute = np.linalg.norm(pa[:, None] - pb[None], axis=2).min()
        assert exact[i] <= brute + 1e-12
        assert brute - exact[i] < 2e-4


# ====================================================================== energies
def test_contact_energy_formula():
    dist = np.array([[10.0, 0.0, 20.0]])
    cos = np.array([[1.0, -1.0, 0.0]])
    # mean of (10 + 0), (0 + 100), (20 + 50)
    assert contact_energy(dist, cos)[0] == pytest.approx((10 + 100 + 70) / 3)


def test_potential_quality_factor():
    f = potential_quality_factor(
        np.array([0.0, 25.0, 50.0, 51.0, 10.0]), np.array([1.0, 1.0, 1.0, 1.0, 0.69])
    )
    assert f == pytest.approx([2.0, 1.0, 0.0, 0.0, 0.0], abs=1e-12)


def _tetrahedron(radius: float = 0.04):
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3)
    return p * radius, -p  # points on a sphere, forces towards the centre


def test_potential_quality_energy():
    points, normals = _tetrahedron()
    centre = np.zeros(3)
    full = np.full(4, 2.0)
    for dims in (3, 6):
        e = potential_quality_energy(points, normals, full, centre, 0.04, 0.6, dims)
        assert e < 0.0
        # the wrench space scales with the factors, so does epsilon
        half = potential_quality_energy(points, normals, full / 2, centre, 0.04, 0.6, dims)
        assert half == pytest.approx(e / 2, rel=1e-6)
    # fewer than 3 counting contacts (factor > 0.25): no quality, energy 1
    few = np.array([2.0, 2.0, 0.2, 0.0])
    assert potential_quality_energy(points, normals, few, centre, 0.04, 0.6) == 1.0
    # all forces along +z: the origin is outside the wrench hull
    same = np.tile([0.0, 0.0, 1.0], (4, 1))
    assert potential_quality_energy(points, same, full, centre, 0.04, 0.6) == 1.0


# ====================================================================== planner
@pytest.fixture(scope="module")
def planned(hand, can):
    planner = AnnealPlanner(steps=2000, n_close=8)
    grasps = planner.plan(hand, can, 4, seed=11)
    return planner, grasps


def test_params_stored_as_given_and_checked_at_plan_time(hand, can):
    planner = AnnealPlanner(steps=-5, energy="nope")
    assert planner.get_params()["steps"] == -5
    assert planner.get_params()["energy"] == "nope"
    with pytest.raises(HandsimError, match="steps"):
        planner.plan(hand, can, 1, seed=0)
    with pytest.raises(HandsimError, match="energy"):
        AnnealPlanner(energy="nope").plan(hand, can, 1, seed=0)
    with pytest.raises(HandsimError, match="pq_dims"):
        AnnealPlanner(pq_dims=4).plan(hand, can, 1, seed=0)
    defaults = AnnealPlanner().get_params()
    assert defaults["steps"] == 70000
    assert (defaults["t0"], defaults["k0"], defaults["yc"], defaults["hc"]) == (
        1e6,
        30000,
        7.0,
        7.0,
    )
    assert (defaults["ydims"], defaults["hdims"], defaults["err_adj"]) == (8, 8, 1e-6)


def test_annealing_lowers_the_contact_energy(planned):
    planner, _ = planned
    stats = planner.stats_
    assert stats["steps"] == 2000
    assert stats["final_k"] == 30000 + 2000
    assert stats["start_legal"] == 1.0
    assert stats["best_energy"] < 0.6 * stats["start_energy"]
    assert 0.0 < stats["time_to_best_energy_s"] <= stats["anneal_time_s"]
    assert stats["accepted"] <= stats["steps"] <= stats["proposals"]


def test_grasps_are_closed_legal_and_ranked(planned, hand, can):
    planner, grasps = planned
    assert grasps, planner.reason_
    keys = [planner._key(g.metrics) for g in grasps]
    assert keys == sorted(keys, reverse=True)
    best = planner.stats_["best_energy"]
    for g, key in zip(grasps, keys, strict=True):
        assert [r.stage for r in g.trace] == ["anneal", "contact", "force_closure"]
        pre = g.trace[0]
        # the annealed state was legal: no hand sphere inside the object
        assert min_clearance(hand, can, pre.q, pre.world_from_palm) >= -1e-9
        assert pre.scores["energy"] >= best
        assert 1 <= pre.scores["found_step"] <= pre.scores["steps"] == 2000
        assert g.contacts.n >= 3 and opposition(g.contacts)
        assert g.trace[1].scores["penetration_mm"] <= 1.0 + 1e-3
        assert g.trace[2].scores["epsilon_l1"] == pytest.approx(key[0])
        assert set(g.stage_times) == {"anneal", "contact", "force_closure"}
        assert g.params == planner.get_params()


def test_potential_quality_energy_planner_runs(hand, can):
    planner = AnnealPlanner(steps=300, energy="potential_quality", n_close=2)
    out = planner.plan(hand, can, 1, seed=5)
    assert planner.stats_["steps"] == 300
    assert planner.stats_["best_energy"] <= 1.0
    assert out or planner.reason_
