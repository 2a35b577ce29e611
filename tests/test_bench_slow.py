"""Benchmark runner, slow: kill -9 and Ctrl-C then --resume, and a dask LocalCluster.

Both compare against an uninterrupted local run with the timing columns removed.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from handsim.bench import load_config, run_bench
from handsim.bench.config import parse_config
from handsim.bench.summary import SUMMARY_TIMING
from handsim.bench.tables import drop_timing

HERE = Path(__file__).resolve().parent
TOY = "bench_helpers:ToyPlanner"
OBJECTS = ["ycb:055_baseball", "ycb:004_sugar_box"]


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def summary_without_timing(path: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in SUMMARY_TIMING} for r in read_csv(path)]


def env_with_helpers() -> dict[str, str]:
    paths = [str(HERE), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    return dict(os.environ, PYTHONPATH=os.pathsep.join(paths))


def _default_sigint() -> None:
    # A run started in the background by a non-interactive shell (`pytest &`, as CI
    # scripts may do) inherits SIGINT ignored, and the bench would never see the
    # test's Ctrl-C; a user at a terminal has the default disposition.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def bench(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "handsim", "bench", *args, "--quiet"],
        env=env_with_helpers(),
        preexec_fn=_default_sigint,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def data_lines(path: Path) -> int:
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def wait_for_rows(path: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while data_lines(path) < n:
        assert proc.poll() is None, f"the run ended early: {proc.communicate()}"
        assert time.monotonic() - t0 < timeout, "no rows appeared"
        time.sleep(0.05)


@pytest.mark.slow
def test_kill_9_and_ctrl_c_then_resume_give_the_uninterrupted_tables(tmp_path):
    cfg = tmp_path / "sleepy.toml"
    cfg.write_text(
        f"""
objects = {json.dumps(OBJECTS)}
grasps = 2
seeds = [0, 1, 2, 3, 4, 5]
protocol = "none"
[[planners]]
name = "{TOY}"
params = {{ sleep_s = 0.5, raise_seeds = [2], empty_seeds = [3] }}
"""
    )
    n_trials = 12
    out = tmp_path / "interrupted"
    trials = out / "trials.csv"

    proc = bench(str(cfg), "--out", str(out), "--workers", "2")
    wait_for_rows(trials, 1, proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    first = data_lines(trials)
    assert trials.read_bytes().endswith(b"\n")
    assert json.loads((out / "manifest.json").read_text())["status"] == "running"
    assert not (out / "summary.csv").exists()

    proc = bench(str(cfg), "--out", str(out), "--workers", "2", "--resume")
    wait_for_rows(trials, first + 1, proc)
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err
    assert "the previous run stopped without finishing (killed?)" in err
    resumed = json.loads((out / "manifest.json").read_text())["runs"][1]["resume"]
    assert resumed["previous_status"] == "running" and resumed["kept_trials"] >= 1
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"

    proc = bench(str(cfg), "--out", str(out), "--workers", "2", "--resume")
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "the previous run was interrupted" in err
    meta = json.loads((out / "manifest.json").read_text())
    assert meta["status"] == "complete" and len(meta["runs"]) == 3
    assert meta["runs"][2]["resume"]["previous_status"] == "interrupted"
    assert 0 < meta["runs"][-1]["trials_run"] < n_trials  # finished trials were skipped

    reference = run_bench(load_config(cfg), tmp_path / "reference", workers=2)
    got, want = read_csv(trials), read_csv(reference.files["trials"])
    assert len(want) == 2 * (4 * 2 + 2)  # 4 seeds with 2 grasps, 1 error, 1 no_grasp
    assert drop_timing(got) == drop_timing(want)
    assert summary_without_timing(out / "summary.csv") == summary_without_timing(
        reference.files["summary_csv"]
    )


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_tables(tmp_path, monkeypatch):
    from distributed import LocalCluster

    monkeypatch.setenv("PYTHONPATH", env_with_helpers()["PYTHONPATH"])
    cfg_path = tmp_path / "toy.toml"
    cfg_path.write_text(
        f"""
