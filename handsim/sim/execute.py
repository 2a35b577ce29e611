"""Executing a grasp in a World: pre-grasp, approach, close, squeeze.

The stages are plain functions over a :class:`~handsim.sim.world.World`; each
step can be observed (for rendering) through an ``observer`` callable receiving a
:class:`StepEvent`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from handsim.config import GRAVITY
from handsim.grasp import Grasp
from handsim.hand import Hand
from handsim.sim.world import SimHand, SimObject, SimulationError, World
from handsim.synergy import SynergyBasis, load_basis


@dataclass(frozen=True)
class StepEvent:
    """One simulated step of a named stage (``index`` of ``n`` steps, 0-based)."""

    stage: str
    index: int
    n: int
    world: World
    hand: SimHand
    obj: SimObject


Observer = Callable[[StepEvent], None]


class Monitor:
    """Per-step bookkeeping: deepest hand-object penetration and NaN detection.

    ``exceeded`` turns True once the penetration is deeper than ``limit`` (m; the
    run's bound, ``SimConfig.max_run_penetration_mm``): the grasp has failed then.
    """

    def __init__(
        self, world: World, sim_hand: SimHand, sim_obj: SimObject, limit: float = math.inf
    ):
        self.world, self.hand, self.obj = world, sim_hand, sim_obj
        self.max_penetration = 0.0
        self.limit = float(limit)
        self.exceeded = False

    def check(self) -> None:
        deepest = self.world.deepest_contact(self.hand, self.obj)
        if deepest > self.max_penetration:
            self.max_penetration = deepest
            self.exceeded = deepest > self.limit
        if not self.obj.position_is_finite():
            raise SimulationError("object pose became NaN")


def run_stage(
    world: World,
    sim_hand: SimHand,
    sim_obj: SimObject,
    stage: str,
    seconds: float,
    update: Callable[[float], None] | None = None,
    force: Callable[[float], np.ndarray] | None = None,
    monitor: Monitor | None = None,
    observer: Observer | None = None,
) -> None:
    """Simulate ``seconds``; before each step ``update(s)`` and ``force(s)`` get the
    stage progress ``s`` in (0, 1] (targets, palm motion, external force on the object)."""
    n = world.config.steps(seconds)
    for i in range(n):
        s = (i + 1) / n
        if update is not None:
            update(s)
        if force is not None:
            f = force(s)
            world.step(1, before_step=lambda _i, f=f: sim_obj.apply_force(f))
        else:
            world.step(1)
        if monitor is not None:
            monitor.check()
        if observer is not None:
            observer(StepEvent(stage, i, n, world, sim_hand, sim_obj))


def smooth(s: float) -> float:
    """Smoothstep 3s² − 2s³: zero velocity at both ends of a motion."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def interpolate_pose(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Pose between ``a`` (s=0) and ``b`` (s=1): linear position, slerp rotation."""
    out = np.eye(4)
    out[:3, 3] = (1 - s) * a[:3, 3] + s * b[:3, 3]
    rots = Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]]))
    out[:3, :3] = Slerp([0.0, 1.0], rots)(s).as_matrix()
    return out


def grasp_basis(grasp: Grasp) -> SynergyBasis:
    """The synergy basis the grasp was planned in (``Grasp.basis``, ``Grasp.k``; the
    full basis when the grasp has no synergy command)."""
    return load_basis(grasp.basis, grasp.k)


def closing_direction(basis: SynergyBasis) -> np.ndarray:
    """(15,) the first synergy's closing direction −S[:, 0], scaled to max |d| = 1."""
    d = -np.asarray(basis.S[:, 0], dtype=float)
    return d / np.abs(d).max()


def squeeze_posture(
    hand: Hand, q: np.ndarray, squeeze_rad: float, basis: SynergyBasis
) -> np.ndarray:
    """Targets past ``q`` along the closing direction, clipped to the joint limits."""
    q_sq = np.asarray(q, float) + squeeze_rad * closing_direction(basis)
    return np.clip(q_sq, hand.lower, hand.upper)


