"""Grasp validation: the disturb and lift protocols on a ball (primitive sphere, and the
catalogue tennis ball).

The hand-built power grasp is :func:`handsim.sim.heuristic.power_grasp` of a 55 mm,
58 g ball (YCB racquetball-sized). Physics runs are marked slow.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p
import pytest

from handsim.errors import HandsimError
from handsim.objects import load
from handsim.sim.config import SimConfig
from handsim.sim.execute import closing_direction, grasp_basis, squeeze_posture
from handsim.sim.heuristic import power_grasp
from handsim.sim.validate import DIRECTIONS, relative_motion, validate
from handsim.synergy import fit, santello

BALL = load("primitive:sphere:0.0275:0.058")


@pytest.fixture(scope="module")
def grasp(hand):
    return power_grasp(hand, BALL)


def _shifted(grasp, dz):
    t = np.array(grasp.object_from_palm, dtype=float)
    t[2, 3] += dz
    return dataclasses.replace(grasp, object_from_palm=t)


def test_relative_motion_oracle():
    a = np.eye(4)
    b = np.eye(4)
    b[:3, 3] = [0.03, 0.04, 0.0]
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    b[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    d, r = relative_motion(a, b)
    assert d == pytest.approx(50.0) and r == pytest.approx(20.0)


def test_the_squeeze_follows_the_grasps_own_basis(hand, grasp, tmp_path):
    d = closing_direction(santello(1, hand))
    assert np.abs(d).max() == pytest.approx(1.0)
    # −S[:, 0] closes: the finger flexions (mcp, pip) increase along it
    flex = [i for i, n in enumerate(hand.joint_names) if n.endswith(("_mcp", "_pip"))]
    assert np.all(d[flex] > 0)
    assert grasp_basis(grasp).k == 15  # no synergy command: the full basis
    # a grasp planned in a fitted basis is squeezed along that basis, not Santello's
    rng = np.random.default_rng(0)
    postures = hand.pose("open") + rng.normal(scale=0.2, size=(40, 15)) * np.linspace(1, 0.1, 15)
    fitted = fit(np.clip(postures, hand.lower, hand.upper), k=3)
    path = fitted.save(tmp_path / "fitted.npz")
    g = dataclasses.replace(grasp, basis=str(path), k=3, z=np.zeros(3))
    assert np.allclose(grasp_basis(g).S, fitted.S)
    q_sq = squeeze_posture(hand, grasp.q, 0.3, grasp_basis(g))
    expected = np.clip(grasp.q + 0.3 * closing_direction(fitted), hand.lower, hand.upper)
    assert np.allclose(q_sq, expected)
    assert not np.allclose(q_sq, squeeze_posture(hand, grasp.q, 0.3, santello(3, hand)))


def test_the_simulator_uses_the_grasps_friction(hand, grasp):
    """A grasp scored at μ = 0.3 is simulated at μ = 0.3 (config.mu overrides it)."""
    seen = []

    def friction(ev):
        if not seen:
            info = p.getDynamicsInfo(ev.obj.body, -1, physicsClientId=ev.world.client)
            seen.append(info[1])

    short = SimConfig(disturb_time=0.05)
    validate(hand, BALL, dataclasses.replace(grasp, mu=0.3), config=short, observer=friction)
    assert seen == [pytest.approx(0.3)]
    seen.clear()
    validate(
        hand,
        BALL,
        dataclasses.replace(grasp, mu=0.3),
        config=short.replace(mu=0.9),
        observer=friction,
    )
    assert seen == [pytest.approx(0.9)]


def test_penetrating_grasp_is_rejected_without_simulation(hand, grasp):
    r = validate(hand, BALL, _shifted(grasp, -0.03))
    assert not r.success and r.status == "rejected"
    assert r.planned_penetration_mm > 10.0 and r.sim_time_s == 0.0
    assert "penetrates" in r.reason


def test_bad_protocol_is_a_clear_error(hand, grasp):
    with pytest.raises(HandsimError, match="protocol must be one of"):
        validate(hand, BALL, grasp, protocol="shake")


LENIENT = SimConfig.preset("lenient")


@pytest.mark.slow
def test_power_grasp_passes_the_lenient_disturb_and_the_strict_one_measures_more(hand, grasp):
    r = validate(hand, BALL, grasp, protocol="disturb", config=LENIENT)
    assert r.status == "ok", r.reason
    assert r.success, r.reason
    assert set(r.displacement_mm) == set(DIRECTIONS)
    assert max(r.displacement_mm.values()) < 50.0
    assert max(r.rotation_deg.values()) < 15.0
    assert r.n_contacts >= 3
    assert r.sim_time_s >= 6.0  # six directions of >= 1 s each
    assert np.isfinite(r.max_penetration_mm) and r.max_penetration_mm < 5.0
    # strict: from the planned pose (closing's own motion counts), 2 s pushes
    strict = validate(hand, BALL, grasp, protocol="disturb")
    assert max(strict.rotation_deg.values()) > max(r.rotation_deg.values())


@pytest.mark.slow
def test_same_pose_with_open_hand_fails_and_is_deterministic(hand, grasp):
    g = dataclasses.replace(grasp, q=hand.pose("open"))
    r1 = validate(hand, BALL, g)
    r2 = validate(hand, BALL, g)
    assert r1.status == "ok" and not r1.success
    assert max(r1.displacement_mm.values()) >= 50.0
    a, b = r1.to_dict(), r2.to_dict()
    a.pop("wall_time_s")
    b.pop("wall_time_s")
    assert a == b


@pytest.mark.slow
def test_grasp_above_the_object_fails(hand, grasp):
    r = validate(hand, BALL, _shifted(grasp, 0.05))
    assert r.status == "ok" and not r.success
    assert r.n_contacts == 0
    assert "slipped" in r.reason


@pytest.mark.slow
def test_coupling_error_while_closing_on_the_ball(hand, grasp):
    """The close stage (targets moving from the open to the planned posture)."""
    from handsim.sim.execute import StepEvent

    worst = {"close": 0.0, "all": 0.0}
    nan = []

    def observer(ev: StepEvent):
        e = ev.hand.coupling_error()
        if not np.isfinite(e) or not np.all(np.isfinite(ev.obj.pose())):
            nan.append(ev.stage)
        if ev.stage in ("approach", "close"):
            worst["close"] = max(worst["close"], e)
        worst["all"] = max(worst["all"], e)

    r = validate(hand, BALL, grasp, observer=observer)
    assert not nan
    assert worst["close"] <= 0.06
    assert r.coupling_error_rad >= worst["close"]
    assert r.coupling_error_hold_rad >= r.coupling_error_rad


@pytest.mark.slow
def test_lift_protocol_reports_each_phase(hand, grasp):
    r = validate(hand, BALL, _shifted(grasp, 0.05), protocol="lift")
    assert r.status == "ok" and not r.success
    assert set(r.displacement_mm) == {"lift", "hold", "shake"}
    # the hand rose 15 cm without the ball: the ball stayed on the table
    assert r.displacement_mm["lift"] == pytest.approx(150.0, abs=10.0)


@pytest.mark.slow
def test_power_grasp_of_the_catalogue_tennis_ball_passes_disturb_and_lift(hand):
    """The YCB-like tennis ball (convex decomposition, real mass), not a primitive."""
    ball = load("ycb:tennis ball")
    g = power_grasp(hand, ball)
    held = validate(hand, ball, g, protocol="disturb", config=LENIENT)
    assert held.success, held.reason
    assert max(held.displacement_mm.values()) < 50.0
    lifted = validate(hand, ball, g, protocol="lift", config=LENIENT)
    assert lifted.success, lifted.reason
    assert max(lifted.displacement_mm.values()) < 20.0
    # the same pose with the hand open drops it
    open_hand = validate(hand, ball, dataclasses.replace(g, q=hand.pose("open")))
    assert not open_hand.success
    # strict: the motion counts from the planned pose, so what closing the hand-written
    # posture does to the ball counts too; at the default 400 solver iterations it stays
    # within the limits (at the earlier 100 the ball turned past 15°: docs/simulation.md)
    strict = validate(hand, ball, g, protocol="disturb")
    assert strict.success, strict.reason
    assert max(strict.rotation_deg.values()) < 15.0
    # and with the lenient 0.3 rad squeeze the fingers sink deeper than 5 mm into it
    # while lifting, which fails the strict run-penetration bound
    deep = SimConfig().replace(grip="squeeze", squeeze_rad=0.3)
    strict_lift = validate(hand, ball, g, protocol="lift", config=deep)
    assert not strict_lift.success and "penetrated" in strict_lift.reason


def test_presets_and_the_bench_table():
    strict, lenient, dex = (SimConfig.preset(n) for n in ("strict", "lenient", "dexgraspbench"))
    assert strict == SimConfig()
    assert (strict.reference, strict.disturb_time, strict.grip) == ("planned", 2.0, "press")
    assert (lenient.reference, lenient.disturb_time, lenient.grip) == ("closed", 1.0, "squeeze")
    assert dex.torsional_friction == 0.02 and dex.mu == 0.6
    assert SimConfig.from_dict({"preset": "lenient", "disturb_time": 3.0}).disturb_time == 3.0
    with pytest.raises(HandsimError, match="preset must be one of"):
        SimConfig.preset("soft")


def test_the_force_grip_presses_the_planned_contacts_with_their_torques(hand):
    """grip = "force": each loaded joint's cap is its share of τ = Jᵀ f for the planned
    contacts at grip_safety × the minimum grip force; unloaded joints keep theirs."""
    import planners
    from handsim.sim.execute import grip_targets

    ball = load("ycb:055_baseball")
    g = planners.get("synergy").plan(hand, ball, 1, seed=0)[0]
    cfg = SimConfig(grip="force")
    target, caps = grip_targets(hand, ball, g, cfg, grasp_basis(g))
    c = g.contacts
    jac = hand.jacobian(g.q, list(c.links), c.points, g.object_from_palm)[:, :3, :]
    total = cfg.grip_safety * g.metrics.min_grip_force_n
    tau = np.einsum("nij,ni->j", jac, c.normals * total / c.n)
    loaded = np.abs(tau) > 1e-4
    assert loaded.any() and np.allclose(caps[loaded], np.abs(tau[loaded]))
    assert np.all(np.isinf(caps[~loaded]))
    assert np.allclose(target[~loaded], g.q[~loaded])
    assert np.all(np.sign(target - g.q)[loaded] == np.sign(tau[loaded]))
    pressed, none = grip_targets(hand, ball, g, SimConfig(), grasp_basis(g))
    assert none is None  # pressing keeps the configured caps
    step = pressed - g.q  # squeeze_rad in τ's direction on the joints τ loads
    pressing = np.abs(tau) > 0.01 * np.abs(tau).max()
    free = (pressed > hand.lower) & (pressed < hand.upper)  # not clipped at a limit
    assert np.allclose(np.abs(step[pressing & free]), SimConfig().squeeze_rad)
    assert np.all(step[~pressing] == 0) and (pressing & free).any()
    assert np.all(np.sign(step[pressing & free]) == np.sign(tau[pressing & free]))
    squeezed, none = grip_targets(hand, ball, g, SimConfig.preset("lenient"), grasp_basis(g))
    assert none is None and np.allclose(squeezed, squeeze_posture(hand, g.q, 0.3, grasp_basis(g)))
