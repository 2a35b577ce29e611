"""GraspIt!'s simulated-annealing planner (the conformance check of every planner is
tests/test_planners.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handsim.errors import HandsimError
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


@pytest.fixture(scope="module")
def can():
    """The catalogue's tomato soup can (object frame at its centre of mass)."""
    from handsim.objects import load

    return load("ycb:005_tomato_soup_can")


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
    grasps = planner.plan(hand, can, 4, seed=12)
    return planner, grasps


def test_params_stored_as_given_and_checked_at_plan_time(hand, can):
    planner = AnnealPlanner(steps=-5, energy="nope")
    assert planner.get_params()["steps"] == -5
    assert planner.get_params()["energy"] == "nope"
    with pytest.raises(HandsimError, match="steps must be an integer >= 1, got -5"):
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
    _, result = planned
    stats = result.stats
    assert stats["steps"] == 2000
    assert stats["final_k"] == 30000 + 2000
    assert stats["start_legal"] == 1.0
    assert stats["best_energy"] < 0.6 * stats["start_energy"]
    assert 0.0 < stats["time_to_best_energy_s"] <= stats["anneal_time_s"]
    assert stats["accepted"] <= stats["steps"] <= stats["proposals"]


def test_grasps_are_closed_legal_and_ranked(planned, hand, can):
    planner, grasps = planned
    assert grasps, grasps.reason
    keys = [planner._key(g.metrics) for g in grasps]
    assert keys == sorted(keys, reverse=True)
    best = grasps.stats["best_energy"]
    for g, key in zip(grasps, keys, strict=True):
        assert [r.stage for r in g.trace] == ["anneal", "contact", "force_closure"]
        pre = g.trace[0]
        # the annealed state was legal: no hand sphere inside the object
        assert min_clearance(hand, can, pre.q, pre.object_from_palm) >= -1e-9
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
    assert out.stats["steps"] == 300
    assert out.stats["best_energy"] <= 1.0
    assert out or out.reason
