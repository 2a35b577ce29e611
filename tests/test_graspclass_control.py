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
