"""The benchmark runner: config validation, tables, crash rows, determinism, CLI.

The runner's mechanics are tested with the toy planner of ``bench_helpers`` (named by
import path in the configs); the real planners are exercised in test_bench_slow.py.
"""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import numpy as np
import pytest

from handsim.bench import default_config, load_config, quick, run_bench
from handsim.bench.config import parse_config
from handsim.bench.jobs import make_jobs
from handsim.bench.summary import reason_class
from handsim.bench.tables import (
    COLUMNS,
    TIMING_COLUMNS,
    TrialsWriter,
    drop_timing,
    read_trials,
    repair,
)
from handsim.cli import main
from handsim.errors import HandsimError

TOY = "bench_helpers:ToyPlanner"
HERE = Path(__file__).resolve().parent
#: Two cheap catalogue objects of different recipes.
OBJECTS = ["ycb:055_baseball", "ycb:004_sugar_box"]


def toy_config(tmp_path: Path, seeds=(0, 1, 2, 3, 4), **toy_params) -> Path:
    """A TOML config: 2 objects × (toy, toy_b) × seeds, no physics."""
    params = ", ".join(
        f"{k} = {list(v) if isinstance(v, tuple) else v!r}" for k, v in toy_params.items()
    )
    text = f"""
name = "toy"
objects = {OBJECTS!r}
grasps = 2
seeds = {list(seeds)!r}
protocol = "none"

[[planners]]
name = "{TOY}"
label = "toy"
params = {{ {params} }}

[[planners]]
name = "{TOY}"
label = "toy_b"
params = {{ jitter = 0.6 }}
"""
    path = tmp_path / "toy.toml"
    path.write_text(text)
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def key(row) -> tuple:
    return (row["object"], row["planner"], row["seed"], row["rank"])


# ------------------------------------------------------------------ config
def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('objects = ["ycb:mug"]\n[[planners]]\nname = "nope"', "planner must be one of ['syn"),
        ('objects = ["ycb:zz*"]\n[[planners]]\nname = "synergy"', "glob 'ycb:zz*' matches no"),
        ('objects = ["meshes/*.obj"]\n[[planners]]\nname = "synergy"', "matches no file"),
        (
            'objects = ["missing.obj"]\n[[planners]]\nname = "synergy"',
            "file 'missing.obj' not found",
        ),
        ('objects = ["ycb:unicorn"]\n[[planners]]\nname = "synergy"', "unknown catalogue object"),
        ('objects = ["pybullet:nope"]\n[[planners]]\nname = "synergy"', "pybullet_data has no"),
        (
            'objects = ["ycb:mug"]\nseed = 3\n[[planners]]\nname = "synergy"',
            "unknown key(s) ['seed']",
        ),
        ('objects = ["ycb:mug"]\nprotocol = "shake"\n[[planners]]\nname = "synergy"', "protocol"),
        ('objects = ["ycb:mug"]\ngrasps = 0\n[[planners]]\nname = "synergy"', "grasps must be"),
        ('objects = ["ycb:mug"]\n[[planners]]\nname = "synergy"\nparams = {bogus = 1}', "bogus"),
        ('objects = ["ycb:mug"]\n[[planners]]\nname = "no_such_module:X"', "cannot import"),
        (
            'objects = ["ycb:mug"]\n[[planners]]\nname = "synergy"\n[[planners]]\nname = "synergy"',
            "unique",
        ),
        ("objects = [", "not valid TOML"),
        (
            'objects = ["ycb:mug"]\nheldout = {runs = -1}\n[[planners]]\nname = "synergy"',
            "heldout.runs: perturbed executions must be a non-negative integer",
        ),
        (
            'objects = ["ycb:mug"]\nheldout = {trials = 3}\n[[planners]]\nname = "synergy"',
            "heldout: unknown key(s) ['trials']",
        ),
        (
            'objects = ["ycb:mug"]\nheldout = {pose_noise_m = 0, pose_noise_rad = 0}\n'
            '[[planners]]\nname = "synergy"',
            "with no pose noise",
        ),
        (
            'objects = ["ycb:mug"]\nheldout = {pose_noise_m = "1 mm"}\n'
            '[[planners]]\nname = "synergy"',
            "heldout.pose_noise_m must be a number",
        ),
    ],
)
def test_config_errors_name_the_culprit(tmp_path, text, message):
    with pytest.raises(HandsimError) as exc:
        load_config(write(tmp_path, text))
    assert message in str(exc.value)


