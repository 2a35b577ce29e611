"""The glove's drives in PyBullet: one effect per test (slow: physics)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from handsim.glove.bench import Bench
from handsim.glove.estimators import BacklashModel
from handsim.hand import load_hand
from handsim.sim.actuators import default_drives

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hand():
    return load_hand("hand15")


def lossless(hand, **kw):
    return tuple(d.replace(efficiency=1.0, **kw) for d in default_drives(hand))


def test_dead_band_width_is_recovered_from_no_load_identification(hand):
    # no gravity, no transmission loss: the identified gap is the drive's backlash
    for width in (0.6e-3, 1.5e-3):
        bench = Bench(
            drives=lossless(hand, backlash=width),
            ident_amplitudes=(0.003, 0.006),
            ident_cycles=2,
            ident_sets=1,
            gravity=False,
        )
        table = bench.identification(hand)
        model = BacklashModel().fit(bench.spec(hand), table["motor_m"], table["theta_rad"])
        assert model.width_ == pytest.approx(width, rel=0.08)
        assert model.alpha_ == pytest.approx(1.0, abs=0.03)


def _contact_moment(session) -> float:
    """Moment (N·m) of the load cell's contact forces on the finger about the MCP axis."""
    c, body = session.world.client, session.sim_hand.body
    j = session.sim_hand.bh.joint_index["index_mcp"]
    ls = p.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=c)
    axis = np.reshape(p.getMatrixFromQuaternion(ls[5]), (3, 3)) @ np.array(
        p.getJointInfo(body, j, physicsClientId=c)[13]
    )
    total = 0.0
    for pt in p.getContactPoints(body, session.cell.body, physicsClientId=c):
        r = np.array(pt[5]) - np.array(ls[4])
        f = pt[9] * np.array(pt[7]) + pt[10] * np.array(pt[11]) + pt[12] * np.array(pt[13])
        total += float(np.cross(r, f) @ axis)
    return -total


@pytest.mark.parametrize("spring_n", [8.0, 30.0])
def test_spring_torque_balances_the_contact_moment(hand, spring_n):
    # the drive's torque reaches the joint as a torque: at rest against the load cell
    # the contact moment about the MCP equals k·compression·ds/dθ (no loss)
    bench = Bench(drives=lossless(hand), gravity=False)
    theta_c = math.radians(19.0)
    with bench.session(hand) as s:
        s.add_load_cell(theta_c)
        s.place_finger(theta_c - math.radians(2.0))
        spec = s.spec
        from handsim.sim.actuators import contact_motor_position

        s.drive.command("index", float(contact_motor_position(spec, theta_c, spring_n)))
        s.step(240)
        st = s.drive.state("index")
        assert st.force == pytest.approx(spring_n, rel=0.05)
        assert _contact_moment(s) == pytest.approx(st.torque, rel=0.03)


def test_drive_only_takes_over_its_own_finger(hand):
    bench = Bench(gravity=False)
    with bench.session(hand) as s:
        s.place_finger(math.radians(8.0))
        q0 = s.sim_hand.q()
        names = list(hand.joint_names)
        s.drive.command("index", s.drive.state("index").motor + 0.004)
        s.step(120)
        q1 = s.sim_hand.q()
        assert q1[names.index("index_mcp")] > q0[names.index("index_mcp")] + math.radians(5)
        for j in ("middle_mcp", "ring_mcp", "thumb_2"):  # still on SimHand's servos
            assert q1[names.index(j)] == pytest.approx(q0[names.index(j)], abs=math.radians(1))
        q20 = s.sim_hand.joint_positions()
        pip, dip = (hand.all_joint_names.index(n) for n in ("index_pip", "index_dip"))
        assert q20[dip] == pytest.approx(2.0 / 3.0 * q20[pip], abs=0.02)  # DIP coupling kept


def test_sensor_noise_is_seeded(hand):
    bench = Bench(gravity=False)

    def readings(seed):
        with bench.session(hand, seed=seed) as s:
            s.place_finger(0.2)
            s.step(5)
            return np.array([s.drive.read("index").theta for _ in range(50)]), s.drive.state(
                "index"
            ).theta

    a, true_a = readings(3)
    b, _ = readings(3)
    c, _ = readings(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a - true_a) == pytest.approx(math.radians(0.1), rel=0.4)


def test_slip_trial_is_deterministic(hand):
    from handsim.glove.placements import load_grasps
    from handsim.glove.slip import SlipPolicy, run_trial
    from handsim.objects import load

    _, objects = load_grasps()
    ball = next(o for o in objects if o.role == "ball")
    obj = load(ball.spec)
    a = run_trial(hand, obj, ball.grasps[0], SlipPolicy(), seed=1)
    b = run_trial(hand, obj, ball.grasps[0], SlipPolicy(), seed=1)
    assert a.status == "ok"
    assert (a.success, a.drift_mm, a.n_detections, a.final_force_n) == (
        b.success,
        b.drift_mm,
        b.n_detections,
        b.final_force_n,
    )
    assert a.final_force_n == pytest.approx(3.0 + a.n_increments * 1.0)
