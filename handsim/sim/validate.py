"""Validating a grasp in physics: the ``disturb`` and ``lift`` protocols, and SimResult.

``disturb`` (default, after DexGraspBench): the object floats free with gravity off
while the hand closes on it and grips (pressing where the plan put the fingers, see
``SimConfig.grip``); then an external acceleration of one g is applied along +x, −x,
+y, −y, +z, −z in turn, each for ``disturb_time`` (2 s) from the same gripped state.
Success: in every direction the object stays within 5 cm and 15° of its *planned*
pose relative to the palm (what closing and gripping do to it counts), and the hand
never penetrates it deeper than ``max_run_penetration_mm`` (5 mm) during the run. A
grasp whose planned pose penetrates the object more than 1 cm fails without
simulation. ``SimConfig.preset("lenient")`` gives the earlier verdict for comparison
(motion from the closed state, 1 s pushes, a squeeze by position, no penetration
bound); ``SimConfig.preset("dexgraspbench")`` adds DexGraspBench's torsional friction.

``lift``: the object rests on a table (gravity on), the hand approaches, closes,
grips, lifts 15 cm in 1 s, holds 1 s and shakes ±2 cm along x and y; success: the
object's drift in the palm frame stays below 2 cm (from the planned pose, strict).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pybullet as p

from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.hand import Hand
from handsim.sim.config import SimConfig
from handsim.sim.execute import (
    Monitor,
    Observer,
    StepEvent,
    execute_grasp,
    grasp_basis,
    grip_targets,
    interpolate_pose,
    pregrasp_pose,
    run_stage,
    smooth,
)
from handsim.sim.result import SimResult
from handsim.sim.world import SimHand, SimObject, SimulationError, World, _inv

log = logging.getLogger(__name__)

PROTOCOLS = ("disturb", "lift")

#: The six disturbance directions of ``disturb`` (world frame = object frame), in order.
DIRECTIONS = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}


def relative_motion(palm_from_obj0: np.ndarray, palm_from_obj1: np.ndarray) -> tuple[float, float]:
    """(displacement mm, rotation deg) of the object between two palm-frame poses."""
    disp = float(np.linalg.norm(palm_from_obj1[:3, 3] - palm_from_obj0[:3, 3])) * 1000.0
    r = palm_from_obj0[:3, :3].T @ palm_from_obj1[:3, :3]
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    return disp, float(np.degrees(np.arccos(cos)))


def _palm_from_object(sim_hand: SimHand, sim_obj: SimObject) -> np.ndarray:
    return _inv(sim_hand.palm_pose()) @ sim_obj.pose()


def _perturb(world_from_palm: np.ndarray, cfg: SimConfig, seed: int) -> np.ndarray:
    if cfg.pose_noise_m == 0 and cfg.pose_noise_rad == 0:
        return world_from_palm
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    noise = np.eye(4)
    noise[:3, 3] = rng.normal(0.0, cfg.pose_noise_m, 3)
    noise[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, cfg.pose_noise_rad, 3)).as_matrix()
    return world_from_palm @ noise


def validate(
    hand: Hand,
    obj,
    grasp: Grasp,
    protocol: str = "disturb",
    seed: int = 0,
    config: SimConfig | None = None,
    observer: Observer | None = None,
    on_connect=None,
) -> SimResult:
    """Simulate ``grasp`` of ``obj`` and judge it (see the module docstring).

    Parameters
    ----------
    grasp : a :class:`handsim.grasp.Grasp` (pose in the object frame, COM at origin).
        Its μ is the hand–object friction (unless ``config.mu`` overrides it) and its
        synergy basis gives the squeeze direction.
    protocol : "disturb" or "lift".
    seed : drives the optional pose noise of ``config`` (none by default).
    observer : called after every step with a StepEvent (rendering).
    on_connect : passed to :class:`World` (called with the client id before any body).

    Long because one World's set-up and the protocol's phases run in order inside it.
    """
    if protocol not in PROTOCOLS:
        raise HandsimError(f"protocol must be one of {list(PROTOCOLS)}, got {protocol!r}")
    if not isinstance(grasp, Grasp):
        raise HandsimError(f"grasp must be a handsim.grasp.Grasp, got {type(grasp).__name__}")
    if grasp.hand != hand.name:
        raise HandsimError(
            f"the grasp was planned for hand {grasp.hand!r}; simulating it with {hand.name!r} "
            "would execute another hand's posture"
        )
    cfg = config or SimConfig()
    t0 = time.perf_counter()
    q_plan = grasp.q
    planned = grasp.object_from_palm
    basis = grasp_basis(grasp)
    base = {"protocol": protocol, "seed": int(seed)}
    try:
        with World(cfg, gravity=(protocol == "lift"), on_connect=on_connect) as world:
            if protocol == "lift":
                table = 0.0
                world.add_table(table)
                world_from_object = np.eye(4)
                world_from_object[2, 3] = table - obj.bounds[0, 2] + 1e-4
            else:
                world_from_object = np.eye(4)
            world_from_palm = _perturb(world_from_object @ planned, cfg, seed)
            sim_obj = world.add_object(obj, world_from_object, mu=grasp.mu)
            sim_hand = world.add_hand(hand, world_from_palm, q_plan)
            planned_pen = world.penetration(sim_hand, sim_obj) * 1000.0
            if planned_pen > cfg.max_planned_penetration_mm:
                return SimResult(
                    success=False,
                    status="rejected",
                    reason=f"planned pose penetrates the object by {planned_pen:.1f} mm "
                    f"(> {cfg.max_planned_penetration_mm:g} mm)",
                    planned_penetration_mm=planned_pen,
                    wall_time_s=time.perf_counter() - t0,
                    **base,
                )
            sim_obj.reset_pose(world_from_object)
            q_pre = hand.pose("open") if grasp.q_pregrasp is None else grasp.q_pregrasp
            world_from_pre = pregrasp_pose(grasp, world_from_object, cfg.pregrasp_backoff)
            if cfg.pose_noise_m or cfg.pose_noise_rad:  # the approach moves with the noise
                world_from_pre = (
                    world_from_pre @ _inv(world_from_object @ planned) @ (world_from_palm)
                )
            monitor = Monitor(world, sim_hand, sim_obj, cfg.max_run_penetration_mm / 1000.0)
            q_sq, caps = grip_targets(hand, obj, grasp, cfg, basis)
            execute_grasp(
                world,
                sim_hand,
                sim_obj,
                world_from_pre,
                world_from_palm,
                q_pre,
                q_plan,
                q_sq,
                monitor,
                observer,
                grip_caps=caps,
            )
            contacts = world.contacts(sim_hand, sim_obj)
            closing_coupling = sim_hand.coupling_error_max
            hold = {
                "n_contacts": len(contacts),
                "contact_links": tuple(sorted({c.link for c in contacts})),
            }
            run = _disturb if protocol == "disturb" else _lift
            # strict: from the planned object pose relative to the planned palm
            planned_rel = _inv(world_from_palm) @ world_from_object
            reference = planned_rel if cfg.reference == "planned" else None
            if cfg.early_exit and monitor.exceeded:  # failed while closing: no pushes
                ok, reason, disp, rot = True, "", {}, {}
            else:
                ok, reason, disp, rot = run(world, sim_hand, sim_obj, monitor, observer, reference)
            deepest = monitor.max_penetration * 1000.0
            if ok and deepest > cfg.max_run_penetration_mm:
                ok = False
                reason = (
                    f"the hand penetrated the object {deepest:.1f} mm during the run "
                    f"(> {cfg.max_run_penetration_mm:g} mm)"
                )
            return SimResult(
                success=ok,
                status="ok",
                reason=reason,
                displacement_mm=disp,
                rotation_deg=rot,
                planned_penetration_mm=planned_pen,
                max_penetration_mm=monitor.max_penetration * 1000.0,
                coupling_error_rad=closing_coupling,
                coupling_error_hold_rad=sim_hand.coupling_error_max,
                sim_time_s=world.time,
                wall_time_s=time.perf_counter() - t0,
                **hold,
                **base,
            )
    except (p.error, SimulationError) as exc:
        log.warning("simulation failed: %s", exc)
        return SimResult(
            success=False,
            status="error",
            reason=f"simulation error: {exc}",
            wall_time_s=time.perf_counter() - t0,
            **base,
        )


def _disturb(world, sim_hand, sim_obj, monitor, observer, reference=None):
    """The six pushes from the closed state; motion from ``reference`` (the planned
    palm-from-object pose) or, when None, from the closed state itself.

    With ``config.early_exit`` the run stops at the first direction that fails (the
    verdict is known; later directions are not simulated, so not reported) and a push
    ends as soon as its object has settled (:func:`_push`).
    """
    cfg = world.config
    force_n = sim_obj.mass * cfg.disturb_accel
    disp, rot = {}, {}
    closed_time = world.time
    sim_time = 0.0
    bad = []
    for name, direction in DIRECTIONS.items():
        with world.saved_state():
            start = _palm_from_object(sim_hand, sim_obj) if reference is None else reference
            f = force_n * np.asarray(direction)
            d, r = _push(world, sim_hand, sim_obj, monitor, observer, name, f, start)
            sim_time += world.time - closed_time
        disp[name], rot[name] = round(d, 3), round(r, 3)
        if d >= cfg.max_displacement_mm or r >= cfg.max_rotation_deg:
            bad.append(name)
        if cfg.early_exit and (bad or monitor.exceeded):
            break
    world.time = closed_time + sim_time
    if bad:
        worst = max(bad, key=lambda k: disp[k] / cfg.max_displacement_mm)
        return (
            False,
            (
                f"object slipped under {', '.join(bad)} (worst {worst}: {disp[worst]:.1f} mm, "
                f"{rot[worst]:.1f} deg)"
            ),
            disp,
            rot,
        )
    return True, "", disp, rot


#: Steps between two measurements of the object's motion during a push.
CHECK_EVERY = 8


def _push(world, sim_hand, sim_obj, monitor, observer, name, f, start):
    """One push of force ``f`` (N, world frame); (displacement mm, rotation deg) from
    ``start`` where it ended.

    It ends when its time is up, when the motion reaches a failure threshold, or (with
    ``config.early_exit`` and ``settled_window > 0``) when the object has *settled*:
    over the last ``settled_window`` seconds it moved less than ``settled_mm`` and
    ``settled_deg`` in the palm frame, and that drift, continued over the rest of the
    push, would still leave it short of both thresholds. With ``early_exit`` it also
    ends once the run's penetration bound is exceeded (the grasp has failed).
    """
    cfg = world.config
    n = cfg.steps(cfg.disturb_time)
    window = cfg.steps(cfg.settled_window) if cfg.early_exit else 0
    history: list[tuple[int, np.ndarray]] = []
    d = r = 0.0

    def push(_i):
        sim_obj.apply_force(f)

    for i in range(n):
        world.step(1, before_step=push)
        monitor.check()
        if observer is not None:
            observer(StepEvent(f"disturb {name}", i, n, world, sim_hand, sim_obj))
        if cfg.early_exit and monitor.exceeded:
            break
        if i % CHECK_EVERY != CHECK_EVERY - 1 and i != n - 1:
            continue
        now = _palm_from_object(sim_hand, sim_obj)
        d, r = relative_motion(start, now)
        if d >= cfg.max_displacement_mm or r >= cfg.max_rotation_deg:
            break  # this direction has failed: the rest would not change that
        if window and _settled(cfg, history, i, now, d, r, n, window):
            break
        history.append((i, now))
    return d, r


def _settled(cfg, history, i, now, d, r, n, window) -> bool:
    """Whether the object has settled (see :func:`_push`); ``history`` holds the
    earlier measurements (step, palm-from-object pose)."""
    then = [(j, pose) for j, pose in history if j <= i - window]
    if not then:
        return False
    j, pose = then[-1]
    drift_d, drift_r = relative_motion(pose, now)
    if drift_d >= cfg.settled_mm or drift_r >= cfg.settled_deg:
        return False
    rest = (n - 1 - i) / (i - j)  # the rest of the push, in windows
    return (
        d + drift_d * rest < cfg.max_displacement_mm and r + drift_r * rest < cfg.max_rotation_deg
    )


def _lift(world, sim_hand, sim_obj, monitor, observer, reference=None):
    cfg = world.config
    start_palm = sim_hand.palm_pose()
    start = _palm_from_object(sim_hand, sim_obj) if reference is None else reference
    top = start_palm.copy()
    top[2, 3] += cfg.lift_height
    disp, rot = {}, {}
    kw = {"monitor": monitor, "observer": observer}

    def lift(s):
        sim_hand.move(interpolate_pose(start_palm, top, smooth(s)))

    run_stage(world, sim_hand, sim_obj, "lift", cfg.lift_time, lift, **kw)
    disp["lift"], rot["lift"] = relative_motion(start, _palm_from_object(sim_hand, sim_obj))
    run_stage(world, sim_hand, sim_obj, "hold", cfg.hold_time, **kw)
    disp["hold"], rot["hold"] = relative_motion(start, _palm_from_object(sim_hand, sim_obj))
    for axis in (0, 1):

        def shake(s, axis=axis):
            t = top.copy()
            t[axis, 3] += cfg.shake_amplitude * np.sin(2 * np.pi * cfg.shake_cycles * s)
            sim_hand.move(t)

        run_stage(
            world, sim_hand, sim_obj, "shake", cfg.shake_period * cfg.shake_cycles, shake, **kw
        )
    disp["shake"], rot["shake"] = relative_motion(start, _palm_from_object(sim_hand, sim_obj))
    disp = {k: round(v, 3) for k, v in disp.items()}
    rot = {k: round(v, 3) for k, v in rot.items()}
    drift = max(disp.values())
    if drift >= cfg.max_lift_drift_mm:
        return (
            False,
            f"object drifted {drift:.1f} mm in the palm (>= {cfg.max_lift_drift_mm:g})",
            disp,
            rot,
        )
    return True, "", disp, rot
