"""Power wraps (handsim.sim.wrap): the opening measure, the placement, and the slow
physics checks of the reference wraps with both hand models.

The slow tests build each reference wrap once per session (about 20 s a wrap) and
state what the measurements say: hand15a's longer thumb closes every cylinder wrap
further than hand15's, and which hand15a wraps hold under ``disturb``. A wrap that
does not hold is an expected failure whose reason carries the measured motion; it
flips to a failure the day it holds (strict), so that this file is updated.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from handsim.hand import load_hand
from handsim.objects import load
from handsim.sim import wrap
from handsim.sim.validate import validate

CASES = {label: (spec, axis, normal) for label, spec, axis, normal in wrap.REFERENCE_WRAPS}
CYLINDERS = [label for label in CASES if label.startswith("cylinder")]

#: hand15a wraps that do not hold under `disturb` with the strict protocol (the default),
#: measured: worst displacement (mm) / rotation (deg) over the pushes run (limits 50 mm,
#: 15 deg); bench_wraps.py's table has the lenient verdicts beside them. At the earlier
#: 100 solver iterations the 75 mm cylinder (13.0 mm, 15.1 deg) and the mustard bottle
#: (11.8 mm, 15.7 deg) slipped too; at the default 400 they hold.
DOES_NOT_HOLD = {
    "cylinder 80 mm": "slips: 14.2 mm, 15.7 deg",
    "sugar box": "slips: 16.2 mm, 15.1 deg",
}
#: Cylinders where hand15a's wrap is not the closer one (measured openings hand15 / hand15a).
NOT_CLOSER = {
    "cylinder 55 mm": "hand15 101 deg, hand15a 148 deg (the thumb search settles at -10 mm)"
}


def test_opening_is_the_largest_uncovered_angle():
    deg = np.radians
    assert wrap.opening_deg(deg([0.0, 90.0, 180.0, 270.0])) == pytest.approx(90.0)
    assert wrap.opening_deg(deg([10.0, -10.0, 170.0])) == pytest.approx(180.0)
    assert wrap.opening_deg(deg([0.0, 120.0, 240.0, 360.0])) == pytest.approx(120.0)
    assert wrap.opening_deg(deg([5.0])) == 360.0


def test_the_palm_lies_on_the_object_with_the_axis_in_the_palm_plane():
    hand = load_hand("hand15a")
    obj = load(wrap.cylinder_spec(66))
    t = wrap.wrap_pose(hand, obj, (0, 0, 1), (-1, 0, 0), phi_deg=-45.0, offset=0.01, gap=5e-4)
    assert np.allclose(t[:3, :3].T @ t[:3, :3], np.eye(3), atol=1e-12)
    assert np.allclose(t[:3, 2], [-1.0, 0.0, 0.0])  # palm normal (-z) toward the object
    axis_in_palm = t[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert np.allclose(axis_in_palm, [np.cos(np.radians(-45)), np.sin(np.radians(-45)), 0])
    pos, _ = hand.keypoints(hand.pose("open"), t)
    centre = pos[hand.keypoint_names.index("palm_centre")]
    # The palm face is tangent to the cylinder (gap 0.5 mm) 10 mm from the palm centre.
    across = t[:3, :3] @ np.array([np.sin(np.radians(45)), np.cos(np.radians(45)), 0.0])
    touch = centre + 0.01 * across
    assert np.hypot(touch[0], touch[1]) == pytest.approx(0.033 + 5e-4, abs=1e-9)


@functools.cache
def built(hand_name: str, label: str) -> wrap.WrapResult:
    spec, axis, normal = CASES[label]
    return wrap.power_wrap(load_hand(hand_name), load(spec), axis, normal)


@pytest.mark.slow
@pytest.mark.parametrize("label", list(CASES))
def test_hand15a_wrap_has_palm_contact_and_an_opposing_thumb(label):
    """At the planned pose (PyBullet closest points within 1 mm): the palm touches; the
    thumb wraps from one side of the palm contact and the fingers from the other, their
    farthest contacts at least 150 deg apart around the axis (facing each other across
    the object)."""
    w = built("hand15a", label)
    angles = w.contact_angles_deg
    assert w.palm_contact and w.thumb_contact, angles
    thumb = [a for link, v in angles.items() if link.startswith("thumb") for a in v]
    fingers = [a for link, v in angles.items() if link.split("_")[0] in wrap.FINGERS for a in v]
    assert min(thumb) > 0.0 > min(fingers), angles
    assert max(thumb) - min(fingers) >= 150.0, angles
    assert w.grasp.hand == "hand15a" and w.grasp.q_pregrasp is not None


@pytest.mark.slow
@pytest.mark.parametrize(
    "label",
    [
        pytest.param(label, marks=pytest.mark.xfail(strict=True, reason=NOT_CLOSER[label]))
        if label in NOT_CLOSER
        else label
        for label in CYLINDERS
    ],
)
def test_hand15a_closes_cylinder_wraps_further_than_hand15(label):
    """Same rules, same search: the longer thumb leaves a smaller opening (measured
    66/75/80 mm: hand15 85/73/97 deg, hand15a 72/71/71 deg; not at 55 mm)."""
    a, b = built("hand15", label), built("hand15a", label)
    assert b.opening_deg < a.opening_deg, (a.opening_deg, b.opening_deg)
    if label == "cylinder 80 mm":
        assert a.opening_deg - b.opening_deg >= 15.0, (a.opening_deg, b.opening_deg)


@pytest.mark.slow
@pytest.mark.parametrize(
    "label",
    [
        pytest.param(label, marks=pytest.mark.xfail(strict=True, reason=DOES_NOT_HOLD[label]))
        if label in DOES_NOT_HOLD
        else label
        for label in CASES
    ],
)
def test_hand15a_wrap_holds_under_disturb(label):
    spec, _, _ = CASES[label]
    w = built("hand15a", label)
    r = validate(load_hand("hand15a"), load(spec), w.grasp, protocol="disturb")
    disp = max(r.displacement_mm.values(), default=float("nan"))
    rot = max(r.rotation_deg.values(), default=float("nan"))
    assert r.success, f"{label}: {r.reason} (worst {disp:.1f} mm, {rot:.1f} deg)"
    assert "palm" in r.contact_links and any(c.startswith("thumb") for c in r.contact_links)