def test_cli_rejects_a_bad_config_in_one_line_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "bench",
            str(write(tmp_path, 'objects = ["nope.stl"]\nplanners = ["synergy"]')),
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "nope.stl" in err and "Traceback" not in err
    assert not out.exists()
    assert main(["bench", str(tmp_path / "absent.toml")]) == 2
    assert "not found" in capsys.readouterr().err


def test_unknown_planners_and_sim_fields_are_errors():
    with pytest.raises(HandsimError, match="planner must be one of"):
        parse_config({"objects": ["ycb:mug"], "planners": ["synergy", "ghost"]})
    with pytest.raises(HandsimError, match="cannot import 'planners.ghost"):
        parse_config({"objects": ["ycb:mug"], "planners": ["planners.ghost:Ghost"]})
    with pytest.raises(HandsimError, match=r"sim: unknown SimConfig fields \['shake_hz'\]"):
        parse_config({"objects": ["ycb:mug"], "planners": ["synergy"], "sim": {"shake_hz": 2}})
    with pytest.raises(HandsimError, match="sim: disturb_time must be > 0"):
        parse_config({"objects": ["ycb:mug"], "planners": ["synergy"], "sim": {"disturb_time": 0}})
    cfg = parse_config(
        {"objects": ["ycb:mug"], "planners": ["synergy-physics"], "sim": {"disturb_time": 2.0}}
    )
    assert cfg.to_dict()["sim"]["disturb_time"] == 2.0  # the manifest records every field
    assert cfg.to_dict()["sim"]["max_rotation_deg"] == 15.0


def test_globs_ranges_and_paths_expand(tmp_path):
    (tmp_path / "meshes").mkdir()
    for name in ("b.obj", "a.obj"):
        (tmp_path / "meshes" / name).write_text("v 0 0 0\n")
    cfg = load_config(
        write(
            tmp_path,
            'objects = ["ycb:*", "ycb:mug", "pybullet:random/000-002", "pybullet:duck", '
            '"meshes/*.obj"]\n[[planners]]\nname = "synergy"',
        )
    )
    from handsim.objects import catalogue

    n = len(catalogue.entries())
    assert cfg.objects[:n] == tuple(e.spec for e in catalogue.entries())
    assert cfg.objects[n : n + 4] == (
        "pybullet:random/000",
        "pybullet:random/001",
        "pybullet:random/002",
        "pybullet:duck",
    )
    assert [Path(p).name for p in cfg.objects[n + 4 :]] == ["a.obj", "b.obj"]  # sorted, no dupes
    assert len(cfg.objects) == n + 6


def test_default_and_quick_configs():
    from handsim.objects import catalogue
    from planners import base

    cfg = default_config()
    families = {catalogue.find(s.split(":", 1)[1]).recipe for s in cfg.objects}
    assert len(cfg.objects) >= 6 and len(families) >= 6
    labels = [p.label for p in cfg.planners]
    targets = [p.target for p in cfg.planners]
    assert {t.removesuffix("-physics") for t in targets} <= set(base.available())
    assert labels == ["synergy", "synergy-physics", "energy", "anneal", "primitives"]
    physics = next(p for p in cfg.planners if p.label == "synergy-physics")
    assert physics.target == "synergy-physics" and physics.params == {}
    assert next(p for p in cfg.planners if p.label == "anneal").params == {"steps": 300}
    assert cfg.demo and cfg.protocol == "disturb"
    spec = parse_config({"objects": ["ycb:*"], "seeds": 3, "grasps": 5, "planners": [TOY]})
    q = quick(spec)
    assert spec.seeds == (0, 1, 2) and q.seeds == (0,) and q.grasps == 2
    recipes = [catalogue.find(s.split(":", 1)[1]).recipe for s in q.objects]
    assert len(q.objects) == 6 and len(set(recipes)) == 6
    assert quick(q) is q