def grip_targets(
    hand: Hand, obj, grasp: Grasp, config, basis: SynergyBasis
) -> tuple[np.ndarray, np.ndarray | None]:
    """Targets (15,) and torque caps (15,) (N·m, inf = the configured cap; None: all
    configured) of the grip (``config.grip``, see :class:`SimConfig`).

    The planned contacts press along their inward normals with ``grip_safety`` times
    the minimum grip force (the grasp's QualityReport; the object's weight when the
    report has none), shared equally, and τ = Jᵀ f is the torque each joint needs.
    ``"press"``: a joint τ loads (|τ| over 1 % of the largest) aims ``squeeze_rad``
    past the planned q in τ's direction with its configured cap, the others hold their
    posture. ``"force"``: the same targets, each loaded joint's cap set to |τ|.
    ``"squeeze"``, and a grasp without contacts: the targets move ``squeeze_rad``
    along the first synergy's closing direction (:func:`squeeze_posture`).
    """
    q = grasp.q
    contacts = grasp.contacts
    linked = [] if contacts is None else [i for i, l in enumerate(contacts.links) if l]
    if config.grip == "squeeze" or not linked:
        return squeeze_posture(hand, q, config.squeeze_rad, basis), None
    weight = float(obj.mass) * GRAVITY
    needed = grasp.metrics.min_grip_force_n if grasp.metrics is not None else math.nan
    total = config.grip_safety * (needed if np.isfinite(needed) and needed > 0 else weight)
    points = contacts.points[linked]
    forces = contacts.normals[linked] * (total / len(linked))  # inward: onto the object
    jac = hand.jacobian(q, [contacts.links[i] for i in linked], points, grasp.object_from_palm)
    tau = np.einsum("nij,ni->j", np.asarray(jac)[:, :3, :], forces)
    if config.grip == "press":
        loaded = np.abs(tau) > 0.01 * np.abs(tau).max()
    else:
        loaded = np.abs(tau) > 1e-4
    target = np.clip(q + config.squeeze_rad * np.sign(tau) * loaded, hand.lower, hand.upper)
    if config.grip == "press":
        return target, None
    return target, np.where(loaded, np.abs(tau), np.inf)


def pregrasp_pose(grasp: Grasp, world_from_object: np.ndarray, backoff: float) -> np.ndarray:
    """world_from_pregrasp: the grasp's own, or the planned pose backed off along +z_palm."""
    if grasp.object_from_pregrasp is not None:
        return world_from_object @ grasp.object_from_pregrasp
    back = np.eye(4)
    back[2, 3] = backoff
    return world_from_object @ grasp.object_from_palm @ back


def execute_grasp(
    world: World,
    sim_hand: SimHand,
    sim_obj: SimObject,
    world_from_pregrasp: np.ndarray,
    world_from_palm: np.ndarray,
    q_pre: np.ndarray,
    q_plan: np.ndarray,
    q_squeeze: np.ndarray,
    monitor: Monitor | None = None,
    observer: Observer | None = None,
    grip_caps: np.ndarray | None = None,
) -> None:
    """Pre-grasp → approach → close to ``q_plan`` → squeeze to ``q_squeeze`` (with the
    joints' torque caps set to ``grip_caps`` when given: the grip force) → settle."""
    cfg = world.config
    sim_hand.teleport(world_from_pregrasp, q_pre)
    kw = {"monitor": monitor, "observer": observer}
    run_stage(world, sim_hand, sim_obj, "pregrasp", 2 * cfg.dt, **kw)

    def approach(s):
        sim_hand.move(interpolate_pose(world_from_pregrasp, world_from_palm, smooth(s)))

    run_stage(world, sim_hand, sim_obj, "approach", cfg.approach_time, approach, **kw)

    def close(s):
        sim_hand.set_target(q_pre + smooth(s) * (q_plan - q_pre))

    run_stage(world, sim_hand, sim_obj, "close", cfg.close_time, close, **kw)

    if grip_caps is not None:
        sim_hand.set_torque_caps(grip_caps)

    def squeeze(s):
        sim_hand.set_target(q_plan + smooth(s) * (q_squeeze - q_plan))

    run_stage(world, sim_hand, sim_obj, "squeeze", cfg.squeeze_time, squeeze, **kw)
    run_stage(world, sim_hand, sim_obj, "settle", cfg.settle_time, **kw)
