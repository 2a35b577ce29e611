"""Grasp-quality metrics: known answers, invariances, solver cross-checks, CLI."""

from __future__ import annotations

import concurrent.futures
import json
import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import QhullError
from scipy.spatial.transform import Rotation

from handsim import quality as Q
from handsim.cli import main
from handsim.config import GRAVITY
from handsim.contacts import Contacts, selection_matrix
from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.quality import conic as quality_conic
from handsim.quality import evaluation as quality_evaluation
from handsim.quality import hull as quality_hull

R0 = 0.05  # sphere radius (m)
O = np.zeros(3)


def on_sphere(dirs, r=R0, **kw) -> Contacts:
    """Contacts on a sphere about the origin, normals through the centre."""
    P = np.asarray(dirs, dtype=float)
    P = P / np.linalg.norm(P, axis=1)[:, None] * r
    return Contacts(P, -P, **kw)


ANTIPODAL = [[1, 0, 0], [-1, 0, 0]]
EQUATOR = [[math.cos(a), math.sin(a), 0.0] for a in 2 * np.pi * np.arange(3) / 3]
TETRA = [[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]


def fc(c: Contacts, L: float = R0) -> bool:
    return Q.force_closure(c, O, L).force_closure


def eps(c: Contacts, L: float = R0) -> float:
    return Q.hull_metrics(Q.primitive_wrenches(c, O, L)).epsilon


def random_grasp(rng: np.random.Generator, n: int, mu: float = 0.6, model="hard") -> Contacts:
    P = rng.normal(size=(n, 3))
    P = P / np.linalg.norm(P, axis=1)[:, None] * rng.uniform(0.03, 0.06, size=(n, 1))
    N = -P / np.linalg.norm(P, axis=1)[:, None] + 0.4 * rng.normal(size=(n, 3))
    return Contacts(P, N, mu=mu, model=model)


def fc_grasp(rng: np.random.Generator, n: int, mu: float = 0.6, model="hard") -> Contacts:
    """A random force-closure grasp (rejection sampling, deterministic given rng)."""
    while True:
        c = random_grasp(rng, n, mu=mu, model=model)
        if Q.force_closure(c, O, 0.05).force_closure:
            return c


def rigid(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


# ------------------------------------------------------------------- matrices


def test_grasp_matrix_is_syngrasp_definition_and_sums_wrenches():
    rng = np.random.default_rng(0)
    c = random_grasp(rng, 4, model=["soft", "hard", "soft", "hard"])
    o = np.array([0.01, 0.0, -0.02])
    G = Q.grasp_matrix(c, o)
    H = selection_matrix(c.model, c.normals)
    np.testing.assert_allclose(G, (H @ Q.grasp_matrix_complete(c.points, o).T).T)
    lam = rng.normal(size=c.n_l)
    force, torque, k = np.zeros(3), np.zeros(3), 0
    for i, m in enumerate(c.model):
        f = lam[k : k + 3]
        force += f
        torque += np.cross(c.points[i] - o, f)
        k += 3
        if m == "soft":
            torque += lam[k] * c.normals[i]
            k += 1
    np.testing.assert_allclose(G @ lam, np.r_[force, torque])
    GL = Q.grasp_matrix(c, o, 0.2)
    np.testing.assert_allclose(GL[3:], G[3:] / 0.2)
    J = rng.normal(size=(c.n_l, 15))
    S = rng.normal(size=(15, 3))
    np.testing.assert_allclose(Q.synergy_jacobian(J, S), J @ S)


# ------------------------------------------------------------------- known answers


def test_antipodal_hard_is_not_force_closure_soft_is():
    for mu in (0.2, 0.6, 1.5):
        hard = on_sphere(ANTIPODAL, mu=mu)
        assert not fc(hard) and eps(hard) == 0.0
        soft = on_sphere(ANTIPODAL, mu=mu, model="soft", torsion=0.002)
        assert fc(soft) and eps(soft) > 0
        assert Q.epsilon_soc(soft, O, R0).epsilon > 0
        assert Q.epsilon_soc(hard, O, R0).epsilon == 0.0
    assert not fc(on_sphere(ANTIPODAL, mu=0.6, model="soft", torsion=0.0))
    assert not fc(on_sphere(ANTIPODAL, mu=0.0, model="soft", torsion=0.002))


@pytest.mark.parametrize("dirs", [EQUATOR, TETRA], ids=["equator3", "tetrahedron4"])
def test_symmetric_grasps_are_force_closure_for_every_positive_mu(dirs):
    mus = [0.01, 0.05, 0.2, 0.4, 0.6, 1.0, 2.0]
    values = []
    for mu in mus:
        c = on_sphere(dirs, mu=mu)
        res = Q.force_closure(c, O, R0)
        assert res.force_closure, (mu, res)
        e = eps(c)
        assert e > 0
        assert Q.epsilon_soc(c, O, R0).epsilon >= e - 1e-7
        values.append(e)
    assert np.all(np.diff(values) > 0), values  # epsilon grows with mu
    zero = on_sphere(dirs, mu=0.0)
    assert not fc(zero) and eps(zero) == 0.0


def test_parallel_normals_on_one_face_are_never_force_closure():
    P = np.array([[0.02, 0.0, 0.0], [-0.01, 0.017, 0.0], [-0.01, -0.017, 0.0]])
    N = np.tile([0.0, 0.0, 1.0], (3, 1))
    for mu in (0.0, 0.3, 1.0, 5.0):
        for model in ("hard", "soft"):
            c = Contacts(P, N, mu=mu, model=model)
            assert not Q.force_closure(c, O, 0.03).force_closure
            assert eps(c, 0.03) == 0.0
            assert Q.epsilon_soc(c, O, 0.03).epsilon == 0.0


def test_zero_and_one_contact_are_answered_not_raised():
    for c in (Contacts(np.zeros((0, 3)), np.zeros((0, 3))), on_sphere([[0, 0, 1]])):
        r = Q.evaluate_contacts(c, centre=O, characteristic_length=R0, mass=0.1)
        assert r.force_closure is False
        assert r.epsilon_l1 == 0.0 and r.gws_volume == 0.0 and r.epsilon_soc == 0.0
        assert r.min_grip_force_n == math.inf
        assert not any(s.startswith("error") for s in r.status.values()), r.status


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 6),
    model=st.sampled_from(["hard", "soft"]),
)
def test_frictionless_hard_contacts_up_to_six_are_never_force_closure(seed, n, model):
    rng = np.random.default_rng(seed)
    c = random_grasp(rng, n, mu=0.0, model="hard")
    assert not fc(c) and eps(c) == 0.0
    # soft contacts with mu = 0 and no torsional friction either: still frictionless
    s = c.replace(model=model, torsion=0.0)
    assert not fc(s)


