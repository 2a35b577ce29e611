"""Rendering a grasp execution and the simulate/demo commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from handsim.cli import main
from handsim.grasp import read_grasps, write_grasps
from handsim.objects import load
from handsim.objects.bullet import OBJECT_RGBA
from handsim.sim.heuristic import power_grasp

BALL_SPEC = "primitive:sphere:0.0275:0.058"


@pytest.fixture(scope="module")
def grasps_file(tmp_path_factory, hand):
    path = tmp_path_factory.mktemp("grasps") / "grasps.json"
    write_grasps(path, [power_grasp(hand, load(BALL_SPEC))])
    return path


def test_grasps_json_round_trip(grasps_file, hand):
    (g,) = read_grasps(grasps_file)
    assert g.object_spec == BALL_SPEC and g.q.shape == (15,) and g.z.size == 0
    data = json.loads(grasps_file.read_text())
    assert data["schema"] == "handsim-grasps" and data["version"] == 2
    assert set(data["grasps"][0]) >= {"rank", "object_from_palm", "q", "z", "object_spec", "mu"}


def _doc(entry) -> str:
    return json.dumps({"schema": "handsim-grasps", "version": 2, "grasps": [entry]})


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (_doc({}), "must have 'object_from_palm'"),
        ("not json", "not valid JSON"),
        (_doc({"object_from_palm": [[1]], "q": []}), "object_from_palm must be a 4×4 array"),
        ("[]", "is not a handsim grasps file"),
        (json.dumps({"schema": "handsim-grasps", "version": 1, "grasps": []}), "version 1"),
    ],
)
def test_bad_grasps_file_is_one_line_exit_2(tmp_path, capsys, content, message):
    bad = tmp_path / "g.json"
    bad.write_text(content)
    assert main(["simulate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.slow
def test_demo_writes_frames_gif_and_result(tmp_path, grasps_file, capsys):
    out = tmp_path / "demo"
    assert (
        main(
            ["demo", BALL_SPEC, "--grasp", str(grasps_file), "--out", str(out), "--size", "160x120"]
        )
        == 0
    )
    frames = sorted(out.glob("frame_*.png"))
    assert len(frames) >= 10
    stages = {f.stem.split("_", 2)[2] for f in frames}
    assert {"pregrasp", "close", "squeeze"} <= stages and any(
        s.startswith("disturb") for s in stages
    )
    gif = Image.open(out / "demo.gif")
    assert gif.n_frames == len(frames) and gif.size == (160, 120)
    colour = np.array(OBJECT_RGBA[:3]) * 255
    for f in frames[::5]:
        img = np.asarray(Image.open(f).convert("RGB"), dtype=float)
        assert img.shape == (120, 160, 3) and img.var() > 100.0
        # the ball's blue is present: pixels close to its colour (shading aside)
        blue = (img[..., 2] > img[..., 0] + 60) & (np.abs(img - colour).max(-1) < 120)
        assert blue.sum() > 20, f.name
    # the camera is fitted to hand and object: between the banners, they span most of it
    first = np.asarray(Image.open(frames[0]).convert("RGB"), dtype=float)[20:-20]
    rows, cols = np.nonzero((first < 235).any(axis=2))
    assert max(np.ptp(rows) / first.shape[0], np.ptp(cols) / first.shape[1]) > 0.7
    sheet = Image.open(out / "contact_sheet.png")
    assert sheet.size[0] == 4 * 80 and sheet.size[1] % 60 == 0
    result = json.loads((out / "result.json").read_text())
    assert result["result"]["protocol"] == "disturb" and "success" in result["result"]
    assert len(result["grasp"]["q"]) == 15


@pytest.mark.slow
def test_simulate_prints_a_table(grasps_file, capsys):
    assert main(["simulate", str(grasps_file), "--preset", "lenient"]) == 0
    out = capsys.readouterr().out
    assert "max_disp_mm" in out and "1/1 grasps succeeded (disturb, lenient)" in out


def test_egl_renderer_draws_the_scene_or_falls_back(hand):
    """--renderer egl: the EGL plugin (Mesa's software EGL works headless) draws the
    same kind of frame TinyRenderer does; without the plugin it falls back to it."""
    from handsim.sim.demo import FrameRecorder
    from handsim.sim.execute import StepEvent
    from handsim.sim.world import World

    ball = load(BALL_SPEC)
    g = power_grasp(hand, ball)
    colour = np.array(OBJECT_RGBA[:3]) * 255
    images = {}
    for renderer in ("tiny", "egl"):
        recorder = FrameRecorder(size=(160, 120), renderer=renderer)
        with World(on_connect=recorder.on_connect) as world:
            sim_ball = world.add_object(ball, np.eye(4))
            sim_hand = world.add_hand(hand, g.object_from_palm, g.q)
            img = recorder.render(StepEvent("settle", 0, 1, world, sim_hand, sim_ball))
        assert img.shape == (120, 160, 3) and img.var() > 100.0, renderer
        blue = (img[..., 2] > img[..., 0] + 60) & (np.abs(img - colour).max(-1) < 120)
        assert blue.sum() > 20, renderer
        images[renderer] = (img, recorder._hardware)
    assert images["tiny"][1] is False


@pytest.mark.slow
def test_demo_plans_with_the_named_planner(tmp_path, capsys):
    out = tmp_path / "planned"
    argv = ["demo", "ycb:055_baseball", "--planner", "synergy", "--out", str(out)]
    assert main([*argv, "--size", "160x120"]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["grasp"]["planner"] == "synergy"
    assert result["grasp"]["object_spec"] == "ycb:055_baseball"
    assert "heuristic" not in capsys.readouterr().err
