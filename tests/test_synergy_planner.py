"""The SynGrasp-style synergy planner and the shared approach/closing kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from handsim.collision import clearance
from handsim.errors import HandsimError
from handsim.objects import load
from handsim.synergy import load_basis
from planners import closing
from planners.base import get, grasps_equal
from planners.synergy import SynergyPlanner, axis_candidate_count


@pytest.fixture(scope="module")
def can():
    return load("primitive:cylinder:0.033,0.101:0.349")


@pytest.fixture(scope="module")
def can_grasps(hand, can):
    planner = SynergyPlanner()
    return planner, planner.plan(hand, can, 2, seed=0)


def test_finds_force_closure_grasps_on_a_can(can_grasps):
    _, grasps = can_grasps
    assert len(grasps) == 2, grasps.reason
    best = grasps[0]
    assert best.metrics.force_closure
    assert best.metrics.epsilon_l1 > 0.01
    # Ranked by epsilon, best first.
    assert grasps[0].metrics.epsilon_l1 >= grasps[1].metrics.epsilon_l1
    assert best.q.shape == (15,) and best.z.shape == (4,)
    assert best.planner == "synergy" and best.params["k"] == 4


def test_trace_invariants(hand, can, can_grasps):
    _, grasps = can_grasps
    for g in grasps:
        stages = [r.stage for r in g.trace]
        assert stages == ["pre_grasp", "contact", "force_closure"]
        pre, contact, fc = g.trace
        # Pre-grasp: no contact, no collision.
        c = clearance(hand, can, hand.link_poses(pre.q, pre.object_from_palm))
        assert c.min >= SynergyPlanner().pregrasp_clearance - 1e-4
        # Contact stage: >= 3 contacts, penetration <= 1 mm.
        assert contact.scores["n_contacts"] >= 3
        assert contact.scores["penetration_mm"] <= 1.0 + 1e-6
        # The returned grasp is never worse than the contact stage.
        assert fc.scores["epsilon_l1"] >= contact.scores["epsilon_l1"] - 1e-12
        assert g.metrics.epsilon_l1 == pytest.approx(fc.scores["epsilon_l1"])
        # The recorded synergy feasibility is the returned report's.
        assert fc.scores["synergy_feasible"] == float(closing.synergy_feasible(g.metrics))
        # Final penetration of the returned posture.
        final = clearance(hand, can, hand.link_poses(g.q, g.object_from_palm))
        assert final.penetration <= 1e-3 + 1e-6
        assert g.contacts.n >= 3 and closing.opposition(g.contacts)


def test_same_seed_same_grasps(hand, can, can_grasps):
    _, grasps = can_grasps
    again = SynergyPlanner().plan(hand, can, 2, seed=0)
    assert len(again) == len(grasps)
    assert all(grasps_equal(a, b) for a, b in zip(again, grasps, strict=True))


def test_ungraspable_objects_return_no_grasp_with_reason(hand):
    big = load("primitive:box:1,1,1:10")
    planner = SynergyPlanner()
    out = planner.plan(hand, big, 3, seed=0)
    assert len(out) == 0 and "too large" in out.reason
    bead = load("primitive:sphere:0.0015:0.001")
    out = planner.plan(hand, bead, 3, seed=0)
    assert len(out) == 0 and "too small" in out.reason


def test_parameters_are_validated_and_reported():
    planner = get("synergy", k=6, n_candidates=10)
    assert planner.get_params()["k"] == 6 and planner.get_params()["n_candidates"] == 10
    with pytest.raises(HandsimError, match="no parameter"):
        get("synergy", kk=3)
    with pytest.raises(HandsimError, match="planner must be one of"):
        get("graspit")
    with pytest.raises(HandsimError, match="k must be an integer from 1 to 15, got 0"):
        SynergyPlanner(k=0).plan(None, None, 1, 0)
    with pytest.raises(HandsimError, match="n_grasps must be a positive integer"):
        SynergyPlanner().plan(None, None, 0, 0)


def test_approach_stops_at_first_contact(hand, can):
    basis = load_basis("santello", 4)
    z_open = basis.to_synergy(hand.pose("open"))
    q, _ = basis.to_joints(z_open)
    # Palm facing -x (the can's side), fingers up, palm centre 6 cm from the axis.
    t = np.eye(4)
    t[:3, :3] = np.column_stack([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])
    palm_centre = hand.keypoints(q)[0][hand.keypoint_names.index("palm_centre")]
    t[:3, 3] = np.array([0.06, 0.0, 0.0]) - t[:3, :3] @ palm_centre
    assert closing.palm_normal(t) == pytest.approx([-1.0, 0, 0])
    settings = closing.CloseSettings()
    hit, why = closing.approach(hand, can, q, t, settings)
    assert hit is not None, why
    c = clearance(hand, can, hand.link_poses(q, hit)).min
    assert -1e-4 <= c <= settings.contact_tol + 1e-6
    # Moving on by 2 mm would penetrate.
    further = closing.translate(hit, 0.002 * closing.palm_normal(hit))
    assert clearance(hand, can, hand.link_poses(q, further)).min < 0


def test_adaptive_closing_freezes_touching_links(hand, can, can_grasps):
    _, grasps = can_grasps
    pre = grasps[0].trace[0]
    basis = load_basis("santello", 4)
    settings = closing.CloseSettings()
    t_contact, _ = closing.approach(hand, can, pre.q, pre.object_from_palm, settings)
    direction = np.array([-1.0, 0, 0, 0])
    result = closing.close_hand(hand, can, basis, pre.z, t_contact, direction, settings)
    assert result.penetration <= settings.max_penetration + 1e-6
    # Obstructed joints lag the synergy reference (underactuated adaptation).
    assert np.linalg.norm(result.q - result.q_ref) > 0.05
    touching = [li for li, c in result.link_clearance.items() if c <= settings.contact_tol]
    assert len(touching) >= 3


def test_round_objects_get_wrap_candidates_around_their_long_axis(hand, can):
    # The can (101 x 66 x 66 mm) is "round" (not 1.6x longer than wide); a third of
    # its candidates must still face the side with the knuckle line along the axis.
    planner = SynergyPlanner()
    basis = load_basis(planner.basis, planner.k)
    q_open, _ = basis.to_joints(basis.to_synergy(hand.pose("open")))
    poses, kind = planner._candidates(hand, can, np.random.default_rng(0), q_open)
    assert kind == "round"
    axis = np.array([0.0, 0.0, 1.0])  # trimesh's cylinder axis
    palm_normal, knuckles = poses[:, :3, 2], poses[:, :3, 0]
    wraps = (np.abs(palm_normal @ axis) < 1e-6) & (np.abs(np.abs(knuckles @ axis) - 1) < 1e-6)
    assert wraps.sum() >= planner.n_candidates // 3


def test_axis_candidates_only_where_the_object_has_an_axis():
    n = 96
    assert axis_candidate_count(np.array([0.101, 0.066, 0.066]), n) == n // 3  # soup can
    assert axis_candidate_count(np.array([0.19, 0.053, 0.036]), n) == n // 3  # banana
    assert axis_candidate_count(np.array([0.085, 0.073, 0.028]), n) == n // 3  # box
    assert axis_candidate_count(np.array([0.08, 0.08, 0.08]), n) == 0  # ball
    assert axis_candidate_count(np.array([0.076, 0.076, 0.057]), n) == 0  # cube-like


def test_straddling_candidates_centre_the_open_hand_on_the_axis_and_clear_it(hand, can):
    # The straddling family puts the open hand's grasp centre on the can's long axis in
    # a random orientation, then backs the hand off along its palm normal until clear:
    # every pose is collision-free and its grasp centre is a point of the axis moved
    # back (never forward) along the palm's +z.
    planner = SynergyPlanner()
    basis = load_basis(planner.basis, planner.k)
    q_open, _ = basis.to_joints(basis.to_synergy(hand.pose("open")))
    axes, extents = closing.object_frame(can)
    poses = planner._straddling_candidates(
        hand, can, np.random.default_rng(0), q_open, axes, extents, 24
    )
    assert poses.shape == (24, 4, 4)
    names = hand.keypoint_names
    fingers = [names.index(f"{f}_tip") for f in ("index", "middle", "ring", "little")]
    backed_off = 0
    for pose in poses:
        c = clearance(hand, can, hand.link_poses(q_open, pose))
        assert c.min >= planner.pregrasp_clearance - 1e-6
        pos, _ = hand.keypoints(q_open, pose)
        centre = 0.5 * (pos[names.index("thumb_tip")] + pos[fingers].mean(axis=0))
        (along, back), *_ = np.linalg.lstsq(np.column_stack([axes[:, 0], pose[:3, 2]]), centre)
        assert np.allclose(along * axes[:, 0] + back * pose[:3, 2], centre, atol=1e-9)
        assert abs(along) <= 0.25 * extents[0] + 1e-9
        assert back >= -1e-9
        backed_off += back > 0.01
    assert backed_off >= 12  # most start inside the can and had to back off


def test_only_objects_wide_enough_to_fill_the_hand_are_straddled(hand, can, monkeypatch):
    planner = SynergyPlanner()
    basis = load_basis(planner.basis, planner.k)
    q_open, _ = basis.to_joints(basis.to_synergy(hand.pose("open")))
    calls = []
    original = SynergyPlanner._straddling_candidates

    def counted(self, *args):
        calls.append(args[-1])
        return original(self, *args)

    monkeypatch.setattr(SynergyPlanner, "_straddling_candidates", counted)
    poses, _ = planner._candidates(hand, can, np.random.default_rng(0), q_open)
    assert calls == [int(planner.n_candidates * planner.straddle_share)]
    assert len(poses) == planner.n_candidates
    marker = load("primitive:cylinder:0.009,0.12:0.02")
    assert closing.object_frame(marker)[1][1] < planner.straddle_min_width
    poses, _ = planner._candidates(hand, marker, np.random.default_rng(0), q_open)
    assert calls == [int(planner.n_candidates * planner.straddle_share)]
    assert len(poses) == planner.n_candidates