def test_mu_zero_counterexamples_form_closure_and_torsion():
    """Limits of "mu = 0 -> never force closure" (reported to the lead).

    Seven frictionless contacts can be in form closure (this cube grasp was found by
    a random search); and a soft finger's torsional friction is a separate
    coefficient, so four soft contacts with mu = 0 but torsion > 0 resist every
    wrench.
    """
    P = np.array(
        [
            [0.5, 0.8, 1.0],
            [-0.7, 1.0, 0.3],
            [-0.1, 1.0, -0.6],
            [0.4, -0.7, -1.0],
            [-0.4, -1.0, -0.3],
            [-1.0, -0.2, -0.3],
            [1.0, -0.3, 0.3],
        ]
    )
    N = -np.where(np.abs(P) == 1.0, P, 0.0)
    cube = Contacts(P, N, mu=0.0)
    L = math.sqrt(3.0)
    assert Q.force_closure(cube, O, L).force_closure
    assert Q.hull_metrics(Q.primitive_wrenches(cube, O, L)).epsilon > 1e-3
    assert not Q.force_closure(Contacts(P[:6], N[:6], mu=0.0), O, L).force_closure
    tet = on_sphere(TETRA, mu=0.0, model="soft", torsion=0.002)
    assert fc(tet) and Q.epsilon_soc(tet, O, R0).epsilon > 0