def test_ycb_like_config_lists_the_whole_catalogue_and_all_planners():
    from handsim.objects import catalogue
    from planners import base

    cfg = load_config(HERE.parent / "benchmarks" / "ycb_like.toml")
    assert cfg.objects == tuple(e.spec for e in catalogue.entries())
    names = sorted(base.REGISTRY)
    assert sorted(p.target for p in cfg.planners) == sorted(names + [f"{n}-physics" for n in names])
    assert cfg.protocol == "disturb" and cfg.demo and len(cfg.seeds) >= 3


# ------------------------------------------------------------------ tables
def test_repair_drops_partial_lines_and_partial_trials(tmp_path):
    path = tmp_path / "trials.csv"
    base = {"planner": "p", "status": "ok", "n_grasps": 2}
    with TrialsWriter(path) as w:
        w.write_trial([{**base, "object": "a", "seed": 0, "rank": r} for r in (0, 1)])
        w.write_trial([{**base, "object": "b", "seed": 0, "rank": 0}])  # 1 of 2 rows
        w.write_trial([{**base, "object": "c", "seed": 0, "rank": -1, "n_grasps": 0}])
    with path.open("a") as fh:
        fh.write("d,p,0,0,ok,,2,fam")  # a write cut short by kill -9
    assert [r["object"] for r in read_trials(path)] == ["a", "a", "c"]
    repaired = repair(path)
    assert repaired.done == {("a", "p", 0), ("c", "p", 0)}
    assert repaired.partial_line and repaired.incomplete == (("b", "p", 0),)
    assert repaired.dropped_rows == 1
    assert repaired.describe() == (
        "a partly written last line and 1 row(s) of 1 unfinished trial(s) (b × p × seed 0)"
    )
    text = path.read_text()
    assert text.endswith("\n") and text.count("\n") == 4
    assert text.splitlines()[0].split(",") == list(COLUMNS)
    assert repair(path).describe() == ""  # a clean file: nothing more to discard


def test_a_trials_table_from_before_the_heldout_columns_still_reads(tmp_path):
    from handsim.bench.tables import ADDED_COLUMNS

    older = [c for c in COLUMNS if c not in ADDED_COLUMNS]
    row = dict.fromkeys(older, "")
    row |= {"object": "a", "planner": "p", "seed": "0", "rank": "0", "status": "ok"}
    row |= {"n_grasps": "1", "sim_success": "True"}
    path = tmp_path / "trials.csv"
    path.write_text(",".join(older) + "\n" + ",".join(row[c] for c in older) + "\n")
    (read,) = read_trials(path)
    assert list(read) == list(COLUMNS)
    assert read["sim_success"] == "True" and read["heldout_success_rate"] == ""
    path.write_text("object,planner\na,p\n")
    with pytest.raises(HandsimError, match="header does not match"):
        read_trials(path)


def test_the_heldout_rate_is_averaged_over_trials_with_empty_trials_as_zero():
    from handsim.bench.summary import group_stats

    def row(seed, rank, held, rate, status="ok"):
        return {
            "object": "o",
            "seed": seed,
            "rank": rank,
            "status": status,
            "error": "",
            "sim_success": held,
            "heldout_runs": "3" if rate != "" else "",
            "heldout_success_rate": rate,
            "force_closure": "True",
        }

    rows = [
        row(0, 0, "True", "0.6666666666666666"),
        row(0, 1, "True", ""),
        row(1, 0, "True", "0.0"),
        {**row(2, -1, "", ""), "status": "no_grasp", "error": "nothing"},
        row(3, 0, "False", "1.0"),
    ]
    stats = group_stats(rows, sim_on=True)
    assert stats["top1_sim_success"] == pytest.approx(2 / 4)
    assert stats["top1_heldout_success"] == pytest.approx((2 / 3 + 0 + 0 + 1) / 4)
    per_seed = [2 / 3, 0.0, 0.0, 1.0]
    assert stats["top1_heldout_success_seed_sd"] == pytest.approx(np.std(per_seed, ddof=1))
    # no held-out grading in the rows: the column stays empty
    bare = [{**r, "heldout_runs": "", "heldout_success_rate": ""} for r in rows]
    assert group_stats(bare, sim_on=True)["top1_heldout_success"] is None