objects = {json.dumps(OBJECTS)}
grasps = 2
seeds = [0, 1, 2, 3]
protocol = "none"
[[planners]]
name = "{TOY}"
params = {{ raise_seeds = [1], empty_seeds = [2] }}
[[planners]]
name = "{TOY}"
label = "toy_b"
params = {{ jitter = 0.6 }}
"""
    )
    cfg = load_config(cfg_path)
    local = run_bench(cfg, tmp_path / "local", workers=2)
    crash = parse_config(
        {
            "objects": OBJECTS[:1],
            "seeds": [0, 1],
            "grasps": 2,
            "protocol": "none",
            "planners": [{"name": TOY, "params": {"kill_seeds": [1]}}],
        }
    )
    import dask

    # one worker death is enough to give up on a task (the default retries 3 times)
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        ) as cluster,
    ):
        remote = run_bench(cfg, tmp_path / "dask", scheduler=cluster.scheduler_address)
        crashed = run_bench(crash, tmp_path / "crash", scheduler=cluster.scheduler_address)
    rows = read_csv(crashed.files["trials"])
    assert [(r["seed"], r["status"]) for r in rows] == [("0", "ok"), ("0", "ok"), ("1", "error")]
    assert "KilledWorker" in rows[2]["error"]
    got, want = read_csv(remote.files["trials"]), read_csv(local.files["trials"])
    assert len(want) == 2 * (2 * 2 + 2 + 4 * 2)
    assert {r["status"] for r in want} == {"ok", "error", "no_grasp"}
    assert drop_timing(got) == drop_timing(want)
    assert summary_without_timing(remote.files["summary_csv"]) == summary_without_timing(
        local.files["summary_csv"]
    )
    meta = json.loads(remote.files["manifest"].read_text())
    assert meta["executor"].startswith("dask.distributed scheduler at tcp://127.0.0.1:")


@pytest.mark.slow
def test_real_planners_end_to_end_quick(tmp_path):
    """The quick version of a config, 2 objects × 2 real planners × 1 seed, through the
    CLI: every output is written and every value is in its range."""
    from PIL import Image

    from handsim.bench.tables import COLUMNS

    cfg = tmp_path / "real.toml"
    cfg.write_text(
        """
objects = ["ycb:*"]
grasps = 3
seeds = [0, 1]
protocol = "disturb"
demo = true
[[planners]]
name = "synergy"
[[planners]]
name = "anneal"
quick_params = { steps = 300 }
[quick]
objects = ["ycb:055_baseball", "ycb:004_sugar_box"]
grasps = 2
"""
    )
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "handsim", "bench", str(cfg), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "bench:" in proc.stderr and "4/4" in proc.stderr  # the progress bar
    rows = read_csv(out / "trials.csv")
    assert list(rows[0]) == list(COLUMNS)
    trials: dict[tuple, list[dict[str, str]]] = {}
    for r in rows:
        trials.setdefault((r["object"], r["planner"], r["seed"]), []).append(r)
    assert sorted(trials) == sorted(
        (o, p, "0")
        for o in ("ycb:055_baseball", "ycb:004_sugar_box")
        for p in ("synergy", "anneal")
    )
    for group in trials.values():
        ranks = [int(r["rank"]) for r in group]
        assert ranks == [-1] or (ranks == list(range(len(group))) and len(group) <= 2)
    grasps = [r for r in rows if int(r["rank"]) >= 0]
    assert grasps, "the real planners found no grasp at all"
    assert all(r["status"] in ("ok", "no_grasp") for r in rows), [r["error"] for r in rows]
    for r in grasps:
        assert r["force_closure"] in ("True", "False")
        assert 0.0 <= float(r["epsilon_l1"] or 0) <= 1.0
        assert float(r["gws_volume"] or 0) >= 0.0 and int(r["n_contacts"]) >= 0
        assert 0.0 <= float(r["max_penetration_mm"]) < 50.0
        assert r["sim_status"] in ("ok", "rejected") and r["sim_success"] in ("True", "False")
        if r["sim_status"] == "ok":
            assert float(r["sim_max_disp_mm"]) >= 0.0
            assert 0.0 <= float(r["sim_max_rot_deg"]) <= 180.0
            assert float(r["sim_time_s"]) > 0.0
        assert float(r["plan_time_s"]) > 0.0
        # the top grasp is re-validated 3 times with the palm perturbed (the default)
        if r["rank"] == "0":
            assert r["heldout_runs"] == "3"
            assert round(3 * float(r["heldout_success_rate"]), 9) in (0, 1, 2, 3)
        else:
            assert r["heldout_runs"] == r["heldout_success_rate"] == ""
    summary = read_csv(out / "summary.csv")
    assert {r["planner"] for r in summary} == {"synergy", "anneal"}
    for r in summary:
        cols = ("force_closure_rate", "top1_sim_success", "topk_sim_success")
        for col in (*cols, "top1_heldout_success"):
            assert r[col] == "" or 0.0 <= float(r[col]) <= 1.0
        assert float(r["top1_sim_success"]) <= float(r["topk_sim_success"])
    meta = json.loads((out / "manifest.json").read_text())
    assert meta["config"]["quick"] and meta["config"]["planners"][1]["params"] == {"steps": 300}
    for name in ("success_by_object", "epsilon_by_planner", "plan_time_vs_epsilon"):
        with Image.open(out / f"{name}.png") as im:
            assert im.format == "PNG"
    gifs = list((out / "demos").glob("*/demo.gif"))
    assert gifs, "no demo GIF was rendered"
    with Image.open(gifs[0]) as im:
        assert im.format == "GIF" and im.n_frames > 1
