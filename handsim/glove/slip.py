"""The slip-grasp policy (seed 002, Sec. II-A and V-E) on the SEA-driven hand.

A trial lifts a catalogue object from a table with the hand placed by a planned grasp:

1. **approach** (0.25 s): the palm moves from the pre-grasp pose to the planned pose
   (the planner's pose with seeded placement noise, the trial-to-trial variation that
   the seed's subjects produced by positioning their wrist);
2. **close** (0.35 s): the fingers close to the planned posture under the hand's
   default position control (the glove's preshape);
3. **grip** (0.3 s): the SEA drives take over (:class:`~handsim.sim.actuators.GloveDrive`).
   Every finger gets a fingertip force target (3 N, the seed's initial grasp force:
   "the SEAs will first apply a predefined force to ensure the exoskeleton made
   contact with the object"); a finger that does not touch yet closes until it does.
   The thenar RSEA holds its angle;
4. **lift** (1 s, 15 cm), **hold** (1 s), **shake** (±2 cm along x, then y, 0.5 s each).

Force control of one finger runs at ``rate`` (10 Hz) on the SEA's own force
measurement: the desired fingertip force F along the pad normal n is mapped to a
spring force through the drive's kinematics, ``F_s = F · (∂tip/∂θ · n) / (ds/dθ)`` (the
force assumed perpendicular to the last link, as in the seed), and the motor is sent
to ``s(θ) + b/2 + F_s/k`` (eq. 12 inverted, with the measured joint angle).

Slip detection (``detector``), evaluated at every control period after the grip:

* ``"velocity"`` (default): the object's centre moves faster than ``slip_speed``
  (10 mm/s) relative to the palm over the period — what the seed's fingertip FSRs
  sense as slip;
* ``"force_drop"``: the seed's rule, the SEA force of a gripping finger drops more than
  ``drop_fraction`` (5 %) below its target;
* ``"friction"``: a hand-object contact's tangential/normal force ratio reaches
  ``friction_fraction`` (0.9) of μ (a simulated tactile sensor).

On a detection the policy adds ``increment`` (1 N) to every gripping finger's target,
up to ``max_force`` (10 N, the LSEA's measuring range), at most once per period.
The baselines are the same trial with a fixed force (``adaptive=False``): 3 N and the
maximum force from the start.

Success: at the end of the shake the object has moved less than 20 mm relative to the
palm since the grip, and it is off the table.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation, Slerp

from handsim.config import DEFAULT_MU
from handsim.errors import HandsimError
from handsim.glove.bench import tip_index
from handsim.glove.placements import GloveObject, PlacedGrasp
from handsim.sim.actuators import (
    FINGER_DRIVES,
    GloveDrive,
    default_drives,
    output_position,
    output_ratio,
)
from handsim.sim.config import SimConfig
from handsim.sim.world import SimulationError, World

#: The ten trial objects: (catalogue spec, the seed's object it stands for, the seed's
#: grasp type). Seed 002, Table II; the catalogue has no tape roll (the flat tuna can
#: has its shape) and the planner finds no grasp of the bowl (the mug replaces it).
DETECTORS = ("velocity", "force_drop", "friction")


# --- the policy -----------------------------------------------------------------------


class SlipPolicy:
    """Start at ``initial_force`` per fingertip; add ``increment`` per slip detection.

    Parameters
    ----------
    initial_force, increment, max_force : N per fingertip.
    adaptive : False gives the fixed-force baselines (no increments).
    detector : "velocity", "force_drop" or "friction" (module docstring).
    slip_speed : m/s, for "velocity"; drop_fraction, friction_fraction : for the others.
    rate : control and detection rate (Hz).
    hold_gain : gain of the angle hold of non-gripping drives (motor position per
        output-shaft error, dimensionless).
    """

    def __init__(
        self,
        initial_force: float = 3.0,
        increment: float = 1.0,
        max_force: float = 10.0,
        adaptive: bool = True,
        detector: str = "velocity",
        slip_speed: float = 0.01,
        drop_fraction: float = 0.05,
        friction_fraction: float = 0.9,
        rate: float = 10.0,
        hold_gain: float = 3.0,
        fingers: tuple[str, ...] = ("index", "middle", "ring", "little"),
        squeeze: float = 0.3,
        linkage: bool = False,
    ):
        self.initial_force = initial_force
        self.increment = increment
        self.max_force = max_force
        self.adaptive = adaptive
        self.detector = detector
        self.slip_speed = slip_speed
        self.drop_fraction = drop_fraction
        self.friction_fraction = friction_fraction
        self.rate = rate
        self.hold_gain = hold_gain
        self.fingers = fingers
        self.squeeze = squeeze
        self.linkage = linkage

    def get_params(self) -> dict:
        sig = inspect.signature(type(self).__init__)
        return {k: getattr(self, k) for k in sig.parameters if k != "self"}

    def check(self) -> None:
        if self.detector not in DETECTORS:
            raise HandsimError(f"detector must be one of {list(DETECTORS)}, got {self.detector!r}")
        if not 0 < self.initial_force <= self.max_force:
            raise HandsimError(
                f"initial_force must be in (0, max_force={self.max_force}] N, got "
                f"{self.initial_force!r}"
            )
        for name in ("increment", "slip_speed", "rate"):
            if not getattr(self, name) > 0:
                raise HandsimError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class TrialResult:
    """One slip-grasp trial."""

    object_spec: str
    grasp_index: int
    seed: int
    policy: str
    success: bool
    status: str = "ok"
    reason: str = ""
    drift_mm: float = 0.0
    lift_mm: float = 0.0
    final_force_n: float = 0.0  # fingertip force target at the end (N per finger)
    contact_force_n: float = 0.0  # sum of hand-object normal forces at the end (N)
    n_detections: int = 0
    n_increments: int = 0
    gripping_fingers: tuple[str, ...] = ()
    sim_steps: int = 0
    wall_time_s: float = 0.0

    def to_row(self) -> dict:
        d = asdict(self)
        d["gripping_fingers"] = " ".join(self.gripping_fingers)
        return d


# --- helpers --------------------------------------------------------------------------


def _inv(t: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class _PalmPath:
    """Palm targets for a stage, quaternions computed once per stage (one scipy call):
    the same ``changeConstraint`` call SimHand.move makes, without converting a
    rotation matrix every step."""

    def __init__(self, world: World, sim_hand, a: np.ndarray, b: np.ndarray, n: int):
        s = np.array([_smooth((i + 1) / n) for i in range(n)])
        self.pos = (1 - s)[:, None] * a[:3, 3] + s[:, None] * b[:3, 3]
        rots = Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]]))
        self.quat = Slerp([0.0, 1.0], rots)(s).as_quat()
        self.world, self.constraint = world, sim_hand.constraint

    def go(self, i: int) -> None:
        p.changeConstraint(
            self.constraint,
            jointChildPivot=self.pos[i].tolist(),
            jointChildFrameOrientation=self.quat[i].tolist(),
            maxForce=self.world.config.constraint_max_force,
            physicsClientId=self.world.client,
        )


def _mesh_bounds(obj) -> np.ndarray:
    mesh = getattr(obj, "mesh", None)
    if mesh is not None:
        return np.asarray(mesh.bounds, float)
    r = float(obj.radius)
    return np.array([[-r, -r, -r], [r, r, r]])


def _finger_links(hand) -> dict[str, set[str]]:
    """Drive name -> links it moves (for contact detection)."""
    out: dict[str, set[str]] = {}
    for name in FINGER_DRIVES:
        prefix = "thumb" if name == "thumb" else name
        out[name] = {link for link in hand.link_names if link.startswith(prefix + "_")}
    return out


@dataclass
class _Trace:
    """What an observer sees after every simulated step."""

    stage: str
    step: int
    world: World
    sim_hand: object
    sim_obj: object
    targets: dict = field(default_factory=dict)
    detections: int = 0


Observer = Callable[[_Trace], None]


class _Grip:
    """Per-finger force/hold control of the glove during a trial."""

    def __init__(self, hand, drive: GloveDrive, policy: SlipPolicy, gripping: list[str]):
        self.hand, self.drive, self.policy = hand, drive, policy
        self.gripping = gripping
        self.target = {n: float(policy.initial_force) for n in gripping}
        self.ref = {n: drive.state(n).theta for n in drive.names}
        self.names = list(hand.joint_names)

    def levers(self, q: np.ndarray) -> dict[str, float]:
        """∂(tip · n)/∂θ (m/rad) of every gripping finger's pad along its normal, signed
        so that > 0 means closing presses the pad into the object (one FK and one
        Jacobian call for all fingers)."""
        if not self.gripping:
            return {}
        specs = [self.drive.spec(n) for n in self.gripping]
        ks = [tip_index(self.hand, sp) for sp in specs]
        pos, normals = self.hand.keypoints(q)
        links = [self.hand.keypoint_links[k] for k in ks]
        jac = self.hand.jacobian(q, links, pos[ks])[:, :3]
        out = {}
        for i, (name, sp, k) in enumerate(zip(self.gripping, specs, ks, strict=True)):
            j = self.names.index(sp.joint)
            out[name] = sp.closing_sign * float(jac[i, :, j] @ normals[k])
        return out

    def spring_target(self, name: str, lever: float, theta: float) -> float:
        spec = self.drive.spec(name)
        lever = max(lever, 0.01)  # a lever under 1 cm: the tip is not pressing
        return self.target[name] * lever / abs(float(output_ratio(spec, theta)))

    def update(self, q: np.ndarray) -> None:
        """One control period: a motor command for every drive."""
        levers = self.levers(q)
        for name in self.drive.names:
            spec = self.drive.spec(name)
            theta = self.drive.read(name).theta
            s = float(output_position(spec, theta))
            if name in self.target:
                f_s = self.spring_target(name, levers[name], theta)
                u = s + 0.5 * spec.backlash + f_s / spec.stiffness
            else:
                s_ref = float(output_position(spec, self.ref[name]))
                u = s_ref + self.policy.hold_gain * (s_ref - s)
            self.drive.command(name, u)

    def estimated_spring_force(self, name: str) -> float:
        spec = self.drive.spec(name)
        r = self.drive.read(name)
        gap = r.motor - float(output_position(spec, r.theta)) - 0.5 * spec.backlash
        return spec.stiffness * max(gap, 0.0)

    def add(self, amount: float) -> int:
        changed = 0
        for name in self.target:
            new = min(self.target[name] + amount, self.policy.max_force)
            changed += new > self.target[name]
            self.target[name] = new
        return int(changed > 0)


def run_trial(
    hand,
    obj,
    grasp: PlacedGrasp,
    policy: SlipPolicy,
    seed: int = 0,
    pose_noise_m: float = 0.003,
    pose_noise_rad: float = math.radians(2.0),
    config: SimConfig | None = None,
    drives=None,
    active=None,
    observer: Observer | None = None,
    label: str = "",
) -> TrialResult:
    """One slip-grasp trial (module docstring); deterministic for a given seed.

    Long because the stages run in order in one place, sharing their state.
    """
    policy.check()
    cfg = config or SimConfig()
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    noise = np.eye(4)
    noise[:3, 3] = rng.normal(0.0, pose_noise_m, 3)
    noise[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, pose_noise_rad, 3)).as_matrix()
    base = {
        "object_spec": grasp.object_spec,
        "grasp_index": grasp.index,
        "seed": int(seed),
        "policy": label,
    }
    steps = 0
    try:
        with World(cfg, gravity=True) as world:
            world.add_table(0.0)
            world_from_object = np.eye(4)
            world_from_object[2, 3] = -_mesh_bounds(obj)[0, 2] + 1e-4
            planned = world_from_object @ np.asarray(grasp.object_from_palm) @ noise
            if grasp.object_from_pregrasp is not None:
                pre = world_from_object @ np.asarray(grasp.object_from_pregrasp) @ noise
            else:
                back = np.eye(4)
                back[2, 3] = cfg.pregrasp_backoff
                pre = planned @ back
            q_plan = hand.check_q(grasp.q, "grasp.q")[0]
            q_pre = hand.pose("open") if grasp.q_pregrasp is None else grasp.q_pregrasp
            sim_obj = world.add_object(obj, world_from_object, mu=DEFAULT_MU)
            sim_hand = world.add_hand(hand, pre, q_pre)
            trace = _Trace("approach", 0, world, sim_hand, sim_obj)

            def run(stage, seconds, update=None, before=None):
                nonlocal steps
                n = cfg.steps(seconds)
                trace.stage = stage
                for i in range(n):
                    if update is not None:
                        update((i + 1) / n, i)
                    world.step(1, before_step=before)
                    steps += 1
                    trace.step = steps
                    if observer is not None:
                        observer(trace)

            approach = _PalmPath(world, sim_hand, pre, planned, cfg.steps(cfg.approach_time))
            run("approach", cfg.approach_time, lambda _s, i: approach.go(i))
            run(
                "close",
                cfg.close_time,
                lambda s, _i: sim_hand.set_target(q_pre + _smooth(s) * (q_plan - q_pre)),
            )

            # the glove takes over
            specs = tuple(drives) if drives is not None else default_drives(hand)
            if not policy.linkage:
                # the SEA replaces the driven joint's servo only; the distal joints keep
                # the hand's position control and squeeze (below)
                specs = tuple(sp.replace(followers=()) for sp in specs)
            drive = GloveDrive(
                drives=specs,
                active=policy.fingers if active is None else active,
                linkage_torque_cap=None,
                seed=seed,
            ).attach(world, sim_hand)
            gripping = [n for n in policy.fingers if n in drive.names]
            grip = _Grip(hand, drive, policy, gripping)
            # the SEAs take over at the initial force, not from a slack spring
            lev = grip.levers(sim_hand.q())
            drive.engage(
                gripping,
                force={n: grip.spring_target(n, lev[n], drive.state(n).theta) for n in gripping},
            )
            period = max(1, round(1.0 / (policy.rate * cfg.dt)))
            state = {"detections": 0, "increments": 0, "armed": False, "last": None}

            def palm_obj() -> np.ndarray:
                return _inv(sim_hand.palm_pose()) @ sim_obj.pose()

            def control(_s, i):
                if i % period:
                    return
                q = sim_hand.q()
                if (
                    state["armed"]
                    and policy.adaptive
                    and _slipping(
                        world, sim_hand, sim_obj, grip, policy, state, period * cfg.dt, palm_obj()
                    )
                ):
                    state["detections"] += 1
                    state["increments"] += grip.add(policy.increment)
                if state["armed"]:
                    state["last"] = palm_obj()[:3, 3].copy()
                grip.update(q)
                trace.targets = dict(grip.target)
                trace.detections = state["detections"]

            if policy.squeeze > 0:
                # joints not on a drive (the thumb, the PIPs) press on along the first
                # synergy's closing direction, the hand's own squeeze (handsim.sim)
                from handsim.synergy import santello

                close_dir = -np.asarray(santello(1, hand).S[:, 0], float)
                close_dir /= np.abs(close_dir).max()
                q_sq = np.clip(q_plan + policy.squeeze * close_dir, hand.lower, hand.upper)
                sim_hand.set_target(q_sq)
            run("grip", 0.3, control, drive.before_step)
            start = palm_obj()
            z0 = sim_obj.position()[2]
            state["armed"], state["last"] = True, start[:3, 3].copy()
            palm0 = sim_hand.palm_pose()
            top = palm0.copy()
            top[2, 3] += cfg.lift_height

            rise = _PalmPath(world, sim_hand, palm0, top, cfg.steps(cfg.lift_time))

            def lift(s, i):
                rise.go(i)
                control(s, i)

            run("lift", cfg.lift_time, lift, drive.before_step)
            run("hold", cfg.hold_time, control, drive.before_step)
            for axis in (0, 1):
                n = cfg.steps(cfg.shake_period)
                wave = np.zeros((n, 3))
                wave[:, axis] = cfg.shake_amplitude * np.sin(2.0 * np.pi * (np.arange(n) + 1) / n)
                path = _PalmPath(world, sim_hand, top, top, n)
                path.pos = top[:3, 3] + wave  # a sine about the top pose

                def shake(s, i, path=path):
                    path.go(i)
                    control(s, i)

                run("shake", cfg.shake_period, shake, drive.before_step)
            end = palm_obj()
            drift = float(np.linalg.norm(end[:3, 3] - start[:3, 3])) * 1000.0
            lift_mm = (sim_obj.position()[2] - z0) * 1000.0
            contacts = world.contacts(sim_hand, sim_obj)
            ok = drift < cfg.max_lift_drift_mm and lift_mm > 0.5 * cfg.lift_height * 1000.0
            reason = (
                ""
                if ok
                else (
                    f"object drifted {drift:.1f} mm in the palm (>= {cfg.max_lift_drift_mm:g})"
                    if lift_mm > 0.5 * cfg.lift_height * 1000.0
                    else f"object not lifted ({lift_mm:.0f} mm)"
                )
            )
            return TrialResult(
                success=bool(ok),
                reason=reason,
                drift_mm=round(drift, 3),
                lift_mm=round(lift_mm, 2),
                final_force_n=float(max(grip.target.values(), default=0.0)),
                contact_force_n=round(float(sum(c.normal_force for c in contacts)), 3),
                n_detections=state["detections"],
                n_increments=state["increments"],
                gripping_fingers=tuple(gripping),
                sim_steps=steps,
                wall_time_s=round(time.perf_counter() - t0, 3),
                **base,
            )
    except (p.error, SimulationError) as exc:
        return TrialResult(
            success=False,
            status="error",
            reason=f"simulation error: {exc}",
            sim_steps=steps,
            wall_time_s=round(time.perf_counter() - t0, 3),
            **base,
        )


def _slipping(world, sim_hand, sim_obj, grip: _Grip, policy: SlipPolicy, state, dt, palm_obj):
    if policy.detector == "velocity":
        last = state["last"]
        return last is not None and np.linalg.norm(palm_obj[:3, 3] - last) / dt > policy.slip_speed
    if policy.detector == "force_drop":
        levers = grip.levers(sim_hand.q())
        for name in grip.target:
            theta = grip.drive.read(name).theta
            want = grip.spring_target(name, levers[name], theta)
            if grip.estimated_spring_force(name) < (1.0 - policy.drop_fraction) * want:
                return True
        return False
    mu = world.config.mu if world.config.mu is not None else 0.6
    pts = p.getContactPoints(sim_hand.body, sim_obj.body, physicsClientId=world.client)
    for pt in pts:
        fn = pt[9]
        if fn > 0.1 and math.hypot(pt[10], pt[12]) >= policy.friction_fraction * mu * fn:
            return True
    return False


def trial_plan(objects, trials: int = 15) -> list[tuple[GloveObject, PlacedGrasp, int]]:
    """(object, grasp, seed) of every trial: per object ``trials`` trials cycling over the
    grasps that passed the planner's own lift check (all grasps when none did), seed =
    trial number (the placement noise)."""
    plan = []
    for obj in objects:
        pool = [g for g in obj.grasps if g.planner_lift_success] or list(obj.grasps)
        if not pool:
            continue
        for k in range(int(trials)):
            plan.append((obj, pool[k % len(pool)], k))
    return plan


def default_policies() -> dict[str, SlipPolicy]:
    """The slip policy and its two fixed-force baselines (3 N and the maximum force)."""
    policy = SlipPolicy()
    return {
        "slip policy": policy,
        "fixed 3 N": SlipPolicy(initial_force=policy.initial_force, adaptive=False),
        f"fixed {policy.max_force:g} N": SlipPolicy(
            initial_force=policy.max_force, max_force=policy.max_force, adaptive=False
        ),
    }
