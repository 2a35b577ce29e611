"""The robustness predictor (handsim.robustness) and the ranking wrapper around it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handsim import pipeline, robustness
from handsim.contacts import Contacts
from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.objects import load
from handsim.quality import evaluate_contacts

BOX = load("primitive:box:0.06,0.06,0.06:0.2")


def _grasp(directions, links, i: int = 0) -> Grasp:
    d = np.asarray(directions, float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    points = 0.03 * d / np.abs(d).max(axis=1, keepdims=True)  # on the cube's faces
    contacts = Contacts(points, -d, mu=0.6, links=tuple(links))
    report = evaluate_contacts(contacts, np.zeros(3), 0.03, mass=0.2)
    t = np.eye(4)
    t[0, 3] = i
    return Grasp(object_from_palm=t, q=np.zeros(15), contacts=contacts, metrics=report)


ENCLOSING = _grasp(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]],
    ["palm", "thumb_4_link", "index_dip_link", "middle_dip_link", "ring_dip_link"],
)
ONE_SIDED = _grasp([[1, 0, 0], [1, 0.3, 0], [1, -0.3, 0.2]], ["index_dip_link"] * 3, 1)


def test_features_measure_what_they_name():
    f = robustness.grasp_features(ENCLOSING, BOX)
    g = robustness.grasp_features(ONE_SIDED, BOX)
    assert set(f) == set(robustness.FEATURES)
    assert f["palm_contact"] == 1.0 and f["thumb_contact"] == 1.0 and g["palm_contact"] == 0.0
    assert f["n_fingers"] == 4.0 and g["n_fingers"] == 1.0  # thumb and three fingers
    assert f["n_contacts"] == 5.0
    # opposed normals spread and enclose; normals on one face do neither
    assert f["normal_spread"] > 0.7 > 0.2 > g["normal_spread"]
    assert f["enclosure"] > g["enclosure"] and f["normal_span"] > g["normal_span"]
    # face centres are half a side from the cube's edges, the radius is √3/2 sides
    assert math.isclose(f["edge_distance"], 0.03 / (0.03 * math.sqrt(3)), rel_tol=1e-6)
    assert f["mass_kg"] == pytest.approx(0.2)
    assert f["extent_max_m"] == pytest.approx(0.06)


def test_feature_errors_are_clear():
    with pytest.raises(HandsimError, match="contacts and QualityReport"):
        robustness.grasp_features(Grasp(object_from_palm=np.eye(4), q=np.zeros(15)), BOX)
    with pytest.raises(HandsimError, match="Grasp"):
        robustness.grasp_features({"q": 0}, BOX)


def _table(n_objects: int = 8, per: int = 25, seed: int = 0):
    """A synthetic table whose verdict depends on ε and the palm contact only."""
    rng = np.random.default_rng(seed)
    rows = []
    for o in range(n_objects):
        for r in range(per):
            row = {name: float(rng.normal()) for name in robustness.FEATURES}
            row["palm_contact"] = float(rng.random() < 0.5)
            held = row["epsilon_l1"] + 1.5 * row["palm_contact"] + 0.3 * rng.normal() > 0.7
            rows.append({"object": f"o{o}", "seed": 0, "rank": r, **row, "held": int(held)})
    return rows


def test_the_table_round_trips_and_the_model_finds_the_signal(tmp_path):
    rows = _table()
    path = robustness.write_table(tmp_path / "t.csv", rows, "provenance: a test table")
    assert path.read_text().startswith("# provenance: a test table\n")
    x, y, objects, back = robustness.read_table(path)
    assert x.shape == (200, len(robustness.FEATURES)) and len(back) == 200
    assert objects[0] == "o0" and y.sum() == sum(r["held"] for r in rows)
    for model in robustness.MODELS:
        auc, oof = robustness.grouped_auc(x, y, objects, model)
        assert auc > 0.85, (model, auc)  # the signal is strong: unseen objects rank well
        assert np.all((oof >= 0) & (oof <= 1))
    rates = robustness.top1_rates(back, robustness.grouped_auc(x, y, objects)[1])
    assert rates["groups"] == 8 and rates["predictor"] >= rates["planner"]
    assert rates["any"] >= rates["predictor"]
    shuffled = np.random.default_rng(1).permutation(y)
    auc, _ = robustness.grouped_auc(x, shuffled, objects)
    assert auc < 0.75  # no signal, no skill


def test_table_errors_are_clear(tmp_path):
    with pytest.raises(HandsimError, match="no robustness table"):
        robustness.read_table(tmp_path / "missing.csv")
    (tmp_path / "bad.csv").write_text("# provenance\na,b\n1,2\n")
    with pytest.raises(HandsimError, match="not a robustness table"):
        robustness.read_table(tmp_path / "bad.csv")
    x = np.zeros((4, len(robustness.FEATURES)))
    with pytest.raises(HandsimError, match="both outcomes"):
        robustness.fit(x, np.ones(4))
    with pytest.raises(HandsimError, match="model must be one of"):
        robustness.fit(x, np.array([0, 1, 0, 1]), model="svm")
    model = robustness.fit(x, np.array([0, 1, 0, 1]))
    with pytest.raises(HandsimError, match="columns"):
        model.probability(np.zeros((2, 3)))


class _Fixed:
    name = "fixed"

    def __init__(self, grasps):
        self.grasps = grasps

    def get_params(self):
        return {}

    def check_params(self):
        pass

    def plan(self, hand, obj, n_grasps, seed):
        from handsim.grasp import PlanResult

        return PlanResult(tuple(self.grasps))


class _Hand:
    name = "hand15"


def test_the_ranked_wrapper_puts_the_likelier_grasp_first():
    rows = _table()
    x, y = robustness.feature_matrix(rows), np.array([r["held"] for r in rows])
    model = robustness.fit(x, y)
    weak = _grasp([[1, 0, 0], [-1, 0.1, 0], [0, 1, 0]], ["index_dip_link"] * 3, 2)
    order = [ONE_SIDED, weak, ENCLOSING]
    probs = model.score(order, BOX)
    ranked = pipeline.PredictorRanked(_Fixed(order), budget=3, model=model)
    out = ranked.plan(_Hand(), BOX, 3, 0)
    closed = [g for g in order if g.metrics.force_closure]
    expect = [closed[i] for i in np.argsort(-model.score(closed, BOX), kind="stable")]
    assert [g.object_from_palm[0, 3] for g in out][: len(expect)] == [
        g.object_from_palm[0, 3] for g in expect
    ]
    assert len(out) == 3 and probs.shape == (3,)
    assert ranked.name == "fixed-ranked" and ranked.get_params()["rank_budget"] == 3
    with pytest.raises(HandsimError, match="rank_budget"):
        pipeline.PredictorRanked(_Fixed(order), budget=0).check_params()
    assert "synergy-ranked" in pipeline.available()


def test_the_shipped_table_fits_and_predicts_unseen_objects():
    """The shipped hand15 table (``handsim robustness build``): every catalogue object,
    both outcomes, and a predictor that separates them on objects it was not trained
    on (measured AUC 0.87; a model that had learnt nothing would sit near 0.5)."""
    path = robustness.table_path("hand15")
    assert path.read_text().startswith("# provenance: handsim robustness build")
    x, y, groups, rows = robustness.read_table(path)
    assert x.shape == (len(rows), len(robustness.FEATURES)) and len(set(groups)) == 44
    assert 0 < y.sum() < len(y)
    auc, _ = robustness.grouped_auc(x, y, groups)
    assert auc > 0.75
    p = robustness.default_model("hand15").probability(x)
    assert p.shape == (len(y),) and p[y == 1].mean() > p[y == 0].mean()


def test_an_interrupted_build_loses_nothing_and_resumes(tmp_path, monkeypatch):
    """Each finished (object, seed) run is journalled as it ends; after a crash the
    same command runs only what is missing and writes the whole table."""
    from handsim import datasets
    from handsim.cli import main

    calls, stop = [], [("b", 0)]  # the build is stopped during the run of b, seed 0

    def fake_rows(hand, spec, planner, budget, seed):
        calls.append((spec, seed))
        if (spec, seed) in stop:
            stop.clear()
            raise KeyboardInterrupt
        row = {"planner": planner, "hand": hand, "object": spec, "seed": seed, "rank": 0}
        row.update(dict.fromkeys(robustness.FEATURES, 0.5))
        row.update({"held": int(seed == 0), "max_disp_mm": 1.0, "max_rot_deg": 1.0})
        return [row]

    monkeypatch.setattr(datasets, "robustness_rows", fake_rows)
    out = tmp_path / "table.csv"
    argv = ["robustness", "build", "--objects", "a;b", "--seeds", "0,1", "--workers", "1"]
    argv += ["--out", str(out), "--quiet"]
    assert main(argv) != 0  # "interrupted"
    journal = tmp_path / "table.csv.partial.jsonl"
    assert not out.exists() and len(journal.read_text().splitlines()) == 2
    calls.clear()
    assert main(argv) == 0
    assert calls == [("b", 0), ("b", 1)]
    _, y, _, rows = robustness.read_table(out)
    assert [(r["object"], int(r["seed"])) for r in rows] == [("a", 0), ("a", 1), ("b", 0), ("b", 1)]
    assert list(y) == [1, 0, 1, 0] and not journal.exists()
