"""Series elastic drives (SEA) for the hand's fingers: the exoskeleton glove of seed 002.

Each drive moves one finger through a one-degree-of-freedom linkage:

    motor position d ──► backlash (dead band of width b) ──► spring (k) ──► output
    shaft position s(θ) ──► driven joint θ (torque τ = F · ds/dθ)

* **Linear drive (LSEA)** (seed 002, Sec. II-C and eq. 14): a leadscrew nut at ``d``
  (m) compresses a wave disk spring against an output shaft whose position is
  ``s = h · tan(σ (θ − θc))``, ``h`` the height of the shaft above the driven joint,
  ``σ`` the closing sign and ``θc`` the joint angle at which the shaft is
  perpendicular to the lever. By virtual work the joint torque is
  ``τ = F · ds/dθ = F · σ h / cos²(σ(θ − θc))``.
* **Rotary drive (RSEA)**: a torsion spring between the motor shaft (angle ``d``, rad)
  and the driven joint, ``s = σ (θ − θc)``, ``τ = σ κ Δφ`` (the seed's ``τ = κ Δφ``).

The spring force is ``F = k · deadband(d − s, b)``: between the motor and the spring
there is a gap of total width ``b`` (backlash; sleeve bearings and the back-drivable
gear train in the seed). With no load a finger therefore lags the motor by ``b/2``
in the direction of motion and stands still while the motor crosses the gap after a
reversal: the push/pull offsets of the seed's backlash model (eq. 15) emerge from it.

The linkage is lossy: it transmits ``efficiency · τ`` to the finger while the spring
drives it and ``τ / efficiency`` while the finger drives the spring back (a
forward/backward efficiency pair, as for a geared or leadscrew transmission with
friction). Between the two the friction reverses gradually, as in Dahl's friction
model: a state λ ∈ [−1, 1] moves by ``sign(F) · Δd / friction_travel`` with the motor
travel Δd while the spring is engaged (under load Δd is the spring's compression
change plus the finger's motion), and the finger gets ``efficiency^λ · τ``. A motor
dithering by a few µm around a hold therefore does not flip the loss.

The other flexion joints of the finger follow the driven one through the linkage:
``θ_f = θ_f,ref + ratio · (θ − θ_ref)`` (stiff position servos; each DIP follows 2/3 of
its measured PIP, SimHand's coupling rule, on the same stiff servo).

The motor is a position servo with the seed's velocity and force limits: its
position moves toward the command at most at ``max_speed`` and stalls where the
spring force would exceed ``max_force``.

:class:`GloveDrive` applies the drives to a :class:`~handsim.sim.world.SimHand`
from outside: pass its :meth:`GloveDrive.before_step` to ``World.step``. Each step
it replaces the position motors of the driven joints by the spring torques and
re-targets the followers. The torque is applied as a saturated velocity motor (target
±``TORQUE_SOURCE_SPEED``, maximum force |τ|), a constraint the solver handles together
with the contacts: PyBullet's ``TORQUE_CONTROL`` gave contact forces up to 2.9× too
large on these light fingers (≥ 0.2 N·m on the index: the unconstrained velocity
prediction of a 30 g finger exceeds the 100 rad/s joint-velocity clamp within one
step, and the solver then balances the clamped prediction), while the velocity motor
balances the joint torque against the contact moment exactly (tests/test_glove_sim.py).
The position-controlled hand stays the default; joints not driven keep SimHand's
control.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pybullet as p

from handsim.errors import HandsimError
from handsim.sim.sensors import SensorSpec, quantise
from handsim.synergy import DIP_RATIO

LINEAR, ROTARY = "linear", "rotary"

# --- Seed 002, Sec. II-C: component data -------------------------------------------
#: Wave disk spring of the index LSEA: 5.5 N/mm, rated load 40 N.
LSEA_STIFFNESS = 5.5e3  # N/m
LSEA_RATED_LOAD = 40.0  # N
#: Leadscrew lead 20 mm; gear motor 380:1, free-run motor speed 32300 r/min.
LSEA_LEAD = 0.020  # m per revolution
LSEA_GEAR = 380.0
LSEA_MOTOR_RPM = 32300.0
#: Output speed v_o = l n_m / (60 i) (seed eq. 11): 28.3 mm/s.
LSEA_MAX_SPEED = LSEA_LEAD * LSEA_MOTOR_RPM / (60.0 * LSEA_GEAR)
#: RSEA torsion spring 1.85 N·mm/° and gear motor 1000:1, 35000 r/min, 980 N·mm.
RSEA_STIFFNESS = 1.85e-3 * 180.0 / math.pi  # N·m/rad (0.106)
RSEA_GEAR = 1000.0
RSEA_MAX_SPEED = 35000.0 / RSEA_GEAR * 2.0 * math.pi / 60.0  # rad/s (3.67)
RSEA_MAX_TORQUE = 0.98  # N·m

#: Target speed (rad/s) of the velocity motor that applies a drive's torque: far above
#: any speed the fingers reach, so the motor always pushes with its maximum force |τ|.
TORQUE_SOURCE_SPEED = 5.0


@dataclass(frozen=True)
class SEASpec:
    """One series elastic drive (SI: m and N for linear drives, rad and N·m for rotary).

    Parameters
    ----------
    name : drive name ("index", "thumb", "thenar", ...).
    joint : the driven joint (a name in ``Hand.all_joint_names``).
    kind : "linear" (LSEA, leadscrew + wave spring) or "rotary" (RSEA, torsion spring).
    closing_sign : +1 when closing the finger increases the joint angle, else −1.
    center : θc (rad), the joint angle where the output shaft position is 0.
    lever : h (m), height of the output shaft above the driven joint (linear only).
    stiffness : k (N/m) or κ (N·m/rad).
    backlash : total dead band width b (m or rad) between motor and spring.
    max_speed : motor output speed limit (m/s or rad/s).
    max_force : motor force (N) or torque (N·m) limit; the spring's rated load for
        the LSEA.
    efficiency : forward efficiency of the linkage: the finger gets efficiency · τ while
        the spring drives it and τ / efficiency while it back-drives the spring.
    friction_travel : motor travel (m or rad) over which the linkage friction reverses.
    followers : linkage ``(joint, ratio)`` pairs moving with the driven joint.
    lead, gear_ratio : motor position per leadscrew revolution (m; 2π for a rotary
        drive) and the gear ratio (the encoder's resolution is lead / (cpr · gear)).
    """

    name: str
    joint: str
    kind: str = LINEAR
    closing_sign: float = 1.0
    center: float = 0.0
    lever: float = 0.025
    stiffness: float = LSEA_STIFFNESS
    backlash: float = 1.0e-3
    max_speed: float = LSEA_MAX_SPEED
    max_force: float = LSEA_RATED_LOAD
    efficiency: float = 0.9
    friction_travel: float = 3.0e-4
    followers: tuple[tuple[str, float], ...] = ()
    lead: float = LSEA_LEAD
    gear_ratio: float = LSEA_GEAR

    def __post_init__(self) -> None:
        if self.kind not in (LINEAR, ROTARY):
            raise HandsimError(f"kind must be 'linear' or 'rotary', got {self.kind!r}")
        if self.closing_sign not in (1.0, -1.0, 1, -1):
            raise HandsimError(f"closing_sign must be +1 or -1, got {self.closing_sign!r}")
        for name in (
            "stiffness",
            "max_speed",
            "max_force",
            "lead",
            "gear_ratio",
            "friction_travel",
        ):
            value = getattr(self, name)
            if not value > 0:
                raise HandsimError(f"{self.name}: {name} must be > 0, got {value!r}")
        if self.kind == LINEAR and not self.lever > 0:
            raise HandsimError(f"{self.name}: lever must be > 0 m, got {self.lever!r}")
        for name in ("backlash",):
            value = getattr(self, name)
            if not value >= 0:
                raise HandsimError(f"{self.name}: {name} must be >= 0, got {value!r}")
        if not 0 < self.efficiency <= 1:
            raise HandsimError(
                f"{self.name}: efficiency must be in (0, 1], got {self.efficiency!r}"
            )
        object.__setattr__(self, "followers", tuple((str(j), float(r)) for j, r in self.followers))

    def replace(self, **changes) -> SEASpec:
        return replace(self, **changes)


# --- the drive's static model (pure functions over arrays) ----------------------------


def dead_band(x, width: float):
    """The backlash gap: 0 inside ±width/2, x ∓ width/2 outside (same shape as x)."""
    x = np.asarray(x, dtype=float)
    half = 0.5 * width
    return np.sign(x) * np.maximum(np.abs(x) - half, 0.0)


def output_position(spec: SEASpec, theta):
    """Output shaft position s(θ) (m, or rad for a rotary drive)."""
    psi = spec.closing_sign * (np.asarray(theta, dtype=float) - spec.center)
    if spec.kind == ROTARY:
        return psi
    return spec.lever * np.tan(psi)


def output_angle(spec: SEASpec, s):
    """The inverse of :func:`output_position`: joint angle θ (rad) for shaft position s."""
    s = np.asarray(s, dtype=float)
    psi = s if spec.kind == ROTARY else np.arctan(s / spec.lever)
    return spec.center + spec.closing_sign * psi


def output_ratio(spec: SEASpec, theta):
    """ds/dθ (m/rad, or 1 for a rotary drive times the closing sign)."""
    psi = spec.closing_sign * (np.asarray(theta, dtype=float) - spec.center)
    if spec.kind == ROTARY:
        return spec.closing_sign * np.ones_like(psi)
    return spec.closing_sign * spec.lever / np.cos(psi) ** 2


def spring_force(spec: SEASpec, d, theta):
    """Spring force F (N, or N·m) for motor position d and joint angle θ; > 0 closes."""
    return spec.stiffness * dead_band(
        np.asarray(d, float) - output_position(spec, theta), spec.backlash
    )


def joint_torque(spec: SEASpec, force, theta):
    """Torque on the driven joint (N·m) of a spring force, by virtual work."""
    return np.asarray(force, dtype=float) * output_ratio(spec, theta)


def contact_motor_position(spec: SEASpec, theta, force=0.0):
    """Motor position (pushing side of the gap) that holds spring force ``force`` at θ."""
    return output_position(spec, theta) + 0.5 * spec.backlash + np.asarray(force) / spec.stiffness


def encoder_step(spec: SEASpec, sensors: SensorSpec) -> float:
    """Motor position per encoder count (m or rad)."""
    return spec.lead / (sensors.encoder_cpr * spec.gear_ratio)


# --- default drives for hand15 --------------------------------------------------------

#: Drive name -> (driven joint, kind, follower joints). The thumb's LSEA drives its
#: CMC flexion (thumb_2, the joint that brings the tip toward the fingers) with the
#: MCP and IP (thumb_3, thumb_4) on its linkage; the thenar RSEA drives thumb_1.
DRIVE_LAYOUT: Mapping[str, tuple[str, str, tuple[str, ...]]] = {
    "thumb": ("thumb_2", LINEAR, ("thumb_3", "thumb_4")),
    "thenar": ("thumb_1", ROTARY, ()),
    "index": ("index_mcp", LINEAR, ("index_pip",)),
    "middle": ("middle_mcp", LINEAR, ("middle_pip",)),
    "ring": ("ring_mcp", LINEAR, ("ring_pip",)),
    "little": ("little_mcp", LINEAR, ("little_pip",)),
}

#: The drives that press a fingertip (the thenar RSEA positions the thumb).
FINGER_DRIVES = ("thumb", "index", "middle", "ring", "little")


def default_drives(hand, **overrides) -> tuple[SEASpec, ...]:
    """The glove's six drives for ``hand`` (seed 002: five LSEAs and the thenar RSEA).

    The linkage of each drive moves the finger along the hand's ``open`` → ``power``
    direction (the seed optimised each finger linkage to follow a human grasping
    trajectory, Sec. II-B): follower ratios are Δθ_follower / Δθ_driven between those
    poses, the closing sign is the sign of Δθ_driven, and θc is the midpoint of the
    two poses' driven angles. ``overrides`` replace fields of every LSEA spec (e.g.
    ``backlash=0.0``).
    """
    names = list(hand.joint_names)
    q_open, q_power = hand.pose("open"), hand.pose("power")
    out = []
    for name, (joint, kind, followers) in DRIVE_LAYOUT.items():
        j = names.index(joint)
        delta = float(q_power[j] - q_open[j])
        sign = 1.0 if delta >= 0 else -1.0
        ratios = tuple(
            (f, float((q_power[names.index(f)] - q_open[names.index(f)]) / delta))
            for f in followers
        )
        center = 0.5 * float(q_open[j] + q_power[j])
        if kind == ROTARY:
            spec = SEASpec(
                name=name,
                joint=joint,
                kind=ROTARY,
                closing_sign=sign,
                center=center,
                stiffness=RSEA_STIFFNESS,
                backlash=math.radians(2.0),
                max_speed=RSEA_MAX_SPEED,
                max_force=RSEA_MAX_TORQUE,
                followers=ratios,
                lead=2.0 * math.pi,
                friction_travel=math.radians(3.0),
                gear_ratio=RSEA_GEAR,
            )
        else:
            spec = SEASpec(
                name=name, joint=joint, closing_sign=sign, center=center, followers=ratios
            ).replace(**overrides)
        out.append(spec)
    return tuple(out)


# --- the controller that applies the drives in a World --------------------------------


@dataclass
class DriveState:
    """True (noise-free) state of one drive after the last step."""

    command: float = 0.0  # motor position command u (m or rad)
    motor: float = 0.0  # motor position d
    theta: float = 0.0  # driven joint angle (rad)
    force: float = 0.0  # spring force (N or N·m)
    torque: float = 0.0  # torque applied to the driven joint (N·m)
    velocity: float = 0.0  # motor velocity (m/s or rad/s)
    friction: float = 1.0  # λ: +1 the spring drives the finger, −1 the finger back-drives


@dataclass(frozen=True)
class Reading:
    """What the glove's sensors report for one drive."""

    motor: float  # encoder: motor position (m or rad), quantised
    theta: float  # potentiometer: driven joint angle (rad), noisy and quantised


