"""Choosing the hand model: ``--hand`` on plan/simulate/demo, the bench's ``hand`` key,
the grasp's record of the hand it was planned for."""

from __future__ import annotations

import json

import pytest

from handsim.bench import run_bench
from handsim.bench.config import parse_config
from handsim.bench.jobs import make_jobs
from handsim.cli import build_parser, main
from handsim.errors import HandsimError
from handsim.grasp import read_grasps

BALL = "ycb:055_baseball"


def test_every_command_that_loads_the_hand_takes_hand():
    parser = build_parser()
    assert parser.parse_args(["plan", BALL]).hand == "hand15"
    assert parser.parse_args(["plan", BALL, "--hand", "hand15a"]).hand == "hand15a"
    # simulate and demo --grasp default to the hand each grasp was planned for
    assert parser.parse_args(["simulate", "g.json"]).hand is None
    assert parser.parse_args(["demo", BALL, "--out", "d"]).hand is None
    assert parser.parse_args(["demo", BALL, "--out", "d", "--hand", "hand15a"]).hand == "hand15a"


def test_plan_records_the_hand_and_simulate_uses_it(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["plan", BALL, "--n", "1", "--hand", "hand15a", "--out", str(out), "--quiet"]) == 0
    assert "(hand15a)" in capsys.readouterr().out
    (grasp,) = read_grasps(out)
    assert grasp.hand == "hand15a"
    assert main(["simulate", str(out), "--quiet"]) == 0  # on the grasp's own hand
    assert "grasps succeeded" in capsys.readouterr().out
    assert main(["simulate", str(out), "--hand", "hand15", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "planned for hand 'hand15a'" in err and err.count("\n") == 1


def test_an_unknown_hand_names_the_models(capsys):
    assert main(["plan", BALL, "--hand", "hand99"]) == 2
    assert "hand must be one of ['hand15', 'hand15a'], got 'hand99'" in capsys.readouterr().err


def test_bench_hand_key_is_validated_recorded_and_given_to_every_job():
    base = {"objects": [BALL], "planners": ["synergy"], "protocol": "none"}
    assert parse_config(base).hand == "hand15"
    cfg = parse_config({**base, "hand": "hand15a"})
    assert cfg.hand == "hand15a"
    assert cfg.to_dict()["hand"] == "hand15a" and cfg.sweep_dict()["hand"] == "hand15a"
    assert {job.hand for job in make_jobs(cfg)} == {"hand15a"}
    with pytest.raises(HandsimError, match=r"hand must be one of \['hand15', 'hand15a'\]"):
        parse_config({**base, "hand": "hand16"})
    with pytest.raises(HandsimError, match="hand must be one of"):
        parse_config({**base, "hand": 15})


def test_trial_workers_cache_one_hand_per_name():
    from handsim.bench.trial import get_hand

    assert get_hand().name == "hand15"
    assert get_hand("hand15a").name == "hand15a"
    assert get_hand("hand15a") is get_hand("hand15a")


def test_a_bench_run_plans_with_its_hand(tmp_path):
    cfg = parse_config(
        {
            "objects": [BALL],
            "planners": ["synergy"],
            "protocol": "none",
            "grasps": 1,
            "hand": "hand15a",
        }
    )
    result = run_bench(cfg, tmp_path / "run", workers=1)
    meta = json.loads(result.files["manifest"].read_text())
    assert meta["config"]["hand"] == "hand15a"
    saved = sorted((tmp_path / "run" / "grasps").glob("*.json"))
    assert saved and {g.hand for path in saved for g in read_grasps(path)} == {"hand15a"}
    assert "hand hand15a" in result.files["summary_md"].read_text()