def test_reason_classes_drop_numbers_and_details():
    assert reason_class("object slipped under +x, -y (worst +x: 62.1 mm)") == "object slipped"
    assert reason_class("plan: RuntimeError: boom 3") == "plan: RuntimeError"
    assert reason_class("no grasp from 96 candidates (box): x (3x)") == "no grasp from N candidates"
    assert reason_class("planned pose penetrates the object by 11.4 mm") == (
        "planned pose penetrates the object"
    )
    assert reason_class("") == "unspecified"


# ------------------------------------------------------------------ runs
@pytest.fixture(scope="module")
def toy_runs(tmp_path_factory):
    """The same toy sweep (with a raise, an exit, a SIGKILL and an empty trial) run
    twice: 2 workers and 1 worker."""
    tmp = tmp_path_factory.mktemp("toy")
    cfg = load_config(
        toy_config(tmp, raise_seeds=(1,), exit_seeds=(2,), kill_seeds=(3,), empty_seeds=(4,))
    )
    a = run_bench(cfg, tmp / "a", workers=2)
    b = run_bench(cfg, tmp / "b", workers=1)
    return cfg, a, b


def test_crashes_and_exceptions_become_error_rows_and_the_sweep_goes_on(toy_runs):
    cfg, a, _ = toy_runs
    rows = read_csv(a.files["trials"])
    assert list(rows[0]) == list(COLUMNS)
    by = {(r["object"], r["planner"], int(r["seed"])): r for r in rows if int(r["rank"]) <= 0}
    assert {k for k in by} == {j.key for j in make_jobs(cfg)}  # every trial has a row
    for obj in OBJECTS:
        raised, exited, killed, empty = (by[(obj, "toy", s)] for s in (1, 2, 3, 4))
        assert (
            raised["status"] == "error"
            and "plan: RuntimeError: toy planner asked" in raised["error"]
        )
        assert exited["status"] == "error" and "exited with status 3" in exited["error"]
        assert killed["status"] == "error" and "SIGKILL" in killed["error"]
        assert empty["status"] == "no_grasp" and empty["rank"] == "-1"
        assert "returns nothing for seed 4" in empty["error"]
        for r in (raised, exited, killed, empty):
            assert r["n_grasps"] == "0" and r["force_closure"] == ""
        ok = [r for r in rows if r["object"] == obj and r["status"] == "ok"]
        # toy seed 0 and toy_b seeds 0-4: two grasps each, real metrics
        assert len(ok) == 2 * 6
        for r in ok:
            assert r["force_closure"] in ("True", "False") and r["n_contacts"] == "4"
            if r["force_closure"] == "True":
                assert 0 < float(r["epsilon_l1"]) < 1 and float(r["gws_volume"]) > 0
            assert float(r["max_penetration_mm"]) == 0.0  # the toy wrist is 30 cm away
            assert r["sim_status"] == "off" and r["sim_success"] == ""
    assert a.status == {"ok": 24, "error": 6, "no_grasp": 2}


def test_same_config_gives_the_same_tables_whatever_the_workers(toy_runs):
    _, a, b = toy_runs
    rows_a, rows_b = read_csv(a.files["trials"]), read_csv(b.files["trials"])
    assert drop_timing(rows_a) == drop_timing(rows_b)
    assert [key(r) for r in rows_a] == sorted(
        (key(r) for r in rows_a),
        key=lambda k: (OBJECTS.index(k[0]), ["toy", "toy_b"].index(k[1]), int(k[2]), int(k[3])),
    )
    assert any(float(r["plan_time_s"]) > 0 for r in rows_a)  # timings are recorded
    sa = [
        {k: v for k, v in r.items() if k != "median_plan_time_s"}
        for r in read_csv(a.files["summary_csv"])
    ]
    sb = [
        {k: v for k, v in r.items() if k != "median_plan_time_s"}
        for r in read_csv(b.files["summary_csv"])
    ]
    assert sa == sb


