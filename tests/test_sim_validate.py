"""Grasp validation: the disturb and lift protocols on a ball (primitive sphere, and the
catalogue tennis ball).

The hand-built power grasp is :func:`handsim.sim.heuristic.power_grasp` of a 55 mm,
58 g ball (YCB racquetball-sized). Physics runs are marked slow.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from handsim.errors import HandsimError
from handsim.sim.bodies import Sphere
from handsim.sim.execute import closing_direction, planned_posture
from handsim.sim.heuristic import power_grasp
from handsim.sim.validate import DIRECTIONS, relative_motion, validate

BALL = Sphere(radius=0.0275, mass=0.058, name="ball55")


@pytest.fixture(scope="module")
def grasp(hand):
    return power_grasp(hand, BALL)


def _shifted(grasp, dz):
    t = np.array(grasp.world_from_palm, dtype=float)
    t[2, 3] += dz
    return dataclasses.replace(grasp, world_from_palm=t)


def test_relative_motion_oracle():
    a = np.eye(4)
    b = np.eye(4)
    b[:3, 3] = [0.03, 0.04, 0.0]
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    b[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    d, r = relative_motion(a, b)
    assert d == pytest.approx(50.0) and r == pytest.approx(20.0)


def test_planned_posture_prefers_q_then_maps_z(hand, grasp):
    from handsim.synergy import santello

    z = np.array([-1.0, 0.3])
    # The planned (adaptively closed) posture q wins when present ...
    g = dataclasses.replace(grasp, z=z)
    np.testing.assert_allclose(planned_posture(hand, g), grasp.q)
    # ... and z is mapped through the basis when the grasp has no q.
    g_z = dataclasses.replace(grasp, z=z, q=np.zeros(0))
    np.testing.assert_allclose(planned_posture(hand, g_z), santello(2).to_joints(z)[0])
    d = closing_direction(hand)
    assert np.abs(d).max() == pytest.approx(1.0)
    # −S[:, 0] closes: the finger flexions (mcp, pip) increase along it
    flex = [i for i, n in enumerate(hand.joint_names) if n.endswith(("_mcp", "_pip"))]
    assert np.all(d[flex] > 0)


def test_penetrating_grasp_is_rejected_without_simulation(hand, grasp):
    r = validate(hand, BALL, _shifted(grasp, -0.03))
    assert not r.success and r.status == "rejected"
    assert r.planned_penetration_mm > 10.0 and r.sim_time_s == 0.0
    assert "penetrates" in r.reason


def test_bad_protocol_is_a_clear_error(hand, grasp):
    with pytest.raises(HandsimError, match="protocol must be one of"):
        validate(hand, BALL, grasp, protocol="shake")


@pytest.mark.slow
def test_power_grasp_passes_disturb(hand, grasp):
    r = validate(hand, BALL, grasp, protocol="disturb")
    assert r.status == "ok", r.reason
    assert r.success, r.reason
    assert set(r.displacement_mm) == set(DIRECTIONS)
    assert max(r.displacement_mm.values()) < 50.0
    assert max(r.rotation_deg.values()) < 15.0
    assert r.n_contacts >= 3
    assert r.sim_time_s >= 6.0  # six directions of >= 1 s each
    assert np.isfinite(r.max_penetration_mm) and r.max_penetration_mm < 5.0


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
    from handsim.objects import load

    ball = load("ycb:tennis ball")
    g = power_grasp(hand, ball)
    held = validate(hand, ball, g, protocol="disturb")
    assert held.success, held.reason
    assert max(held.displacement_mm.values()) < 50.0
    lifted = validate(hand, ball, g, protocol="lift")
    assert lifted.success, lifted.reason
    assert max(lifted.displacement_mm.values()) < 20.0
    # the same pose with the hand open drops it
    open_hand = validate(hand, ball, dataclasses.replace(g, q=hand.pose("open")))
    assert not open_hand.success
