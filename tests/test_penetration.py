"""Exact penetration (handsim.penetration) against analytic answers, the grid's error
bound it relies on, and the planners' certificate."""

from __future__ import annotations

import numpy as np
import pytest
from test_planners import FAST

import planners
from handsim.objects import load
from handsim.penetration import GRID_MARGIN, TOLERANCE, penetration, shape_depth


def _box_sd(half):
    def sd(x):
        q = np.abs(x) - half
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    return sd


@pytest.fixture(scope="module")
def block():
    return load("primitive:box:0.1,0.1,0.1:1")  # faces at ±50 mm


@pytest.mark.parametrize("depth", [0.0, 0.0004, 0.0011, 0.0035])
def test_a_cube_pressed_into_a_face_and_its_corner(block, depth):
    half = np.array([0.01, 0.01, 0.01])
    t = np.eye(4)
    t[2, 3] = 0.05 + 0.01 - depth  # the small cube's bottom face `depth` below the top
    d, _ = shape_depth(block, t, -half, half, _box_sd(half))
    assert d == pytest.approx(depth, abs=TOLERANCE + 1e-9)
    # turned 45° about x and y: a corner leads; its depth is the analytic one
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    t2 = np.eye(4)
    t2[:3, :3] = ry @ rx
    corner = np.abs(
        (ry @ rx)
        @ np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]).T
        * 0.01
    ).max(axis=1)[2]
    t2[2, 3] = 0.05 + corner - depth
    d2, point = shape_depth(block, t2, -half, half, _box_sd(half))
    assert d2 == pytest.approx(depth, abs=TOLERANCE + 1e-9)
    if depth > 0:
        assert point[2] == pytest.approx(0.05 - depth, abs=5e-5)


def test_a_palm_corner_the_sphere_cover_misses(hand, block):
    """The hand's palm box tilted so that one corner dips 2 mm into a block face: the
    exact depth is 2 mm at the palm; the sphere cover of the palm sees less."""
    from handsim.collision import clearance

    box = hand.boxes[0]
    half = 0.5 * np.asarray(box.size)
    q = hand.pose("open")
    tilt = np.radians(10.0)
    r = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    palm = np.eye(4)
    palm[:3, :3] = r
    shape = palm @ hand.link_poses(q)[hand.link_index(box.link)] @ box.link_from_shape
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    lowest = (shape[:3, :3] @ (corners * half).T).T[:, 2].min() + shape[2, 3]
    palm[2, 3] = 0.05 - lowest - 0.002  # the lowest corner 2 mm below the top face
    shape = palm @ hand.link_poses(q)[hand.link_index(box.link)] @ box.link_from_shape
    depth, _ = shape_depth(block, shape, -half, half, _box_sd(half))
    assert depth == pytest.approx(0.002, abs=TOLERANCE + 1e-9)
    got = penetration(hand, block, q, palm)
    assert got.depth >= depth - 1e-9  # the whole hand: at least the palm's depth
    c = clearance(hand, block, hand.link_poses(q, palm))
    palm_cover = -c.clearance[c.links.index(hand.link_index(box.link))]
    assert palm_cover < depth - 2e-4  # what the planners' sphere cover under-reports


@pytest.mark.parametrize(
    "spec",
    [
        "ycb:005_tomato_soup_can",
        "ycb:025_mug",
        "ycb:011_banana",
        "ycb:004_sugar_box",
        "ycb:006_mustard_bottle",
    ],
)
def test_the_grid_is_within_its_margin_up_to_20_mm(spec):
    """The grid screens penetration cells with GRID_MARGIN of slack: its error against
    the exact distance at 0-20 mm from the surface, inside and out, stays below it."""
    obj = load(spec)
    rng = np.random.default_rng(0)
    pts, nrm = obj.sample_surface(4000, seed=1)
    offsets = rng.uniform(-0.005, 0.02, len(pts))
    q = pts + nrm * offsets[:, None]
    exact = obj.signed_distance(q, exact=True)
    grid = obj.signed_distance(q)
    keep = exact > -0.005  # inside, the mug's wall is only 4 mm thick
    err = np.abs(grid - exact)[keep]
    assert err.max() < GRID_MARGIN, f"{spec}: grid error {err.max() * 1e3:.2f} mm"


@pytest.mark.parametrize("name", ["synergy", "anneal", "energy"])
def test_every_returned_grasp_is_certified_at_1_mm(name, hand):
    can = load("ycb:005_tomato_soup_can")
    for g in planners.get(name, **FAST[name]).plan(hand, can, 2, seed=0):
        assert g.penetration is not None and g.penetration <= 1e-3
        exact = penetration(hand, can, g.q, g.object_from_palm)
        assert exact.depth == pytest.approx(g.penetration, abs=1e-9)