def test_summary_manifest_and_plots(toy_runs):
    _, a, _ = toy_runs
    summary = {(r["planner"], r["object"]): r for r in read_csv(a.files["summary_csv"])}
    toy = summary[("toy", "ALL")]
    assert toy["trials"] == "10" and toy["grasps"] == "4" and toy["no_grasp"] == "2"
    assert toy["errors"] == "6" and toy["top1_sim_success"] == ""
    assert "plan: RuntimeError: 2" in toy["failures"]
    assert "no grasp: toy planner returns nothing for seed N: 2" in toy["failures"]
    assert "worker process died: killed: 2" in toy["failures"]
    rows = read_csv(a.files["trials"])
    grasps = [r for r in rows if r["planner"] == "toy_b" and r["object"] == OBJECTS[0]]
    fc = sum(r["force_closure"] == "True" for r in grasps) / len(grasps)
    assert float(summary[("toy_b", OBJECTS[0])]["force_closure_rate"]) == pytest.approx(fc)
    md = a.files["summary_md"].read_text()
    assert "## Per planner" in md and "| toy_b | ALL |" in md
    meta = json.loads(a.files["manifest"].read_text())
    assert meta["status"] == "complete" and meta["seeds"] == [0, 1, 2, 3, 4]
    assert meta["config"]["planners"][0]["target"] == TOY
    assert meta["versions"]["handsim"] and meta["versions"]["numpy"]
    assert meta["machine"]["cores"] >= 1 and meta["started"] <= meta["ended"]
    assert meta["git"] is None or len(meta["git"]["commit"]) == 40
    from PIL import Image

    for name in ("success_by_object", "epsilon_by_planner", "plan_time_vs_epsilon"):
        with Image.open(a.files[name]) as im:
            assert im.format == "PNG" and im.size[0] > 300
    saved = sorted((a.out_dir / "grasps").glob("*.json"))
    assert len(saved) == 12  # the trials that returned grasps
    from handsim.grasp import read_grasps

    grasps = read_grasps(saved[0])
    assert len(grasps) == 2 and grasps[0].q.shape == (15,) and grasps[0].object_spec


def test_existing_output_needs_resume_and_resume_needs_the_same_sweep(toy_runs, tmp_path):
    cfg, a, _ = toy_runs
    with pytest.raises(HandsimError, match="--resume"):
        run_bench(cfg, a.out_dir, workers=1)
    other = quick(cfg)
    with pytest.raises(HandsimError, match="different sweep"):
        run_bench(other, a.out_dir, workers=1, resume=True)
    before = read_csv(a.files["trials"])
    again = run_bench(cfg, a.out_dir, workers=1, resume=True)  # nothing left to do
    assert again.n_run == 0 and read_csv(a.files["trials"]) == before


def test_timeout_becomes_an_error_row(tmp_path):
    cfg = parse_config(
        {
            "objects": OBJECTS[:1],
            "seeds": [0, 1],
            "protocol": "none",
            "timeout_s": 3.0,
            "planners": [{"name": TOY, "params": {"sleep_s": 30.0, "empty_seeds": [0]}}],
        }
    )
    result = run_bench(cfg, tmp_path / "t", workers=2)
    rows = read_csv(result.files["trials"])
    assert [r["status"] for r in rows] == ["error", "error"]
    assert all("timeout" in r["error"] for r in rows)
    assert result.duration_s < 25


def test_cli_runs_a_config_and_prints_the_summary(tmp_path, capsys, caplog):
    cfg = toy_config(tmp_path, seeds=(0,))
    out = tmp_path / "cli"
    with caplog.at_level(logging.INFO):
        code = main(["bench", str(cfg), "--out", str(out), "--workers", "2", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0
    assert "| toy | ALL | 2 | 4 |" in captured.out
    assert "8 rows (ok=8) from 4 trials" in captured.out
    assert "bench:" not in captured.err  # no progress bar with --quiet
    assert any("[4/4]" in m for m in caplog.messages)
    assert {p.name for p in out.iterdir()} >= {
        "trials.csv",
        "summary.csv",
        "summary.md",
        "manifest.json",
        "success_by_object.png",
    }
    assert main(["bench", str(cfg), "--out", str(out), "--workers", "0"]) == 2


def test_timing_columns_are_the_only_ones_excluded():
    assert set(TIMING_COLUMNS) == {c for c in COLUMNS if c.endswith("_time_s")}


def test_scheduler_without_dask_gives_an_install_hint(monkeypatch, tmp_path):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    cfg = parse_config({"objects": OBJECTS[:1], "protocol": "none", "planners": [TOY]})
    with pytest.raises(HandsimError, match=r"pip install 'handsim\[dask\]'"):
        run_bench(cfg, tmp_path / "x", scheduler="tcp://127.0.0.1:8786")
    assert not (tmp_path / "x").exists()  # nothing started
