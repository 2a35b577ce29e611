"""The bad-input corpus: every input a user got a traceback, a hang or a misleading
message from, with the exact outcome the CLI gives now (one line, non-zero exit)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import trimesh

from handsim.cli import build_parser, main
from handsim.objects.repair import LIMITS, MESH_SUFFIXES

#: A hang guard for the subprocess runs (the outcomes below take seconds).
HANG_S = 120


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_clean_line(text: str) -> None:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, text
    assert "Traceback" not in text and "ModuleNotFoundError" not in text


# ------------------------------------------------------------------ mesh files
def test_a_mesh_over_the_face_limit_is_refused_by_check_and_plan_alike(tmp_path):
    big = trimesh.creation.icosphere(subdivisions=7, radius=0.04)  # 327,680 faces
    assert len(big.faces) > LIMITS.max_faces
    path = tmp_path / "scan.stl"
    big.export(path)
    expected = f"mesh has {len(big.faces):,} faces; handsim accepts at most {LIMITS.max_faces:,}"
    for argv, code in ((["objects", "check", str(path)], 1), (["plan", str(path)], 2)):
        t0 = time.monotonic()
        proc = subprocess.run(
            [sys.executable, "-m", "handsim", *argv],
            capture_output=True,
            text=True,
            timeout=HANG_S,
        )
        elapsed = time.monotonic() - t0
        assert proc.returncode == code, proc.stderr
        text = proc.stdout + proc.stderr
        assert expected in text and "simplify it first" in text
        assert_one_clean_line(text)
        print(f"{argv[0]}: refused in {elapsed:.1f} s")


def _good_mesh(suffix: str, path):
    box = trimesh.creation.box(extents=(0.05, 0.04, 0.03))
    box.export(path)
    return path


@pytest.mark.parametrize("suffix", MESH_SUFFIXES)
def test_every_listed_format_reads_a_good_file_and_refuses_junk(suffix, tmp_path, capsys):
    good = _good_mesh(suffix, tmp_path / f"box{suffix}")
    code, out, _ = run_cli(capsys, "objects", "check", str(good))
    assert code == 0 and "usable: 12 faces" in out, out
    rng = np.random.default_rng(0)
    for name, data in (
        ("random", rng.integers(0, 256, 3000, dtype=np.uint8).tobytes()),
        ("text", b"solid junk\n" + b"not a facet\n" * 50),
        ("latin1", "vertices à é ü\n".encode("latin-1") * 40),
    ):
        junk = tmp_path / f"{name}{suffix}"
        junk.write_bytes(data)
        code, out, err = run_cli(capsys, "objects", "check", str(junk))
        assert code == 1, out + err
        assert out.startswith(f"{junk}: unusable: "), out
        assert_one_clean_line(out + err)


def test_a_single_triangle_is_one_clear_sentence(tmp_path, capsys):
    path = tmp_path / "tri.stl"
    trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], [[0, 1, 2]]).export(path)
    code, out, err = run_cli(capsys, "objects", "check", str(path))
    assert code == 1
    assert out.strip() == (
        f"{path}: unusable: mesh is open and flat (1 faces in one plane): it encloses no volume"
    )
    assert "QH" not in out + err and "qhull" not in (out + err).lower()


# ------------------------------------------------------------------ grasp files
@pytest.mark.parametrize(
    ("field", "index", "message"),
    [
        ("q", 7, "q must be 15 finite numbers (rad), got nan at index 7"),
        (
            "object_from_palm",
            (1, 3),
            "object_from_palm must be a 4×4 array of finite numbers, got inf at index [1, 3]",
        ),
    ],
)
def test_simulate_names_the_non_finite_entry(field, index, message, tmp_path, capsys):
    grasp = {"object_from_palm": np.eye(4).tolist(), "q": [0.1] * 15, "object_spec": "ycb:mug"}
    if field == "q":
        grasp["q"][index] = float("nan")
    else:
        grasp[field][index[0]][index[1]] = float("inf")
    path = tmp_path / "grasps.json"
    path.write_text(json.dumps({"schema": "handsim-grasps", "version": 2, "grasps": [grasp]}))
    code, _out, err = run_cli(capsys, "simulate", str(path))
    assert code == 2
    assert err.strip() == f"handsim simulate: error: grasps.json[0]: {message}"


# ------------------------------------------------------------------ bench configs
def test_bench_validates_planner_parameters_before_any_work(tmp_path, capsys):
    cfg = tmp_path / "k0.toml"
    cfg.write_text(
        'objects = ["ycb:055_baseball"]\n[[planners]]\nname = "synergy"\nparams = { k = 0 }\n'
    )
    out_dir = tmp_path / "out"
    code, _out, err = run_cli(capsys, "bench", str(cfg), "--out", str(out_dir))
    assert code == 2
    assert err.strip() == "handsim bench: error: k must be an integer from 1 to 15, got 0"
    assert not out_dir.exists()


# ------------------------------------------------------------------ object options
OBJECT_COMMANDS = (
    ["plan", "ycb:mug"],
    ["demo", "ycb:mug", "--out", "d"],
    ["simulate", "g.json"],
    ["objects", "show", "ycb:mug", "--out", "x.png"],
    ["objects", "check", "x.stl"],
)


@pytest.mark.parametrize("argv", OBJECT_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_every_command_that_takes_an_object_takes_scale(argv, capsys):
    parser = build_parser()
    assert parser.parse_args([*argv, "--scale", "0.001"]).scale == 0.001
    with pytest.raises(SystemExit) as exc:
        parser.parse_args([*argv, "--scale", "-1"])
    assert exc.value.code == 2
    assert "--scale: must be a positive number, got '-1'" in capsys.readouterr().err


@pytest.mark.slow
def test_plan_takes_a_millimetre_mesh_with_its_scale(tmp_path, capsys):
    path = tmp_path / "box_mm.stl"
    trimesh.creation.box(extents=(50.0, 40.0, 60.0)).export(path)
    code, out, _ = run_cli(capsys, "objects", "check", str(path))
    assert "pass scale=0.001" in out
    code, out, err = run_cli(capsys, "plan", str(path), "--scale", "0.001", "--n", "1")
    assert code == 0, out + err
    assert "1 grasp(s)" in out.splitlines()[0]