@pytest.mark.parametrize("model", ["soft", "hard"])
def test_min_grip_force_antipodal_is_mg_over_2mu(model):
    m, mu = 0.25, 0.4
    c = on_sphere(ANTIPODAL, mu=mu, model=model)
    r = Q.evaluate_contacts(c, centre=O, characteristic_length=R0, mass=m)
    expected = m * GRAVITY / (2 * mu)
    per = dict(zip(Q.GRIP_DIRECTION_NAMES, r.grip_force_n, strict=True))
    for d in ("+y", "-y", "+z", "-z"):  # gravity perpendicular to the contact axis
        assert per[d] == pytest.approx(expected, rel=0.01)
    for d in ("+x", "-x"):  # along the axis one finger carries the weight
        assert per[d] == pytest.approx(m * GRAVITY, rel=0.01)
    assert r.min_grip_force_n == pytest.approx(max(expected, m * GRAVITY), rel=0.01)
    assert r.to_dict()["min_grip_force_n"] == pytest.approx(r.min_grip_force_n)


def test_grip_force_impossible_direction_is_inf():
    # three contacts pushing up from below: gravity +z (pulling up) cannot be held
    P = np.array([[0.02, 0.0, 0.0], [-0.01, 0.017, 0.0], [-0.01, -0.017, 0.0]])
    c = Contacts(P, np.tile([0.0, 0.0, 1.0], (3, 1)), mu=0.5)
    g = Q.min_grip_force(c, np.array([0, 0, 0.02]), 0.03)
    per = dict(zip(Q.GRIP_DIRECTION_NAMES, g.per_weight, strict=True))
    assert per["+z"] == math.inf and per["+x"] == math.inf
    assert per["-z"] == pytest.approx(1 / 3, rel=1e-3)  # resting: each carries a third


# ------------------------------------------------------------------- invariances


def test_metrics_invariant_under_rigid_motion():
    rng = np.random.default_rng(7)
    for model in ("hard", "soft"):
        c = fc_grasp(rng, 5, mu=0.5, model=model)
        o = rng.normal(size=3) * 0.005
        base = Q.evaluate_contacts(c, centre=o, characteristic_length=0.07, mass=0.3)
        assert base.force_closure
        T = rigid(rng)
        R, t = T[:3, :3], T[:3, 3]
        R6 = np.kron(np.eye(2), R)
        moved = Q.evaluate_contacts(
            c.transformed(T),
            centre=R @ o + t,
            characteristic_length=0.07,
            mass=0.3,
            directions=Q.wrench_directions() @ R6.T,
            gravity_directions=Q.GRIP_DIRECTIONS @ R.T,
        )
        assert moved.force_closure
        assert moved.epsilon_l1 == pytest.approx(base.epsilon_l1, rel=1e-7)
        assert moved.gws_volume == pytest.approx(base.gws_volume, rel=1e-7)
        assert moved.epsilon_soc == pytest.approx(base.epsilon_soc, rel=1e-5)
        np.testing.assert_allclose(moved.grip_force_n, base.grip_force_n, rtol=1e-5)
        # pure translation with the default (world-axis) direction sets
        shifted = Q.evaluate_contacts(
            c.transformed(np.block([[np.eye(3), t[:, None]], [0, 0, 0, 1]])),
            centre=o + t,
            characteristic_length=0.07,
            mass=0.3,
        )
        assert shifted.epsilon_soc == pytest.approx(base.epsilon_soc, rel=1e-5)
        assert shifted.min_grip_force_n == pytest.approx(base.min_grip_force_n, rel=1e-5)


