"""Reference grasps by grasp type (planners.energy.references): labelled records,
placements that move the rule's grasp, the shipped set and its rebuild, the journal
that makes the build resumable, and the within-type grouping of the leave-one-out
benchmark."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from handsim.cli.journal import Journal
from handsim.errors import HandsimError
from handsim.hand import load_hand
from handsim.motion.postures import close_rule
from handsim.motion.taxonomy import GRASP_OBJECTS
from planners.dataset import AnnotatedGrasp, read_jsonl, write_jsonl
from planners.energy import references

ROOT = Path(__file__).resolve().parents[1]


def _loo():
    spec = importlib.util.spec_from_file_location("energy_loo", ROOT / "benchmarks/energy_loo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _record(obj="ycb:062_dice", grasp_type=24, held=True):
    return AnnotatedGrasp(
        object=obj,
        world_from_palm=np.eye(4),
        q=np.zeros(15),
        joint_names=(),
        contacts={},
        grasp_type=grasp_type,
        source={"held": held},
    )


def test_grasp_type_round_trips_and_bad_types_name_the_line(tmp_path):
    path = tmp_path / "g.jsonl"
    write_jsonl([_record(), _record(grasp_type=None)], path)
    lines = path.read_text().splitlines()
    assert json.loads(lines[0])["grasp_type"] == 24
    assert "grasp_type" not in json.loads(lines[1])  # unlabelled files keep their bytes
    back = read_jsonl(path)
    assert [r.grasp_type for r in back] == [24, None]
    bad = json.loads(lines[0]) | {"grasp_type": 34}
    path.write_text(json.dumps(bad) + "\n")
    with pytest.raises(HandsimError, match=r"g.jsonl:1: grasp_type must be a Feix grasp"):
        read_jsonl(path)


def test_parse_types():
    assert references.parse_types("all") == tuple(range(1, 34))
    assert references.parse_types("24, 1,24") == (24, 1)
    for bad in ("0", "x", ","):
        with pytest.raises(HandsimError):
            references.parse_types(bad)


def test_a_placement_variant_moves_the_object_in_the_palm_plane_only():
    hand = load_hand("hand15")
    base = close_rule(hand, 27, "056_tennis_ball")
    moved = close_rule(hand, 27, "056_tennis_ball", offset=(0.005, -0.005, 0.0))
    c0 = np.linalg.inv(base.object_from_palm)[:3, 3]  # the object's centre in the palm frame
    c1 = np.linalg.inv(moved.object_from_palm)[:3, 3]
    assert np.allclose((c1 - c0)[:2], [0.005, -0.005], atol=1e-9)  # the approach moves along z
    turned = close_rule(hand, 27, "056_tennis_ball", offset=(0.0, 0.0, 0.2))
    r0, r1 = base.object_from_palm[:3, :3], turned.object_from_palm[:3, :3]
    rel = r0.T @ r1  # palm rotation between the two, in the first palm's frame
    assert np.isclose(np.arctan2(rel[1, 0], rel[0, 0]), -0.2, atol=1e-9)
    assert np.allclose(rel[:, 2], [0, 0, 1], atol=1e-9)  # the same palm normal


def test_grouping_by_type_and_the_physics_filter():
    recs = [_record(), _record(grasp_type=27, held=False), _record(obj="ycb:058_golf_ball")]
    recs.append(_record(obj="ycb:058_golf_ball", grasp_type=27))
    groups = references.by_type(recs)
    assert list(groups) == [24, 27] and len(groups[24]) == 2
    assert len(references.held_only(recs)) == 3
    loo = _loo()
    named = loo.make_groups(recs, by_type=True)
    assert list(named) == ["type 24", "type 27", "mixed"] and len(named["mixed"]) == 4
    only = loo.make_groups(recs[:3], by_type=True)  # type 27 on one object: nothing to train on
    assert list(only) == ["type 24", "mixed"]
    assert list(loo.make_groups(recs, by_type=False)) == ["pooled"]
    with pytest.raises(HandsimError, match="no grasp_type"):
        references.by_type([_record(grasp_type=None)])
    e = np.array([[0.004, 0.011, np.inf]])
    assert loo.fractions(e, [5, 10, 25]) == pytest.approx([1 / 3, 1 / 3, 2 / 3])


def test_journal_keeps_finished_tasks_of_the_same_settings(tmp_path):
    j = Journal(tmp_path / "x.partial.jsonl", {"variants": 7})
    j.add((27, "056_tennis_ball"), [{"a": 1}])
    Journal(j.path, {"variants": 3}).add((1, "001_chips_can"), [])
    with j.path.open("a") as f:
        f.write('{"key": {"variants": 7}, "task": [1, "cut')  # a line cut by a crash
    with j.path.open("a") as f:  # an entry of the older (object, seed) layout
        f.write(json.dumps({"key": {"variants": 7}, "object": "x", "seed": 0, "rows": []}) + "\n")
    assert j.read() == {(27, "056_tennis_ball"): [{"a": 1}]}
    j.finish()
    assert not j.path.exists() and j.read() == {}


def test_a_build_of_some_types_never_replaces_the_shipped_set(capsys):
    from handsim.cli import main

    before = references.DEFAULT_PATH.stat().st_mtime
    assert main(["dataset", "references", "--types", "27"]) != 0
    assert "needs --out" in capsys.readouterr().err
    assert references.DEFAULT_PATH.stat().st_mtime == before


def test_a_bad_sim_setting_stops_the_build_before_it_starts(tmp_path, capsys):
    from handsim.cli import main

    out = tmp_path / "r.jsonl"
    args = ["dataset", "references", "--types", "27", "--out", str(out)]
    assert main([*args, "--sim", "solver_iteration=100"]) == 2
    assert "solver_iteration" in capsys.readouterr().err
    assert main([*args, "--sim", "solver_iterations=0"]) == 2
    assert "solver_iterations must be a positive integer" in capsys.readouterr().err
    assert not out.exists() and not out.with_name(out.name + ".partial.jsonl").exists()
    key = references.build_key(sim=references.SHIPPED_SIM)["sim"]
    assert key["solver_iterations"] == 100 != references.build_key()["sim"]["solver_iterations"]


def test_shipped_references_are_labelled_judged_and_consistent():
    records = read_jsonl(references.DEFAULT_PATH)
    assert len(records) == len(references.pairs(references.parse_types("all"))) * len(
        references.VARIANTS
    )
    for r in records:
        assert (
            r.grasp_type is not None
            and r.object.removeprefix("ycb:") in GRASP_OBJECTS[r.grasp_type]
        )
        assert {"held", "verdict", "penetration_m", "variant"} <= set(r.source)
        if r.source["held"]:
            assert r.source["penetration_m"] <= 1e-3 and r.source["verdict"] == "held"
    assert references.held_only(records)


@pytest.mark.slow
def test_the_shipped_pair_rebuilds_bit_for_bit():
    """One (type, object) pair of the shipped set, rebuilt with the simulator settings
    it was built with (references.SHIPPED_SIM): the same JSON lines."""
    shipped = [
        json.dumps(r.to_json())
        for r in read_jsonl(references.DEFAULT_PATH)
        if r.grasp_type == 27 and r.object == "ycb:056_tennis_ball"
    ]
    rebuilt = [
        json.dumps(AnnotatedGrasp.from_json(r).to_json())
        for r in references.pair_records(27, "056_tennis_ball", sim=references.SHIPPED_SIM)
    ]
    assert rebuilt == shipped
    assert any(json.loads(line)["source"]["held"] for line in rebuilt)


@pytest.mark.slow
def test_the_within_type_benchmark_runs_end_to_end(tmp_path):
    """benchmarks/energy_loo.py --by-type on two types of the shipped set, with small
    settings: every file, every group, a fold per object."""
    records = [
        r
        for r in references.held_only(read_jsonl(references.DEFAULT_PATH))
        if r.grasp_type in (27, 33)
    ]
    data = tmp_path / "refs.jsonl"
    write_jsonl(records, data)
    out = tmp_path / "loo"
    fast = ["n_prior_samples=300", "n_poses_per_anchor=100", "n_anchors=8", "n_refine=4"]
    args = [str(data), "--by-type", "--trees", "3", "--samples", "120", "--out", str(out)]
    assert _loo().main(args + [a for p in fast for a in ("--param", p)]) == 0
    names = {"loo_curve.csv", "loo_objects.csv", "loo_summary.csv", "loo_curve.png"}
    assert names | {"loo_reference_agreement.csv"} <= {p.name for p in out.iterdir()}
    summary = (out / "loo_summary.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in summary[1:]] == ["type 27", "type 33", "mixed"]
    objects = (out / "loo_objects.csv").read_text().splitlines()[1:]
    assert len(objects) == 3 + 2 + 5  # pear, orange, tennis ball; golf ball, plum; all five
