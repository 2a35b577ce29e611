"""The fast disturb verdict (issue 17): early exits, and the same verdicts as the
reference settings (every push simulated in full) on planned catalogue grasps.

``tests/data/speed_grasps.json`` holds synergy-planner grasps of catalogue objects
taken from ``benchmarks/results/speed/catalogue_grasps.json`` (written by
``benchmarks/catalogue_grasps.py``, seed 0): indices 1, 3, 18 (held under the
reference verdict), 4 (fails at the first check), 14 and 22 (fail late, in two and
three directions, 22 at 15.4° against the 15° threshold), picked from the reference
verdicts before the fast ones were computed. The physics runs are marked slow.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from handsim.errors import HandsimError
from handsim.grasp import read_grasps
from handsim.objects import load
from handsim.sim.config import SimConfig
from handsim.sim.validate import DIRECTIONS, _settled, validate

GRASPS = Path(__file__).parent / "data" / "speed_grasps.json"


def _pose(x_mm: float, deg: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = x_mm / 1000.0
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def test_a_push_has_settled_only_when_its_drift_is_small_and_stays_short_of_failing():
    cfg = SimConfig(settled_window=0.25)  # off by default (docs/simulation.md)
    n, window = cfg.steps(cfg.disturb_time), cfg.steps(cfg.settled_window)
    i = 2 * window
    # no measurement a window back yet: not settled
    assert not _settled(cfg, [(window + 1, _pose(10.0))], i, _pose(10.0), 10.0, 0.0, n, window)
    # 0.05 mm over the last window, 10 mm from the start: settled
    hist = [(j, _pose(10.0 - 0.05 * (i - j) / window)) for j in range(7, i, 8)]
    assert _settled(cfg, hist, i, _pose(10.0), 10.0, 0.0, n, window)
    # 0.2 mm over the window is more than settled_mm (0.1): not settled
    hist = [(j, _pose(10.0 - 0.2 * (i - j) / window)) for j in range(7, i, 8)]
    assert not _settled(cfg, hist, i, _pose(10.0), 10.0, 0.0, n, window)
    # a small drift that, continued to the end of the push, would reach 50 mm: not settled
    hist = [(j, _pose(49.9 - 0.05 * (i - j) / window)) for j in range(7, i, 8)]
    assert not _settled(cfg, hist, i, _pose(49.9), 49.9, 0.0, n, window)
    # the same for the rotation (15 degrees)
    hist = [(j, _pose(0.0, 14.9 - 0.05 * (i - j) / window)) for j in range(7, i, 8)]
    assert not _settled(cfg, hist, i, _pose(0.0, 14.9), 0.0, 14.9, n, window)


def test_early_exit_settings_are_checked_and_the_reference_preset_runs_everything():
    ref = SimConfig.preset("reference")
    assert ref.early_exit is False
    assert ref.replace(early_exit=True) == SimConfig()  # otherwise the strict default
    assert SimConfig().early_exit is True
    for name in ("settled_window", "settled_mm", "settled_deg"):
        with pytest.raises(HandsimError, match=f"{name} must be >= 0"):
            SimConfig(**{name: -1.0})


@functools.cache
def _object(spec):
    return load(spec)


@pytest.fixture(scope="module")
def verdicts(hand):
    """(reference, fast) SimResults of every grasp in the test set."""
    ref, fast = SimConfig.preset("reference"), SimConfig()
    out = []
    for g in read_grasps(GRASPS):
        obj = _object(g.object_spec)
        out.append((validate(hand, obj, g, config=ref), validate(hand, obj, g, config=fast)))
    return out


@pytest.mark.slow
def test_the_fast_verdict_is_the_reference_verdict_on_planned_grasps(verdicts):
    held = [a.success for a, _ in verdicts]
    assert any(held) and not all(held)  # the set has grasps of both verdicts
    for a, b in verdicts:
        assert (a.status, a.success) == (b.status, b.success), (a.reason, b.reason)
        assert b.sim_time_s <= a.sim_time_s + 1e-9
        if a.success:  # a held grasp reports all six pushes, within the thresholds
            assert set(b.displacement_mm) == set(DIRECTIONS)
            assert max(b.displacement_mm.values()) < 50 and max(b.rotation_deg.values()) < 15


@pytest.mark.slow
def test_the_fast_verdict_simulates_less(verdicts):
    ref = sum(a.sim_time_s for a, _ in verdicts)
    fast = sum(b.sim_time_s for _, b in verdicts)
    assert fast < ref, (fast, ref)
    # a failing grasp stops at the push that fails (or before any, on penetration)
    for a, b in verdicts:
        if a.status == "ok" and not a.success:
            assert len(b.displacement_mm) <= len(a.displacement_mm)
