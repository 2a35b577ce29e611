"""The glove's drive model, estimators, tables and CLI wiring (no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handsim.errors import HandsimError
from handsim.glove.control import ForceController
from handsim.glove.estimators import (
    BacklashModel,
    LassoPredictor,
    lambda_sweep,
    order_sweep,
    pick_lambda,
    pick_order,
    play,
    sensor_variance,
)
from handsim.glove.placements import GLOVE_OBJECTS, load_grasps
from handsim.glove.slip import SlipPolicy, trial_plan
from handsim.glove.tables import read_csv, write_csv
from handsim.sim.actuators import (
    LSEA_MAX_SPEED,
    RSEA_STIFFNESS,
    SEASpec,
    SensorSpec,
    contact_motor_position,
    dead_band,
    default_drives,
    encoder_step,
    output_angle,
    output_position,
    output_ratio,
    spring_force,
)


def index_spec(**kw) -> SEASpec:
    return SEASpec(name="index", joint="index_mcp", center=0.38, **kw)


def test_seed_component_numbers():
    # seed 002 Sec. II-C: 5.5 N/mm wave spring, 40 N load, v_o = l n_m / (60 i)
    spec = index_spec()
    assert spec.stiffness == pytest.approx(5500.0)
    assert spec.max_force == pytest.approx(40.0)
    assert LSEA_MAX_SPEED == pytest.approx(0.020 * 32300 / (60 * 380))
    assert RSEA_STIFFNESS == pytest.approx(1.85e-3 / math.radians(1.0))
    # encoder: 12 counts per motor revolution through 380:1 and a 20 mm lead
    assert encoder_step(spec, SensorSpec()) == pytest.approx(0.020 / (12 * 380))


def test_dead_band_is_zero_inside_the_gap_and_unit_slope_outside():
    x = np.array([-2e-3, -5e-4, -1e-4, 0.0, 3e-4, 5e-4, 2e-3])
    out = dead_band(x, 1e-3)
    np.testing.assert_allclose(out, [-1.5e-3, 0, 0, 0, 0, 0, 1.5e-3], atol=1e-15)


def test_spring_force_against_displacement_is_k_beyond_the_gap():
    spec = index_spec(backlash=1e-3)
    theta = 0.3
    s = output_position(spec, theta)
    for comp in (0.0, 1e-3, 2.5e-3):
        d = s + 0.5e-3 + comp
        assert spring_force(spec, d, theta) == pytest.approx(spec.stiffness * comp, abs=1e-9)
    assert spring_force(spec, s + 0.4e-3, theta) == 0.0  # inside the dead band
    # and the inverse used by the controllers
    d = contact_motor_position(spec, theta, 12.0)
    assert spring_force(spec, d, theta) == pytest.approx(12.0)


@pytest.mark.parametrize("kind", ["linear", "rotary"])
def test_output_kinematics_are_consistent(kind):
    spec = SEASpec(name="x", joint="j", kind=kind, closing_sign=-1.0, center=0.2, lever=0.03)
    th = np.linspace(-0.5, 0.9, 15)
    np.testing.assert_allclose(output_angle(spec, output_position(spec, th)), th, atol=1e-12)
    h = 1e-6
    fd = (output_position(spec, th + h) - output_position(spec, th - h)) / (2 * h)
    np.testing.assert_allclose(output_ratio(spec, th), fd, rtol=1e-6)


@pytest.mark.parametrize(
    ("field", "value"),
    [("stiffness", 0.0), ("backlash", -1e-3), ("efficiency", 1.2), ("kind", "hydraulic")],
)
def test_bad_drive_parameters_are_named(field, value):
    with pytest.raises(HandsimError, match=field if field != "kind" else "kind"):
        index_spec(**{field: value})


def test_default_drives_follow_the_open_to_power_direction():
    from handsim.hand import load_hand

    hand = load_hand("hand15")
    drives = {d.name: d for d in default_drives(hand)}
    assert set(drives) == {"thumb", "thenar", "index", "middle", "ring", "little"}
    names = list(hand.joint_names)
    q0, q1 = hand.pose("open"), hand.pose("power")
    idx = drives["index"]
    ((pip, ratio),) = idx.followers
    j, f = names.index(idx.joint), names.index(pip)
    assert ratio == pytest.approx((q1[f] - q0[f]) / (q1[j] - q0[j]))
    assert drives["thumb"].closing_sign == -1.0  # thumb_2 decreases as the thumb closes
    assert drives["thenar"].kind == "rotary"


def test_backlash_model_recovers_slope_and_offsets_from_synthetic_no_load_data():
    spec = index_spec()
    t = np.linspace(0, 12, 1500)
    d = np.concatenate(
        [a * (1 - np.cos(2 * np.pi * t[:500] / 1.0)) / 2 for a in (3e-3, 6e-3, 8e-3)]
    )
    d = d - 5e-3
    alpha, p_push, p_pull = 0.97, 0.6e-3, -0.4e-3
    s = play(d, alpha, p_push, p_pull)
    rng = np.random.default_rng(0)
    theta = output_angle(spec, s) + rng.normal(0, 2e-4, s.size)
    model = BacklashModel().fit(spec, d, theta)
    assert model.alpha_ == pytest.approx(alpha, rel=0.01)
    assert model.p_push_ == pytest.approx(p_push, abs=5e-5)
    assert model.p_pull_ == pytest.approx(p_pull, abs=5e-5)
    assert model.width_ == pytest.approx(1.0e-3, abs=1e-4)


def test_backlash_model_needs_motion_both_ways():
    spec = index_spec()
    d = np.linspace(0, 5e-3, 100)
    with pytest.raises(HandsimError, match="both ways"):
        BacklashModel().fit(spec, d, output_angle(spec, d))


def _poly_data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, 2))
    y = 3.0 + 2.0 * x[:, 0] - 1.5 * x[:, 1] ** 2 + rng.normal(0, 0.01, n)
    return x, y


def test_lasso_predictor_fits_a_sparse_polynomial_and_clips_inputs():
    x, y = _poly_data()
    m = LassoPredictor(degree=4, alpha=1e-4).fit(x, y)
    assert np.mean((m.predict(x) - y) ** 2) < 1e-3
    assert m.n_active_ < m.n_features_ == 14
    far = np.array([[10.0, 0.0]])
    edge = np.array([[x[:, 0].max(), 0.0]])
    assert m.predict(far)[0] == pytest.approx(m.predict(edge)[0])
    assert m.get_params()["degree"] == 4


def test_lasso_rejects_bad_degree():
    x, y = _poly_data(50)
    with pytest.raises(HandsimError, match="degree"):
        LassoPredictor(degree=0).fit(x, y)


def test_sweeps_pick_low_orders_for_low_order_data_and_sparser_models_for_larger_lambda():
    x, y = _poly_data(800, seed=1)
    xt, yt = _poly_data(300, seed=2)
    folds = np.arange(len(y)) % 2
    rows = order_sweep(x, y, xt, yt, folds, degrees=range(2, 7), alpha=1e-4)
    assert [r.degree for r in rows] == [2, 3, 4, 5, 6]
    assert pick_order(rows) == 2  # the data are quadratic
    lam = lambda_sweep(x, y, xt, yt, folds, degree=4, n_lambdas=40, keep=20)
    assert len(lam) == 20 and [r.alpha for r in lam] == sorted(r.alpha for r in lam)
    assert lam[-1].n_active <= lam[0].n_active
    chosen = pick_lambda(lam, noise_var=1e-4)
    best = min(r.mse_cv for r in lam)
    assert next(r for r in lam if r.alpha == chosen).mse_cv <= best + 1e-4


def test_sensor_variance_adds_quantisation():
    assert sensor_variance(0.25, 0.125) == pytest.approx(0.125**2 + 0.25**2 / 12)


def test_force_controller_is_feed_forward_plus_pi_on_the_estimate():
    ctrl = ForceController(
        force_model=lambda d, v, th: 1000.0 * d,  # plant estimate: 1 N per mm
        motor_model=lambda y, th: y / 1000.0,
        kp=1e-4,
        ki=2e-3,
        rate=10.0,
    )
    u = ctrl.update(5.0, motor=0.005, velocity=0.0, theta=0.3)  # estimate = target
    assert u == pytest.approx(0.005)
    u = ctrl.update(5.0, motor=0.004, velocity=0.0, theta=0.3)  # 1 N short
    assert u == pytest.approx(0.005 + 1e-4 * 1.0 + 2e-3 * 1.0 * 0.1)


def test_tables_round_trip_in_edge_units(tmp_path):
    table = {
        "time_s": np.array([0.0, 0.5]),
        "motor_m": np.array([0.001, -0.0025]),
        "theta_rad": np.array([0.1, math.pi / 4]),
        "repeat": np.array([0, 1]),
        "split": np.array(["train", "test"]),
    }
    path = write_csv(tmp_path / "t.csv", table)
    header = path.read_text().splitlines()[0]
    assert header == "time_s,motor_mm,theta_deg,repeat,split"
    assert path.read_text().splitlines()[2].startswith("0.5,-2.5,45,1,test")
    back = read_csv(path)
    np.testing.assert_allclose(back["motor_m"], table["motor_m"])
    np.testing.assert_allclose(back["theta_rad"], table["theta_rad"], rtol=1e-6)  # 6 digits
    assert back["repeat"].dtype.kind == "i" and list(back["split"]) == ["train", "test"]


def test_shipped_grasps_cover_the_ten_objects_with_provenance():
    provenance, objects = load_grasps()
    assert provenance["planner"] == "synergy" and provenance["git_commit"]
    assert [o.spec for o in objects] == [s for s, _, _ in GLOVE_OBJECTS]
    assert all(o.grasps for o in objects)
    plan = trial_plan(objects, trials=15)
    assert len(plan) == 150
    assert sorted({seed for _, _, seed in plan}) == list(range(15))


def test_slip_policy_checks_its_parameters():
    with pytest.raises(HandsimError, match="detector"):
        SlipPolicy(detector="camera").check()
    with pytest.raises(HandsimError, match="initial_force"):
        SlipPolicy(initial_force=12.0, max_force=10.0).check()


def test_glove_commands_are_registered_and_bad_input_is_one_line(capsys):
    from handsim.cli import build_parser, main

    parser = build_parser()
    args = parser.parse_args(["glove", "identify", "--out", "x"])
    assert args.glove_command == "identify"
    assert main(["glove", "grasp", "--out", "x", "--trials", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--trials" in err[0]