def test_scaling_with_characteristic_length():
    rng = np.random.default_rng(11)
    c = fc_grasp(rng, 4, mu=0.6)
    L = 0.06
    W = Q.primitive_wrenches(c, O, L)
    base = Q.hull_metrics(W)
    assert base.epsilon > 0
    # scaling the grasp and L together leaves the dimensionless metrics unchanged
    s = 3.0
    big = c.replace(points=c.points * s)
    scaled = Q.hull_metrics(Q.primitive_wrenches(big, O, L * s))
    assert scaled.epsilon == pytest.approx(base.epsilon, rel=1e-7)
    assert scaled.volume == pytest.approx(base.volume, rel=1e-7)
    assert Q.epsilon_soc(big, O, L * s).epsilon == pytest.approx(
        Q.epsilon_soc(c, O, L).epsilon, rel=1e-5
    )
    # fixed geometry: torque coordinates scale as 1/L, so the 6-volume as L^-3
    double = Q.hull_metrics(Q.primitive_wrenches(c, O, 2 * L))
    assert double.volume == pytest.approx(base.volume / 8, rel=1e-7)
    np.testing.assert_allclose(Q.primitive_wrenches(c, O, 2 * L)[:, 3:], W[:, 3:] / 2)


# ------------------------------------------------------------------- cross-checks


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 6),
    mu=st.floats(0.0, 1.5),
    model=st.sampled_from(["hard", "soft"]),
)
def test_lp_decision_agrees_with_qhull_and_soc_dominates(seed, n, mu, model):
    rng = np.random.default_rng(seed)
    c = random_grasp(rng, n, mu=mu, model=model)
    o = rng.normal(size=3) * 0.01
    L = 0.05
    closure = Q.force_closure(c, o, L)
    hull = Q.hull_metrics(Q.primitive_wrenches(c, o, L))
    assert closure.force_closure == (hull.epsilon > 0), (closure, hull)
    if n:
        soc = Q.epsilon_soc(c, o, L)
        assert soc.epsilon >= hull.epsilon - 1e-6


def test_the_nearest_facet_normals_support_the_hull_at_epsilon_and_beyond():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(10):
        W = Q.primitive_wrenches(random_grasp(rng, 4), O, 0.05)
        hull = Q.hull_metrics(W)
        if hull.epsilon <= 0:
            assert hull.nearest is None
            continue
        assert hull.nearest.shape == (Q.hull.NEAREST_FACETS, 6)
        assert np.allclose(np.linalg.norm(hull.nearest, axis=1), 1.0)
        support = (W @ hull.nearest.T).max(axis=0)  # h(u) >= epsilon for every unit u
        assert support[0] == pytest.approx(hull.epsilon, abs=1e-12)
        assert np.all(support >= hull.epsilon - 1e-12) and np.all(np.diff(support) >= -1e-12)
        checked += 1
    assert checked >= 3


def test_joggled_hull_matches_merged_hull():
    rng = np.random.default_rng(5)
    for _ in range(5):
        W = Q.primitive_wrenches(random_grasp(rng, 4), O, 0.05)
        a, b = Q.hull_metrics(W, "QJ"), Q.hull_metrics(W, "Qt")
        assert a.epsilon == pytest.approx(b.epsilon, rel=1e-8, abs=1e-10)
        assert a.volume == pytest.approx(b.volume, rel=1e-8)


def test_default_hull_matches_merged_hull_on_hard_and_soft_grasps():
    rng = np.random.default_rng(11)
    for model in ("hard", "soft"):
        for n in (3, 4, 5):
            W = Q.primitive_wrenches(random_grasp(rng, n, model=model), O, 0.05)
            a, b = Q.hull_metrics(W), Q.hull_metrics(W, "Qt")
            assert a.reason == b.reason
            assert a.epsilon == pytest.approx(b.epsilon, rel=1e-9, abs=1e-12)
            assert a.volume == pytest.approx(b.volume, rel=1e-9)


