"""The palm placement search (handsim.sim.placement): batched closing, contacts and
the searched grasps of the primitives planner."""

from __future__ import annotations

import numpy as np
import pytest

import planners
from handsim.objects import load
from handsim.quality import evaluate_contacts
from handsim.sim import placement as pl
from handsim.sim import wrap
from handsim.sim.wrap import SphereCover
from planners.primitives.planner import FALLBACK_PASSES

CUBE = "primitive:box:0.05,0.05,0.05:0.12"


@pytest.fixture(scope="module")
def cube():
    return load(CUBE)


def test_closing_every_placement_at_once_matches_closing_each_alone(hand, cube):
    placements = pl.search_placements(cube)[::23]  # both normal axes, several turns
    poses = np.stack([t for t, _ in placements])
    q_open = hand.pose("open")
    q_to = np.clip(q_open + 1.2, hand.lower, hand.upper)
    batched = pl.close_chains(hand, cube, poses, q_open, q_to)
    alone = np.stack([pl.close_chains(hand, cube, t, q_open, q_to) for t in poses])
    assert batched.shape == (len(poses), hand.n_dof)
    assert np.array_equal(batched, alone)
    assert np.any(np.abs(batched - q_open).max(axis=1) > 0.1)  # the fingers did close
    contacts = pl.cover_contacts(hand, cube, poses, batched)
    for t, q, c in zip(poses, batched, contacts, strict=True):
        single = pl.cover_contacts(hand, cube, t, q)
        assert (c is None) == (single is None)
        if c is not None:
            assert c.links == single.links and np.array_equal(c.points, single.points)


def test_sampling_the_closing_paths_in_chunks_matches_sampling_them_whole(hand, cube, monkeypatch):
    poses = np.stack([t for t, _ in pl.search_placements(cube)[::17]])
    q_open = hand.pose("open")
    q_to = np.clip(q_open + 1.2, hand.lower, hand.upper)
    assert wrap.PATH_CHUNK < wrap.PATH_SAMPLES
    chunked = pl.close_chains(hand, cube, poses, q_open, q_to)
    monkeypatch.setattr(wrap, "PATH_CHUNK", wrap.PATH_SAMPLES)  # every sample at once
    whole = pl.close_chains(hand, cube, poses, q_open, q_to)
    assert np.array_equal(chunked, whole)


def test_placements_rank_as_the_full_hull_metrics_rank_them(hand, cube):
    q_target = np.clip(hand.pose("open") + 1.0, hand.lower, hand.upper)
    ranked = pl.ranked_placements(hand, cube, q_target)
    keys = []
    for g in ranked:
        full = evaluate_contacts(
            g.contacts, cube.center_mass, cube.characteristic_length,
            metrics=("force_closure", "hull"),
        )  # fmt: skip
        assert full.force_closure == g.metrics.force_closure
        if not full.force_closure:
            assert full.epsilon_l1 == 0.0 and g.metrics.status["hull"] == "skipped"
        else:
            assert full.epsilon_l1 == g.metrics.epsilon_l1 > 0
        keys.append((not full.force_closure, -full.epsilon_l1))
    assert {k[0] for k in keys} == {False, True}  # both kinds were ranked
    assert keys == sorted(keys)


def test_a_cover_refuses_postures_that_do_not_match_its_palm_poses(hand, cube):
    poses = np.stack([t for t, _ in pl.search_placements(cube)[:3]])
    cover = SphereCover(hand, cube, poses, "index_")
    with pytest.raises(ValueError, match="2 postures for 3 palm poses"):
        cover.gaps(np.zeros((2, hand.n_dof)))
    assert len(cover.take(np.array([0, 2])).t) == 2 and len(cover.repeat(4).t) == 12


@pytest.mark.slow
def test_the_primitives_planner_can_search_the_placement(hand):
    obj = load("primitive:cylinder:0.03,0.14:0.2")
    planner = planners.get("primitives", placement="search")
    result = planner.plan(hand, obj, n_grasps=2, seed=0)
    assert len(result.grasps) == 2, result.reason
    best, second = result.grasps
    assert best.planner == "primitives" and best.params["placement"] == "search"
    assert best.metrics.force_closure and best.penetration <= pl.SEARCH_TOL
    assert best.metrics.epsilon_l1 >= second.metrics.epsilon_l1
    assert [s.stage for s in best.trace] == ["pre_grasp", "contact", "force_closure"]
    assert set(best.trace[0].scores) >= {"normal_axis", "turn_deg", "palm_x", "palm_y"}
    assert best.z.shape == (4,) and best.k == 4
    # the closing started from the predicted movement's pre-grasp, not the open pose
    assert not np.allclose(best.q_pregrasp, hand.pose("open"))


@pytest.mark.slow
def test_the_fallback_passes_search_again_only_without_force_closure(hand):
    sponge = load("ycb:026_sponge")  # one pass: the best placement is not force closure
    one = planners.get("primitives", fallback=False).plan(hand, sponge, n_grasps=1, seed=0)
    more = planners.get("primitives").plan(hand, sponge, n_grasps=1, seed=0)
    assert not one.grasps[0].metrics.force_closure
    best = more.grasps[0]
    assert best.metrics.force_closure and best.penetration <= pl.SEARCH_TOL
    placed = best.trace[0].scores
    assert (placed["reach"], placed["gap"]) in FALLBACK_PASSES
    # where the first pass finds force closure, no further pass changes the grasp
    ball = load("primitive:sphere:0.035:0.06")
    a = planners.get("primitives", fallback=False).plan(hand, ball, n_grasps=1, seed=0)
    b = planners.get("primitives").plan(hand, ball, n_grasps=1, seed=0)
    assert a.grasps[0].metrics.force_closure
    assert np.array_equal(a.grasps[0].q, b.grasps[0].q)
    assert b.grasps[0].trace[0].scores["reach"] == 1.5
