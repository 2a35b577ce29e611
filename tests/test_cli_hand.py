"""The ``handsim`` command line: help, version, hand and synergies commands, errors."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import handsim
from handsim.cli import main


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "handsim", *args], capture_output=True, text=True, timeout=120
    )


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert handsim.__version__ in capsys.readouterr().out
    assert main([]) == 0
    assert "hand" in capsys.readouterr().out


def test_hand_info_lists_every_joint(capsys):
    assert main(["hand", "info"]) == 0
    out = capsys.readouterr().out
    assert "20 revolute joints, 15 independent coordinates" in out
    assert "= 0.6667 * index_pip" in out and "fixed at 0" in out
    assert out.count("independent") == 16  # 15 rows + the header line


def test_hand_render_writes_a_picture(tmp_path, capsys):
    out = tmp_path / "hand.png"
    assert main(["hand", "render", "--pose", "power", "--size", "160x120", "--out", str(out)]) == 0
    img = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    assert img.shape == (120, 480, 3)
    assert img.std() > 10  # not blank
    skin = np.array([0.87, 0.72, 0.60]) * 255
    close = np.linalg.norm(img - skin, axis=2) < 80
    assert close.mean() > 0.01  # the hand's colour is present
    out2 = tmp_path / "z.png"
    assert (
        main(["hand", "render", "--synergy-z", "-1,0.5", "--size", "64x48", "--out", str(out2)])
        == 0
    )
    assert out2.is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["hand", "render", "--pose", "fist", "--out", "x.png"], "pose must be one of"),
        (["hand", "render", "--synergy-z", "1,a", "--out", "x.png"], "comma-separated numbers"),
        (["hand", "render", "--size", "big", "--out", "x.png"], "WIDTHxHEIGHT"),
        (["hand", "info", "--hand", "nohand"], "hand must be one of"),
        (["synergies", "fit", "missing.csv", "--out", "b.npz"], "not found"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_synergies_fit_cli(tmp_path, hand, capsys):
    rng = np.random.default_rng(1)
    from handsim.synergy import SynergyBasis, santello

    base = santello(2, hand)
    q = base.to_joints(rng.normal(scale=0.3, size=(50, 2)), clip=False)[0]
    path = tmp_path / "p.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(hand.joint_names)
        w.writerows(q.tolist())
    out = tmp_path / "basis.json"
    assert main(["synergies", "fit", str(path), "--out", str(out)]) == 0
    assert "fitted k = 2" in capsys.readouterr().out
    assert SynergyBasis.load(out).k == 2
    assert main(["synergies", "show", "--k", "3"]) == 0
    assert "basis santello: k = 3" in capsys.readouterr().out


def test_console_script_prints_no_traceback(tmp_path):
    result = run("hand", "render", "--pose", "fist", "--out", str(tmp_path / "x.png"))
    assert result.returncode == 2
    assert result.stderr.strip().startswith("handsim hand: error: pose must be one of")
    assert "Traceback" not in result.stderr and "pybullet build time" not in result.stdout