@dataclass
class _Bound:
    spec: SEASpec
    joint_id: int
    follower_ids: list[int]
    follower_ratios: np.ndarray
    state: DriveState = field(default_factory=DriveState)
    theta_ref: float = 0.0
    follower_ref: np.ndarray = field(default_factory=lambda: np.zeros(0))
    follower_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    follower_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))


class GloveDrive:
    """SEA drives applied to a SimHand, opt-in (the position-controlled hand is the default).

    Parameters
    ----------
    drives : the :class:`SEASpec` of each drive; None = :func:`default_drives` of the
        attached hand.
    active : names of the drives to apply (None = all); the others' joints keep
        SimHand's position control.
    sensors : :class:`SensorSpec`.
    linkage_gain, linkage_velocity_gain, linkage_torque_cap : position-servo gains and
        torque cap (N·m) of the linkage followers. 3 N·m (default): stiff, the finger
        moves as one body about its driven joint (the bench). None: the World's
        per-joint torque caps (0.4 N·m PIP, 0.3 N·m DIP), a compliant linkage that lets
        a finger wrap an object (the grasp trials; a rigid one-DOF finger touching an
        object with several phalanges is over-constrained).
    seed : seeds the sensor noise (``np.random.default_rng(seed)``).

    Usage::

        drive = GloveDrive(active=["index"]).attach(world, sim_hand)
        drive.command("index", 0.004)           # motor position (m)
        world.step(240, before_step=drive.before_step)
        drive.state("index").force, drive.read("index")
    """

    def __init__(
        self,
        drives: Sequence[SEASpec] | None = None,
        active: Sequence[str] | None = None,
        sensors: SensorSpec | None = None,
        linkage_gain: float = 1.0,
        linkage_velocity_gain: float = 1.0,
        linkage_torque_cap: float | None = 3.0,
        seed: int = 0,
    ):
        self.drives = drives
        self.active = active
        self.sensors = sensors
        self.linkage_gain = linkage_gain
        self.linkage_velocity_gain = linkage_velocity_gain
        self.linkage_torque_cap = linkage_torque_cap
        self.seed = seed

    def get_params(self) -> dict:
        return {
            "drives": self.drives,
            "active": self.active,
            "sensors": self.sensors,
            "linkage_gain": self.linkage_gain,
            "linkage_velocity_gain": self.linkage_velocity_gain,
            "linkage_torque_cap": self.linkage_torque_cap,
            "seed": self.seed,
        }

    # -- set-up ---------------------------------------------------------------------
    def attach(self, world, sim_hand) -> GloveDrive:
        """Bind to a hand in a World; motors start at zero spring force (centred gap)."""
        specs = tuple(self.drives) if self.drives is not None else default_drives(sim_hand.hand)
        by_name = {s.name: s for s in specs}
        if len(by_name) != len(specs):
            raise HandsimError(f"drive names must be unique, got {[s.name for s in specs]}")
        active = list(by_name) if self.active is None else list(self.active)
        unknown = sorted(set(active) - set(by_name))
        if unknown:
            raise HandsimError(f"active drives {unknown} are not in drives {sorted(by_name)}")
        self.sensors_ = self.sensors if self.sensors is not None else SensorSpec()
        self.world_, self.hand_ = world, sim_hand
        self.rng_ = np.random.default_rng(self.seed)
        jidx = sim_hand.bh.joint_index
        self.bound_: dict[str, _Bound] = {}
        used: set[str] = set()
        for name in active:
            spec = by_name[name]
            joints = [spec.joint, *(f for f, _ in spec.followers)]
            for j in joints:
                if j not in jidx:
                    raise HandsimError(f"drive {name!r}: joint {j!r} is not in the hand")
                if j in used:
                    raise HandsimError(f"drive {name!r}: joint {j!r} is driven twice")
                used.add(j)
            names15 = list(sim_hand.hand.joint_names)
            fidx = [names15.index(f) if f in names15 else -1 for f, _ in spec.followers]
            lo = [sim_hand.hand.lower[i] if i >= 0 else -np.inf for i in fidx]
            hi = [sim_hand.hand.upper[i] if i >= 0 else np.inf for i in fidx]
            self.bound_[name] = _Bound(
                spec,
                jidx[spec.joint],
                [jidx[f] for f, _ in spec.followers],
                np.array([r for _, r in spec.followers], dtype=float),
                follower_lower=np.array(lo, dtype=float),
                follower_upper=np.array(hi, dtype=float),
            )
        self._ids = [b.joint_id for b in self.bound_.values()]
        self._follower_ids = [i for b in self.bound_.values() for i in b.follower_ids]
        # The linkage also carries each DIP: target 2/3 of its measured PIP (SimHand's
        # coupling rule) with the linkage's torque cap instead of SimHand's 0.3 N·m.
        self._dip_ids, self._dip_pips = [], []
        for b in self.bound_.values():
            for f, _ in b.spec.followers:
                dip = f[: -len("pip")] + "dip" if f.endswith("_pip") else None
                if dip is not None and dip in jidx:
                    if dip in used:
                        raise HandsimError(f"joint {dip!r} is driven twice")
                    used.add(dip)
                    self._dip_ids.append(jidx[dip])
                    self._dip_pips.append(self._follower_ids.index(jidx[f]))
        if self.linkage_torque_cap is None:
            from handsim.sim.config import torque_cap

            names = {v: k for k, v in jidx.items()}
            caps = world.config.torque_caps
            self._caps = [torque_cap(names[i], caps) for i in self._follower_ids + self._dip_ids]
        else:
            self._caps = [float(self.linkage_torque_cap)] * (
                len(self._follower_ids) + len(self._dip_ids)
            )
        self.set_reference()
        self.engage()
        return self

    def _require(self) -> None:
        if not hasattr(self, "bound_"):
            raise HandsimError("GloveDrive is not attached; call attach(world, sim_hand) first")

    @property
    def names(self) -> tuple[str, ...]:
        self._require()
        return tuple(self.bound_)

    def spec(self, name: str) -> SEASpec:
        return self._bound(name).spec

    def _bound(self, name: str) -> _Bound:
        self._require()
        if name not in self.bound_:
            raise HandsimError(f"drive must be one of {list(self.bound_)}, got {name!r}")
        return self.bound_[name]

    def _joint_angles(self, ids: list[int]) -> np.ndarray:
        c = self.world_.client
        return np.array([s[0] for s in p.getJointStates(self.hand_.body, ids, physicsClientId=c)])

    def set_reference(self, names: Sequence[str] | None = None) -> None:
        """Make the current posture the linkage's reference (followers keep their offsets)."""
        for name in self.bound_ if names is None else names:
            b = self._bound(name)
            b.theta_ref = float(self._joint_angles([b.joint_id])[0])
            b.follower_ref = self._joint_angles(b.follower_ids) if b.follower_ids else np.zeros(0)

    def engage(self, names: Sequence[str] | None = None, force=0.0) -> None:
        """Put motors where the spring holds ``force`` at the current angle (command too).

        ``force`` (N or N·m; a number, or a mapping name -> force) 0 centres the motor
        in the gap (no torque).
        """
        for name in self.bound_ if names is None else names:
            b = self._bound(name)
            f = float(force.get(name, 0.0)) if isinstance(force, Mapping) else float(force)
            theta = float(self._joint_angles([b.joint_id])[0])
            s = float(output_position(b.spec, theta))
            d = s if f == 0 else float(contact_motor_position(b.spec, theta, f))
            b.state = DriveState(command=d, motor=d, theta=theta)

    # -- commands and readings ----------------------------------------------------------
    def command(self, name: str, motor_position: float) -> None:
        """Motor position command u (m, or rad for a rotary drive)."""
        value = float(motor_position)
        if not math.isfinite(value):
            raise HandsimError(f"motor position command for {name!r} must be finite, got {value}")
        self._bound(name).state.command = value

    def state(self, name: str) -> DriveState:
        """The drive's true state after the last step (a copy)."""
        return replace(self._bound(name).state)

    def read(self, name: str) -> Reading:
        """Encoder and potentiometer readings (noise from the drive's rng)."""
        b, s = self._bound(name), self.sensors_
        motor = float(quantise(b.state.motor, encoder_step(b.spec, s)))
        theta = b.state.theta + (self.rng_.normal(0.0, s.pot_noise) if s.pot_noise else 0.0)
        return Reading(motor, float(quantise(theta, s.pot_resolution)))

    # -- per-step physics -------------------------------------------------------------
    def before_step(self, _i: int = 0) -> None:
        """Advance the motors, apply the spring torques, re-target the followers.

        Pass as ``World.step(n, before_step=drive.before_step)``: it runs after
        SimHand's position control for the step, so its motor settings win.
        """
        self._require()
        if not self.bound_:
            return
        c, body = self.world_.client, self.hand_.body
        dt = self.world_.config.dt
        states = p.getJointStates(body, self._ids + self._follower_ids, physicsClientId=c)
        follower_q = [float(js[0]) for js in states[len(self._ids) :]]
        torques, f_targets = [], []
        for b, js in zip(self.bound_.values(), states[: len(self._ids)], strict=True):
            spec, st = b.spec, b.state
            theta = float(js[0])
            # The spring acts at the angle predicted one step ahead (θ + ω dt): the
            # explicit spring on a light finger oscillates at the step rate once a
            # contact or a compliant linkage leaves little inertia at the joint; the
            # look-ahead adds the damping k (ds/dθ)² dt of an implicit step (as the
            # "stable PD" of Tan, Liu and Turk 2011). Scalar math: this runs every step.
            sign, linear = spec.closing_sign, spec.kind == LINEAR
            psi_spring = sign * (theta + float(js[1]) * dt - spec.center)
            psi = sign * (theta - spec.center)
            s = spec.lever * math.tan(psi_spring) if linear else psi_spring
            ratio = sign * spec.lever / math.cos(psi) ** 2 if linear else sign
            step = min(max(st.command - st.motor, -spec.max_speed * dt), spec.max_speed * dt)
            d = st.motor + step
            # The motor stalls where the spring would need more than its force limit.
            half = 0.5 * spec.backlash
            reach = spec.max_force / spec.stiffness
            d = min(max(d, s - half - reach), s + half + reach)
            x = d - s
            force = spec.stiffness * (x - half if x > half else (x + half if x < -half else 0.0))
            tau = force * ratio
            lam = st.friction
            if force != 0.0:
                lam += math.copysign(1.0, force) * (d - st.motor) / spec.friction_travel
                lam = min(max(lam, -1.0), 1.0)
            tau_joint = tau * spec.efficiency**lam
            st.velocity, st.motor, st.theta = (d - st.motor) / dt, d, theta
            st.force, st.torque, st.friction = force, tau_joint, lam
            torques.append(tau_joint)
            if b.follower_ids:
                target = b.follower_ref + b.follower_ratios * (theta - b.theta_ref)
                f_targets.extend(np.clip(target, b.follower_lower, b.follower_upper))
        # The driven joints: SimHand's position motor is replaced by a velocity motor
        # that always saturates, i.e. a torque source of |τ| solved with the contacts.
        p.setJointMotorControlArray(
            body,
            self._ids,
            p.VELOCITY_CONTROL,
            targetVelocities=[math.copysign(TORQUE_SOURCE_SPEED, t) for t in torques],
            forces=[abs(t) for t in torques],
            physicsClientId=c,
        )
        if self._follower_ids:
            ids = self._follower_ids + self._dip_ids
            f_targets += [DIP_RATIO * follower_q[k] for k in self._dip_pips]
            n = len(ids)
            p.setJointMotorControlArray(
                body,
                ids,
                p.POSITION_CONTROL,
                targetPositions=[float(v) for v in f_targets],
                targetVelocities=[0.0] * n,
                forces=self._caps,
                positionGains=[self.linkage_gain] * n,
                velocityGains=[self.linkage_velocity_gain] * n,
                physicsClientId=c,
            )
