"""Classifier-driven synergy control: placement geometry (fast) and the physics of one
grasp and of the demo (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from handsim.graspclass import control as ctl
from handsim.graspclass.data import frame_set
from handsim.graspclass.synergies import extract
from handsim.motion.synth import TrajectoryGenerator
from handsim.objects import load
from handsim.sim import placement as pl
from handsim.sim.heuristic import PALM_FACE_Z


@pytest.fixture(scope="module")
def postures(hand):
    trials = TrajectoryGenerator(n_subjects=6, grasps=[1, 10, 11], seed=2).generate()
    return ctl.type_postures(hand, extract(frame_set(trials)), trials)


def test_type_postures_are_hand15_postures_within_the_limits(hand, postures):
    assert sorted(postures) == [1, 10, 11]
    for q in postures.values():
        assert q.shape == (15,) and np.all(q >= hand.lower) and np.all(q <= hand.upper)
    # the power sphere closes the little finger less than the large diameter (docs/motion.md)
    j = hand.joint_names.index("little_pip")
    assert postures[11][j] < postures[1][j]


@pytest.mark.parametrize("name", ["rod", "cube", "sphere"])
def test_the_palm_faces_the_object_with_its_longest_axis_across(name):
    obj = load(ctl.PRIMITIVES[name])
    placement = ctl.placement_for(name)
    t = ctl.palm_pose(obj, placement)
    assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3)) and np.linalg.det(t[:3, :3]) > 0
    centre = np.linalg.inv(t) @ np.append(obj.center_mass, 1.0)
    assert centre[1] == pytest.approx(placement.palm_y)
    # the object's surface is `gap` below the palm face along the palm normal (-z)
    pts = (np.linalg.inv(t) @ np.c_[obj.mesh.vertices, np.ones(len(obj.mesh.vertices))].T).T
    assert pts[:, 2].max() == pytest.approx(PALM_FACE_Z - placement.gap, abs=1e-9)
    if name == "rod":  # the rod's axis (object z) lies across the palm (palm x)
        assert abs(t[:3, 0] @ np.array([0.0, 0.0, 1.0])) == pytest.approx(1.0)


def test_objects_for_pairs_group_one_with_the_seeds_objects():
    assert [n for n, _ in ctl.objects_for(11, "primitives")] == ["sphere"]
    assert len(ctl.objects_for(1, "all")) == 4
    assert ctl.objects_for(18, "primitives") == []
    with pytest.raises(ValueError, match="objects must be"):
        ctl.objects_for(1, "both")


@pytest.mark.slow
def test_the_power_sphere_posture_holds_the_sphere_under_the_lenient_protocol(hand, postures):
    grasp, result = ctl.execute(hand, ctl.PRIMITIVES["sphere"], postures[11], preset="lenient")
    assert result.status == "ok", result.reason
    assert result.success, result.reason
    assert result.n_contacts >= 3
    assert grasp.planner == "graspclass-synergy"


@pytest.mark.slow
def test_the_power_sphere_posture_holds_the_sphere_under_the_strict_protocol(hand, postures):
    """At the earlier 100 solver iterations the sphere turned 15.2 deg under +z (limit
    15 deg); at the default 400 it holds (docs/graspclass.md)."""
    _, result = ctl.execute(hand, ctl.PRIMITIVES["sphere"], postures[11])
    assert result.status == "ok", result.reason
    assert result.success, result.reason


@pytest.mark.slow
def test_demo_writes_a_gif_per_object_with_the_prediction_drawn(tmp_path):
    from PIL import Image

    from handsim.graspclass.demo import run_demo

    paths = run_demo(tmp_path, subjects=6, iterations=100, size=(160, 120))
    assert [p.name for p in paths] == ["type1_rod.gif", "type10_cube.gif", "type11_sphere.gif"]
    with Image.open(paths[0]) as img:
        assert img.n_frames > 5 and img.size == (160, 120)


def test_the_search_grid_faces_the_object_from_two_axes_at_every_turn_and_offset():
    obj = load(ctl.PRIMITIVES["cube"])
    placements = pl.search_placements(obj)
    grid = pl.SEARCH_GRID
    assert len(placements) == np.prod([len(v) for v in grid.values()])
    verts = np.c_[obj.mesh.vertices, np.ones(len(obj.mesh.vertices))]
    for t, values in placements[:: len(placements) // 17]:
        assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3)) and np.linalg.det(t[:3, :3]) > 0
        palm = np.linalg.inv(t)
        centre = palm @ np.append(obj.center_mass, 1.0)
        assert centre[:2] == pytest.approx([values["palm_x"], values["palm_y"]])
        assert (palm @ verts.T)[2].max() == pytest.approx(PALM_FACE_Z - values["gap"], abs=1e-9)


@pytest.fixture(scope="module")
def cube_search(hand, postures):
    obj = load(ctl.PRIMITIVES["cube"])
    return obj, pl.search_grasp(hand, obj, postures[10], planner="graspclass-synergy")


def test_the_searched_grasp_is_force_closure_and_certified(hand, cube_search):
    obj, grasp = cube_search
    assert grasp.metrics.force_closure and grasp.metrics.epsilon_l1 > 0
    assert len(grasp.contacts.links) >= pl.MIN_CONTACTS
    assert grasp.penetration <= pl.SEARCH_TOL
    assert grasp.params["method"] == "search"
    # every contact lies on the object's surface, its normal pointing inward
    points, normals = grasp.contacts.points, grasp.contacts.normals
    assert np.abs(obj.signed_distance(points)).max() < 1e-3
    assert np.all(obj.signed_distance(points + 0.002 * normals) < 0)
    assert np.all(obj.signed_distance(points - 0.002 * normals) > 0)


def test_cover_contacts_refuses_a_penetrating_posture(hand):
    obj = load(ctl.PRIMITIVES["cube"])
    t = ctl.palm_pose(obj, ctl.Placement(gap=-0.005))  # the palm 5 mm inside the cube
    assert pl.cover_contacts(hand, obj, t, hand.pose("open")) is None


def test_execute_names_the_placement_methods(hand, postures):
    with pytest.raises(ValueError, match="method must be one of"):
        ctl.execute(hand, ctl.PRIMITIVES["cube"], postures[10], method="grid")


@pytest.mark.slow
def test_the_searched_power_disk_grasp_holds_the_cube_under_the_strict_protocol(hand, postures):
    """The rule's placement leaves every contact on one face of the cube, which slides
    out under the strict protocol; the searched, force-closure placement holds it
    (docs/graspclass.md)."""
    grasp, result = ctl.execute(hand, ctl.PRIMITIVES["cube"], postures[10])
    assert grasp.metrics.force_closure
    assert result.status == "ok", result.reason
    assert result.success, result.reason


def test_control_cli_rejects_bad_heldout_runs_before_training(tmp_path, capsys):
    from handsim.cli import main

    assert main(["graspclass", "control", "--heldout", "-1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "non-negative integer" in err[0]
    assert not (tmp_path / "trials.csv").exists()


@pytest.mark.slow
def test_control_cli_writes_trials_with_the_searched_grasps(tmp_path):
    import csv
    import json

    from handsim.cli import main

    code = main(
        ["graspclass", "control", "--subjects", "6", "--objects", "primitives",
         "--iterations", "100", "--heldout", "1", "--out", str(tmp_path)]
    )  # fmt: skip
    assert code == 0
    rows = list(csv.DictReader((tmp_path / "trials.csv").open()))
    assert rows and {r["object"] for r in rows} <= {"rod", "cube", "sphere"}
    for r in rows:
        assert r["status"] == "ok" and r["force_closure"] == "True"
        assert float(r["penetration_mm"]) <= 1.0
        assert r["heldout_success_rate"] in ("0.0", "1.0")
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["method"] == "search" and manifest["heldout_runs"] == 1
    assert "heldout_pct" in (tmp_path / "summary.md").read_text()