def test_hull_falls_back_to_joggled_then_merged_and_never_raises(monkeypatch):
    W = Q.primitive_wrenches(on_sphere(TETRA, mu=0.5), O, R0)
    expected = Q.hull_metrics(W, "Qt")
    real = quality_hull.ConvexHull
    calls = []

    def failing_except(allowed):
        def hull(points, qhull_options=None):
            calls.append(qhull_options)
            if qhull_options not in allowed:
                raise QhullError("QH6271 qhull precision error (simulated)")
            return real(points, qhull_options=qhull_options)

        return hull

    monkeypatch.setattr(quality_hull, "ConvexHull", failing_except({"Qt"}))
    res = Q.hull_metrics(W)
    assert calls == ["Q0", "QJ", "Qt"]
    assert res.reason == "ok"
    assert res.epsilon == pytest.approx(expected.epsilon, rel=1e-12)
    calls.clear()
    monkeypatch.setattr(quality_hull, "ConvexHull", failing_except(set()))
    res = Q.hull_metrics(W)
    assert calls == ["Q0", "QJ", "Qt"]
    assert (res.epsilon, res.volume) == (0.0, 0.0)
    assert res.reason.startswith("qhull failed: QH6271")


def test_force_closure_does_not_depend_on_earlier_solves_or_threads():
    """One HiGHS instance per thread is re-used: results must not remember earlier LPs."""
    rng = np.random.default_rng(3)
    grasps = [random_grasp(rng, n) for n in (2, 3, 4, 5, 6) for _ in range(4)]
    first = [Q.force_closure(c, O, 0.05) for c in grasps]
    assert any(r.force_closure for r in first) and not all(r.force_closure for r in first)
    backwards = [Q.force_closure(c, O, 0.05) for c in reversed(grasps)][::-1]
    with concurrent.futures.ThreadPoolExecutor(max_workers=3) as pool:
        threaded = list(pool.map(lambda c: Q.force_closure(c, O, 0.05), grasps))
    assert backwards == first  # dataclass equality: bit-identical margins
    assert threaded == first


@pytest.mark.parametrize(
    "model, mu, torsion",
    [("hard", 0.6, 0.0), ("hard", 0.0, 0.0), ("soft", 0.4, 0.003), ("soft", 0.0, 0.003)],
)
def test_epsilon_soc_reach_equals_the_primal_problem(model, mu, torsion):
    """The dual solved by epsilon_soc gives the primal reach, direction by direction.

    Oracle: ``max t  s.t.  G_L R f = t w, ||f_t|| <= mu f_n, |m_n| <= gamma f_n,
    sum f_n <= 1``, one small cvxpy problem per direction, with the torsion bound
    ``gamma = torsion`` on the local moment ``m_n`` (N m; G_L divides it by L).
    """
    import cvxpy as cp

    from handsim.contacts import tangent_frames

    rng = np.random.default_rng(7)
    L = 0.05
    for c in (fc_grasp(rng, 4, mu=max(mu, 0.6), model=model), random_grasp(rng, 3)):
        c = c.replace(mu=mu, model=model, torsion=torsion)
        res = Q.epsilon_soc(c, O, L)
        G = Q.grasp_matrix(c, O, L) @ Q.local_rotation(c, tangent_frames(c.points, c.normals, O))
        for k in range(0, len(res.directions), 5):
            f = cp.Variable(c.n_l)
            t = cp.Variable()
            cons = [G @ f == t * res.directions[k]]
            row, normal = 0, []
            for m in c.model:
                cons.append(cp.norm(f[row + 1 : row + 3]) <= mu * f[row])
                normal.append(f[row])
                if m == "soft":
                    cons.append(cp.abs(f[row + 3]) <= torsion * f[row])
                    row += 1
                row += 3
            cons.append(sum(normal) <= 1)
            cp.Problem(cp.Maximize(t), cons).solve(solver="CLARABEL")
            assert res.reach[k] == pytest.approx(max(float(t.value), 0.0), abs=1e-6)


def test_soft_torsion_reach_matches_the_l1_convention():
    """Two antipodal soft contacts resist a pure moment about their axis with
    torsion / L per unit total normal force, in the exact-cone problem as in the L1
    primitive wrenches (moment ``torsion n_i / L``)."""
    L, torsion = 0.05, 0.002
    c = on_sphere(ANTIPODAL, mu=0.6, model="soft", torsion=torsion)
    axis = c.points[0] / np.linalg.norm(c.points[0])
    w = np.r_[np.zeros(3), axis]
    res = Q.epsilon_soc(c, O, L, directions=w[None, :])
    assert res.reach[0] == pytest.approx(torsion / L, rel=1e-4)
    W = Q.primitive_wrenches(c, O, L)
    assert float(np.max(W @ w)) == pytest.approx(torsion / L, rel=1e-9)


