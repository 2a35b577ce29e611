"""The primitives model (GMR references, descriptor GPs, model files, evaluation) and
the pieces of the primitives planner (seed 003). The planner's contract is
tests/test_planners.py's; the tests that fit a model are slow."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from handsim.errors import HandsimError
from planners.primitives.gp import fit_gp
from planners.primitives.model import (
    PrimitivesModel,
    fit_model,
    protocol_generator,
    resolve_model,
    synthetic_set,
)
from planners.primitives.planner import FLIPS, PathBasis, palm_rotation
from planners.primitives.tasks import SEED_GRASP, Task

#: A small task set: three objects of category 1, three of category 3.
SMALL = [
    ("055_baseball", 1),
    ("013_apple", 1),
    ("017_orange", 1),
    ("006_mustard_bottle", 3),
    ("040_large_marker", 3),
    ("001_chips_can", 3),
]


@pytest.fixture(scope="module")
def small_model():
    tasks = [Task(o, SEED_GRASP[c], c) for o, c in SMALL]
    gen = protocol_generator("seed", n_subjects=3, seed=0)
    gen = type(gen)(
        n_subjects=3,
        repetitions=1,
        seed=0,
        pairs=[(t.grasp_id, t.object) for t in tasks],
        table=gen.table,
    )
    ts = synthetic_set(gen)
    return fit_model(ts, tasks, k=4, n_components=2, seed=0), ts


def test_gp_learns_a_smooth_map_and_its_band_widens_away_from_data():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, size=(25, 2))
    y = np.stack([np.sin(3 * x[:, 0]) + x[:, 1], np.cos(2 * x[:, 1])], axis=1)  # (n, P)
    targets = np.stack([y, -y], axis=2)  # (n, P, k=2)
    gp = fit_gp(x, targets, seed=0)
    near = np.array([[0.5, 0.5]])
    mean, sd = gp.predict(near)
    truth = np.array([np.sin(1.5) + 0.5, np.cos(1.0)])
    assert mean.shape == sd.shape == (1, 2, 2)
    assert np.abs(mean[0, :, 0] - truth).max() < 0.05
    assert np.abs(mean[0, :, 1] + truth).max() < 0.05
    _, sd_far = gp.predict(np.array([[4.0, -3.0]]))
    assert sd_far.min() > 5 * sd.max()
    # fixed hyper-parameters (a model file's) reproduce the optimised GPs
    again = fit_gp(x, targets, thetas=gp.thetas)
    assert np.allclose(again.predict(near)[0], mean, atol=1e-9)
    with pytest.raises(HandsimError, match="at least 2"):
        fit_gp(x[:1], targets[:1])


@pytest.mark.slow  # fits a small model: ~15 s
def test_model_fits_saves_and_loads_to_the_same_predictions(small_model, tmp_path):
    model, ts = small_model
    assert model.primitives.k == 4 and model.key.shape == (6, 11, 4)
    assert set(model.thetas) == {1, 3}
    assert np.all(model.n_components == 2)
    # the references follow the movements: they start open and close (w1 falls)
    assert np.all(model.mean[:, -1, 0] < model.mean[:, 0, 0])
    f = model.features[0]
    pred = model.predict(f, category=1)
    path = model.save(tmp_path / "m.npz")
    loaded = PrimitivesModel.load(path)
    again = loaded.predict(f, category=1)
    assert np.allclose(again.mean, pred.mean, atol=1e-9)
    assert np.allclose(again.sd, pred.sd, atol=1e-9)
    assert loaded.tasks == model.tasks and loaded.metadata["n_trials"] == ts.n
    assert resolve_model(str(path)).tasks == model.tasks
    with pytest.raises(HandsimError, match="no GP for category 4"):
        loaded.predict(f, category=4)
    with pytest.raises(HandsimError, match="not found"):
        PrimitivesModel.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(HandsimError, match="not a primitives model"):
        PrimitivesModel.load(bad)


@pytest.mark.slow  # fits a small model: ~15 s
def test_category_discovery_finds_separated_trajectories(small_model):
    from planners.primitives.evaluate import discover_categories

    model, _ = small_model
    cats = model.categories
    # trajectories pulled apart by category: two clusters, one per category
    key = model.key + 0.5 * (cats[:, None, None] == 3)
    d = discover_categories(replace(model, key=key), n_clusters=2)
    assert d.ari == pytest.approx(1.0)
    assert d.table.sum() == len(cats) and d.table[0].max() == 3 and d.table[2].max() == 3


@pytest.mark.slow  # fits a small model: ~15 s
def test_leave_one_out_scores_every_task_against_its_own_reference(small_model):
    from planners.primitives.evaluate import category_summary, leave_one_out

    model, _ = small_model
    rows = leave_one_out(model, seed=0)
    assert [r.object for r in rows] == [t.object for t in model.tasks]
    for r in rows:
        assert r.n_train == 2 and 0.0 <= r.coverage <= 1.0
        assert r.final_joint_max_deg >= r.final_joint_deg >= 0.0 and r.mean_sd > 0
    summary = category_summary(rows)
    assert [s["category"] for s in summary] == ["1 sphere_disk", "3 prolate", "all"]
    assert summary[-1]["tasks"] == 6


def test_the_shipped_model_predicts_a_closing_movement():
    from handsim.objects import load
    from handsim.objects.curvature import shape_features

    model = resolve_model(None)
    assert model.primitives.k == 4 and model.primitives.explained >= 0.87
    assert len(model.tasks) == 44 and set(model.thetas) == {1, 2, 3, 4, 5}
    obj = load("primitive:sphere:0.035")
    pred = model.predict(shape_features(obj.mesh, obj.descriptor))
    assert pred.category == 1 and np.all(pred.sd > 0)
    q = model.primitives.to_joints(pred.dense(np.array([0.0, 1.0])))
    flex = [i for i in range(15) if i not in (0, 1, 2, 3, 4, 9, 12)]  # finger mcp/pip
    assert q[1, flex].sum() > q[0, flex].sum() + 0.5


def test_path_basis_runs_along_the_path_and_on_past_its_end():
    lower, upper = -np.ones(15), np.ones(15)
    path = np.linspace(0.0, 0.5, 11)[:, None] * np.ones(15)
    b = PathBasis(path, lower, upper)
    assert b.k == 1
    assert np.allclose(b.to_joints(np.zeros(1))[0], 0.0)
    assert np.allclose(b.to_joints(-0.5 * np.ones(1))[0], 0.25)
    assert np.allclose(b.to_joints(-np.ones(1))[0], 0.5)
    q, clipped = b.to_joints(-3.0 * np.ones(1))  # 0.5 + 2 × travel = 1.5, clipped to 1
    assert np.allclose(q, 1.0) and bool(clipped)


@pytest.mark.parametrize("orient", ["xyz", "yzx", "zxy", "xzy"])
def test_palm_rotations_are_proper_and_put_the_axes_where_asked(orient):
    axes = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    for flip in FLIPS:
        r = palm_rotation(axes, orient, flip)
        assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
        for i, ax in enumerate(orient[:2]):  # the longest two axes, up to sign
            assert abs(r[:, "xyz".index(ax)] @ axes[:, i]) == pytest.approx(1.0)


def test_cli_rejects_a_bad_component_count(tmp_path, capsys):
    from handsim.cli import main

    code = main(["primitives", "fit", "--components", "many", "--out", str(tmp_path / "m")])
    assert code == 2
    assert "--components must be 'bic' or a number" in capsys.readouterr().err


def test_the_rule_placement_still_plans_certified_grasps(hand):
    import planners
    from handsim.objects import load

    can = load("ycb:005_tomato_soup_can")
    planner = planners.get("primitives", placement="rule", n_candidates=4)
    result = planner.plan(hand, can, 1, seed=0)
    assert len(result) == 1, result.reason
    grasp = result.grasps[0]
    assert grasp.params["placement"] == "rule" and grasp.penetration <= 1e-3
    assert grasp.trace[0].scores["candidate"] in (0.0, 1.0, 2.0, 3.0)
