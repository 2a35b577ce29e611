"""Perturbed executions (handsim.sim.robust): seed ranges, the palm's perturbation,
and the rate. Physics runs are marked slow."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handsim.errors import HandsimError
from handsim.objects import load
from handsim.sim import robust
from handsim.sim.config import SimConfig
from handsim.sim.heuristic import power_grasp
from handsim.sim.result import SimResult
from handsim.sim.validate import validate

BALL = load("primitive:sphere:0.0275:0.058")


def test_selection_and_grading_seeds_never_meet_and_vary_by_object_and_seed():
    keys = ["ycb:055_baseball", "ycb:011_banana", "primitive:sphere:0.0275:0.058"]
    selection = {s for k in keys for t in range(3) for s in robust.selection_seeds(k, t, 50)}
    graded = {s for k in keys for t in range(3) for s in robust.grading_seeds(k, t, 50)}
    assert all(1 <= s < robust.GRADING_SEED_BASE for s in selection)
    assert all(robust.GRADING_SEED_BASE <= s < 2**32 for s in graded)
    assert len(selection) == len(graded) == 3 * 3 * 50  # every draw its own
    # stable: the same key, seed and count give the same seeds (a hash, not hash())
    assert robust.grading_seeds(keys[0], 1, 3) == robust.grading_seeds(keys[0], 1, 3)
    assert robust.grading_seeds(keys[0], 1, 2) == robust.grading_seeds(keys[0], 1, 3)[:2]
    assert robust.grading_seeds(keys[0], 0, 0) == ()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: robust.grading_seeds("k", 0, robust.MAX_RUNS + 1), "at most 100"),
        (lambda: robust.grading_seeds("k", -1, 3), "seed must be"),
        (lambda: robust.grading_seeds("k", 0, 2.0), "non-negative integer"),
        (lambda: robust.selection_seeds("k", 0, True), "non-negative integer"),
        (lambda: robust.check_runs(-1), "perturbed executions must be"),
    ],
)
def test_bad_seed_counts_are_clear_errors(call, message):
    with pytest.raises(HandsimError, match=message):
        call()


def test_perturbed_config_and_rate():
    cfg = robust.perturbed_config(SimConfig(disturb_time=1.0))
    assert cfg.disturb_time == 1.0
    assert cfg.pose_noise_m == 0.001 and cfg.pose_noise_rad == pytest.approx(math.pi / 180)
    ok = SimResult(success=True, status="ok", reason="", protocol="disturb")
    bad = SimResult(success=False, status="ok", reason="slipped", protocol="disturb")
    assert robust.hold_rate([ok, bad, bad]) == pytest.approx(1 / 3)
    assert math.isnan(robust.hold_rate([]))


def _start_palm(hand, grasp, config, seed):
    """The simulated palm pose (world = object frame) at the pre-grasp, backed off
    along the palm normal (+z) from the planned pose."""
    seen = {}

    def observer(ev):
        if ev.stage == "pregrasp" and "palm" not in seen:
            seen["palm"] = ev.hand.palm_pose()

    validate(
        hand, BALL, grasp, config=config.replace(disturb_time=0.05), seed=seed, observer=observer
    )
    return seen["palm"]


@pytest.mark.slow
def test_each_seed_moves_the_palm_by_its_own_draw(hand):
    grasp = power_grasp(hand, BALL)
    cfg = robust.perturbed_config(None, pose_noise_m=0.004, pose_noise_rad=0.0)
    planned = np.asarray(grasp.object_from_palm)
    offsets = []
    for seed in robust.grading_seeds("ball", 0, 2):
        palm = _start_palm(hand, grasp, cfg, seed)
        # the draw is a palm-frame translation: N(0, 4 mm) per axis, seeded
        expected = np.random.default_rng(seed).normal(0.0, 0.004, 3)
        offset = planned[:3, :3].T @ (palm[:3, 3] - planned[:3, 3])
        offset[2] -= SimConfig().pregrasp_backoff
        assert np.allclose(offset, expected, atol=5e-4), (offset, expected)
        offsets.append(offset)
    assert np.linalg.norm(offsets[0] - offsets[1]) > 1e-3
    # no noise: the palm starts where it was planned, whatever the seed
    palm = _start_palm(hand, grasp, SimConfig(), robust.grading_seeds("ball", 0, 1)[0])
    offset = planned[:3, :3].T @ (palm[:3, 3] - planned[:3, 3])
    assert np.allclose(offset, [0.0, 0.0, SimConfig().pregrasp_backoff], atol=5e-4)


@pytest.mark.slow
def test_perturbed_verdicts_repeat_and_a_far_palm_drops_the_ball(hand):
    grasp = power_grasp(hand, BALL)
    seeds = robust.grading_seeds("ball", 1, 2)
    a = robust.perturbed_verdicts(hand, BALL, grasp, seeds)
    b = robust.perturbed_verdicts(hand, BALL, grasp, seeds)
    assert [r.seed for r in a] == list(seeds)
    assert [(r.success, r.reason) for r in a] == [(r.success, r.reason) for r in b]
    # 5 cm std per axis puts the palm far from the ball: it is not held
    far = robust.perturbed_verdicts(hand, BALL, grasp, seeds, pose_noise_m=0.05)
    assert robust.hold_rate(far) == 0.0


@pytest.mark.slow
def test_simulate_perturbed_reports_the_rate_on_the_grading_seeds(hand, tmp_path, capsys):
    import json

    from handsim.cli import main
    from handsim.grasp import write_grasps

    spec = "primitive:sphere:0.0275:0.058"
    path = tmp_path / "g.json"
    write_grasps(path, [power_grasp(hand, BALL).replace(object_spec=spec)])
    out = tmp_path / "r.json"
    assert main(["simulate", str(path), "--perturbed", "2", "--json", str(out), "--quiet"]) == 0
    (row,) = json.loads(out.read_text())
    assert row["perturbed_seeds"] == list(robust.grading_seeds(f"{spec}#0", 0, 2))
    held = sum(row["perturbed_success"])
    assert row["perturbed_hold_rate"] == held / 2
    assert f"perturbed: {held}/2 runs held" in capsys.readouterr().out
    assert main(["simulate", str(path), "--perturbed", "101", "--quiet"]) == 2
    assert "at most 100 perturbed executions" in capsys.readouterr().err


@pytest.mark.slow
def test_the_perturbed_benchmark_runs_end_to_end(tmp_path):
    import csv
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_perturbed.py"
    cmd = [sys.executable, str(script), "--limit", "2", "--runs", "2", "--noise", "1"]
    proc = subprocess.run(
        [*cmd, "--out", str(tmp_path), "--workers", "1"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    with (tmp_path / "perturbed.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 + 2 * 2  # the planned pose, then two perturbed runs per grasp
    perturbed = [int(r["seed"]) for r in rows if r["noise_mm_deg"] != "0.0"]
    assert all(s >= robust.GRADING_SEED_BASE for s in perturbed) and len(set(perturbed)) == 4
    table = (tmp_path / "perturbed.md").read_text()
    assert "| 1 mm, 1° |" in table and "2 grasps;" in table