def test_cvxpy_problems_are_dpp_and_compiled_once():
    c = on_sphere(TETRA, mu=0.5)
    Q.epsilon_soc(c, O, R0)
    Q.min_grip_force(c, O, R0)
    key = ("epsilon_soc", c.model, len(Q.wrench_directions()))
    first = quality_conic._CACHE[key]["problem"]
    assert first.is_dpp()
    Q.epsilon_soc(c.replace(mu=0.9), O, R0)
    assert quality_conic._CACHE[key]["problem"] is first
    assert quality_conic._CACHE[("grip", c.model, 6)]["problem"].is_dpp()


def test_wrench_directions_are_unit_and_symmetric():
    D = Q.wrench_directions()
    assert D.shape == (44, 6)
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 1.0)
    for d in D:  # every direction's opposite is in the set
        assert np.min(np.linalg.norm(D + d, axis=1)) < 1e-12


# ------------------------------------------------------------------- synergies


def test_fully_actuated_antipodal_margin_known_answer():
    m, mu, fmax = 0.1, 0.5, 30.0
    c = on_sphere(ANTIPODAL, mu=mu, model="soft")
    J = np.random.default_rng(2).normal(size=(c.n_l, 15)) * 0.05
    w = np.r_[0.0, 0.0, -m * GRAVITY, 0.0, 0.0, 0.0]
    res = Q.synergy_force_distribution(c, O, R0, J, None, w, f_max=fmax)
    assert res.feasible
    # both fingers squeeze at f_max; each carries half the weight by friction
    assert res.margin == pytest.approx(fmax - m * GRAVITY / (2 * mu), rel=1e-5)
    G = Q.grasp_matrix(c, O)
    np.testing.assert_allclose(G @ res.forces, -w, atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_synergy_constrained_set_is_never_larger_than_fully_actuated(seed):
    rng = np.random.default_rng(seed)
    c = fc_grasp(rng, 4, mu=0.6)
    o = np.zeros(3)
    assert Q.force_closure(c, o, 0.05).force_closure
    J = rng.normal(size=(c.n_l, 15)) * 0.05
    w = np.r_[0.0, 0.0, -0.2 * GRAVITY, 0.0, 0.0, 0.0]
    full = Q.synergy_force_distribution(c, o, 0.05, J, np.eye(15), w)
    G = Q.grasp_matrix(c, o)
    for k in (1, 2, 4):
        S = rng.normal(size=(15, k))
        syn = Q.synergy_force_distribution(c, o, 0.05, J, S, w)
        assert syn.n_internal <= min(k, full.n_internal)
        assert syn.margin <= full.margin + 1e-6
        assert (not syn.feasible) or full.feasible
        # the synergy-controllable internal forces lie inside the fully actuated ones
        Kc = np.eye(c.n_l) * Q.CONTACT_STIFFNESS
        maps_s = Q.quasistatic_maps(G, J, S, Kc, np.eye(15), np.eye(k))
        maps_f = Q.quasistatic_maps(G, J, np.eye(15), Kc, np.eye(15), np.eye(15))
        np.testing.assert_allclose(G @ maps_s.P, 0, atol=1e-9 * np.abs(maps_s.P).max())
        Ef = maps_f.E
        resid = maps_s.E - Ef @ (Ef.T @ maps_s.E)
        assert np.abs(resid).max() < 1e-8


# ------------------------------------------------------------------- kinematics


def test_kinematic_indices_known_answers():
    c = on_sphere(TETRA, mu=0.5)
    G = Q.grasp_matrix(c, O, R0)
    k = Q.kinematic_indices(G, G.T)  # J = G^T: H_O = I
    assert k.dtsc == pytest.approx(1.0) and k.mev == pytest.approx(1.0)
    assert k.uot == pytest.approx(1.0)
    s = np.linalg.svd(G, compute_uv=False)
    assert k.sigma_min_g == pytest.approx(s[-1]) and k.isotropy == pytest.approx(s[-1] / s[0])
    rng = np.random.default_rng(4)
    J = rng.normal(size=(c.n_l, 15))
    k = Q.kinematic_indices(G, J)
    HO = np.linalg.pinv(G.T) @ J
    sh = np.linalg.svd(HO, compute_uv=False)
    assert k.dtsc == pytest.approx(sh[-1])
    assert k.uot == pytest.approx(sh[0] / sh[-1])
    assert k.mev == pytest.approx(math.sqrt(np.linalg.det(HO @ HO.T)))
    bad = Q.kinematic_indices(Q.grasp_matrix(on_sphere(ANTIPODAL), O, R0), np.ones((6, 15)))
    assert math.isnan(bad.dtsc) and bad.reason == "rank G < 6"


# ------------------------------------------------------------------- evaluate / batch


class FakeHand:
    """Duck-typed Hand: a fixed random Jacobian per contact; records the call."""

    n_dof = 15

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)
        self.calls = []

    def jacobian(self, q, links, points, world_from_palm=None):
        self.calls.append((np.array(q), tuple(links), np.array(points)))
        return self.rng.normal(size=(len(links), 6, 15)) * 0.05


def _grasp_and_object(model="hard"):
    c = on_sphere(TETRA, mu=0.6, model=model).replace(
        links=("thumb_distal", "index_distal", "middle_distal", "ring_distal")
    )
    grasp = Grasp(object_from_palm=np.eye(4), q=np.zeros(15), contacts=c, mu=c.mu)
    obj = SimpleNamespace(mass=0.2, center_mass=np.zeros(3), characteristic_length=0.06)
    return grasp, obj


def test_evaluate_with_a_duck_typed_hand():
    grasp, obj = _grasp_and_object()
    hand = FakeHand()
    basis = SimpleNamespace(S=np.random.default_rng(1).normal(size=(15, 3)), k=3)
    r = Q.evaluate(hand, obj, grasp, mu=0.8, basis=basis)
    assert hand.calls and hand.calls[0][1] == grasp.contacts.links
    assert r.mu == 0.8 and r.characteristic_length == 0.06
    assert r.force_closure and r.epsilon_soc >= r.epsilon_l1 > 0
    assert r.status["kinematic"] == "ok" and math.isfinite(r.kinematics.dtsc)
    assert r.synergy is not None and r.synergy.n_internal <= 3
    assert set(r.time_s) == set(Q.METRICS)
    d = r.to_dict()
    json.dumps(d)  # JSON-safe
    for key in ("force_closure", "epsilon_l1", "epsilon_soc", "gws_volume", "min_grip_force_n"):
        assert key in d


def test_batch_matches_serial():
    rng = np.random.default_rng(9)
    jobs = [
        {"contacts": random_grasp(rng, 4), "centre": O, "characteristic_length": 0.05, "mass": 0.1}
        for _ in range(4)
    ]
    serial = Q.evaluate_batch(jobs, workers=1)
    pooled = Q.evaluate_batch(jobs, workers=2, chunksize=1)
    for a, b in zip(serial, pooled, strict=True):
        assert a.force_closure == b.force_closure
        assert a.epsilon_l1 == pytest.approx(b.epsilon_l1)
        assert a.epsilon_soc == pytest.approx(b.epsilon_soc, rel=1e-6)
    with pytest.raises(HandsimError, match="workers"):
        Q.evaluate_batch(jobs, workers=0)


def test_evaluate_contacts_rejects_bad_input():
    c = on_sphere(TETRA)
    with pytest.raises(HandsimError, match="characteristic_length"):
        Q.evaluate_contacts(c, centre=O, characteristic_length=-1)
    with pytest.raises(HandsimError, match="centre"):
        Q.evaluate_contacts(c, centre=[0, 0])
    with pytest.raises(HandsimError, match=r"J must be"):
        Q.evaluate_contacts(c, J=np.zeros((5, 15)))
    with pytest.raises(HandsimError, match="metrics"):
        Q.evaluate_contacts(c, metrics=["nope"])


# ------------------------------------------------------------------- CLI


def test_cli_quality_prints_metrics_json(tmp_path, capsys):
    f = tmp_path / "contacts.json"
    c = on_sphere(ANTIPODAL)
    f.write_text(json.dumps({"points": c.points.tolist(), "normals": c.normals.tolist()}))
    assert main(["quality", str(f), "--model", "soft", "--mu", "0.5", "--mass-kg", "0.1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["force_closure"] is True and out["model"] == "soft" and out["mu"] == 0.5
    # equal here (the torsion about the contact axis limits both); Clarabel tolerance
    assert out["epsilon_l1"] > 0 and out["epsilon_soc"] >= out["epsilon_l1"] - 1e-6
    assert out["grip_force_n"]["+z"] == pytest.approx(0.1 * GRAVITY / (2 * 0.5), rel=0.01)
    assert out["characteristic_length_m"] == pytest.approx(R0)
    assert main(["quality", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["force_closure"] is False and out["min_grip_force_n"] is None


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        ({"points": [[0, 0, 0]], "normals": [[0, 0, 0]]}, "normals must be non-zero"),
        ({"points": [[0, 0, 0]]}, "normals"),
        ({"points": [[0, 0, 0]], "normals": [[1, 0, 0]], "mu": -1}, "mu must be"),
    ],
)
def test_cli_quality_bad_input_is_one_line(tmp_path, capsys, payload, message):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(payload))
    assert main(["quality", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_evaluate_with_the_real_hand():
    """Integration with handsim.Hand: J rows are the fingertip velocities (finite diff)."""
    import handsim
    from handsim.synergy import santello

    hand = handsim.load_hand("hand15")
    q = hand.pose("power")
    P, N = hand.keypoints(q)
    tips = slice(0, 5)
    c = Contacts(
        P[tips],
        N[tips],
        links=hand.keypoint_links[tips],
        keypoints=hand.keypoint_names[tips],
        model="soft",
    )
    centre = P[tips].mean(axis=0)
    obj = SimpleNamespace(
        mass=0.15,
        center_mass=centre,
        characteristic_length=float(np.max(np.linalg.norm(P[tips] - centre, axis=1))),
    )
    grasp = Grasp(object_from_palm=np.eye(4), q=q, contacts=c, contact_model="soft")
    basis = santello(3)
    inputs = Q.grasp_inputs(hand, obj, grasp, basis=basis)
    J = inputs["J"]
    assert J.shape == (c.n_l, 15)
    h = 1e-6
    for j in range(15):
        dq = np.zeros(15)
        dq[j] = h
        dP = (hand.keypoints(q + dq)[0][tips] - hand.keypoints(q - dq)[0][tips]) / (2 * h)
        rows = np.array([4 * i + np.arange(3) for i in range(5)])  # soft: 4 rows per contact
        np.testing.assert_allclose(J[rows, j], dP, atol=1e-6)
    r = Q.evaluate(hand, obj, grasp, basis=basis)
    assert r.status["kinematic"] == "ok" and r.kinematics.dtsc > 0
    assert r.synergy is not None and r.synergy.n_internal <= 3
    assert r.epsilon_soc >= r.epsilon_l1 >= 0
    assert not any(s.startswith("error") for s in r.status.values()), r.status


def test_report_module_imports_no_solver():
    """handsim.quality.report is plain data: importing it loads no solver or qhull."""
    code = (
        "import sys, handsim.quality.report; "
        "print(sorted(m for m in ('cvxpy', 'highspy', 'scipy.spatial') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_package_exports_every_public_name():
    for name in Q.__all__:
        assert getattr(Q, name) is not None
    assert Q.evaluate is quality_evaluation.evaluate  # a function, not the submodule
    with pytest.raises(AttributeError, match="no_such_metric"):
        _ = Q.no_such_metric
