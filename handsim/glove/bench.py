"""The glove's test bench in simulation (seed 002, Sec. IV-A and V-A).

One finger of the hand is driven by its SEA (:mod:`handsim.sim.actuators`); the
palm is held fixed on its side (ulnar edge down: the flexion plane is horizontal, so
gravity does not pull the finger along its path). Two data sets are recorded the way
the seed recorded them on its bench:

* **identification** (backlash, no load): the motor follows
  ``d0 + A (1 − cos 2πt/T) / 2`` — out and back from the open posture — four times
  for each amplitude A = 3, 6, 8 mm, in three identical sets;
* **pushes** against a fixed load cell at several finger postures: for each contact
  angle θc of the driven joint (the seed's 10, 12, 14, 19, 23, 25, 27°), the load
  cell is mounted where the fingertip pad meets it at θc, facing the fingertip's path
  (the seed used a horizontal and a vertical mount for the same purpose); the finger
  starts 4° short of contact and the motor pushes it sinusoidally, each push's
  amplitude chosen for a peak force between 5 and 10 N. Three repeats per posture;
  two (drawn at random) are the training set, the third the test set, as in the seed.

The load cell is a static box. Its reading is the sum of the hand's contact normal
forces on its face, projected on the face normal, plus the sensor noise of
:class:`~handsim.sim.sensors.SensorSpec`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from handsim.errors import HandsimError
from handsim.glove.tables import Table
from handsim.rotations import matrix_to_quat_xyzw
from handsim.sim.actuators import (
    GloveDrive,
    SEASpec,
    contact_motor_position,
    default_drives,
    output_ratio,
)
from handsim.sim.config import SimConfig
from handsim.sim.sensors import SensorSpec, quantise
from handsim.sim.world import World

#: Contact angles of the driven joint at which the load cell is mounted (seed V-A).
BENCH_POSTURES = tuple(math.radians(v) for v in (10.0, 12.0, 14.0, 19.0, 23.0, 25.0, 27.0))
#: The load cell face is tilted until the distal phalanx leaves it at this angle (rad),
#: so that only the fingertip touches it.
FACE_CLEARANCE = math.radians(0.0)
#: No-load excitation amplitudes of the motor (seed V-B), m.
IDENT_AMPLITUDES = (0.003, 0.006, 0.008)


def bench_palm_pose() -> np.ndarray:
    """world_from_palm of the bench: the hand on its ulnar edge (palm x → world −z)."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("y", 90.0, degrees=True).as_matrix()
    return t


def linkage_posture(hand, spec: SEASpec, theta: float, q_base=None) -> np.ndarray:
    """(15,) posture with the driven joint at ``theta`` and the followers on the linkage
    through ``q_base`` (the open pose by default), clipped to the limits."""
    names = list(hand.joint_names)
    q = np.array(hand.pose("open") if q_base is None else q_base, dtype=float)
    j = names.index(spec.joint)
    delta = theta - q[j]
    q[j] = theta
    for f, ratio in spec.followers:
        q[names.index(f)] += ratio * delta
    return np.clip(q, hand.lower, hand.upper)


def tip_index(hand, spec: SEASpec) -> int:
    """Index of the drive's fingertip keypoint in ``hand.keypoint_names``."""
    finger = spec.joint.split("_")[0]
    name = f"{finger}_tip"
    if name not in hand.keypoint_names:
        raise HandsimError(f"drive {spec.name!r} has no fingertip keypoint {name!r}")
    return list(hand.keypoint_names).index(name)


def tip_lever(hand, spec: SEASpec, q, direction) -> float:
    """∂(tip · direction)/∂θ (m/rad): torque on the driven joint per newton at the tip.

    By virtual work a force ``y · direction`` at the fingertip keypoint loads the driven
    joint with ``y · tip_lever`` (the followers' servos carry the distal joints' share).
    """
    k = tip_index(hand, spec)
    pos, _ = hand.keypoints(np.asarray(q, float))
    jac = hand.jacobian(q, [hand.keypoint_links[k]], pos[k][None])[0, :3]
    j = list(hand.joint_names).index(spec.joint)
    return float(jac[:, j] @ np.asarray(direction, float))


def tip_path_direction(hand, spec: SEASpec, theta: float, q_base=None) -> np.ndarray:
    """Unit velocity (palm frame) of the fingertip keypoint as the linkage closes at θ."""
    k = tip_index(hand, spec)
    h = 1e-5
    a = hand.keypoints(linkage_posture(hand, spec, theta, q_base))[0][k]
    b = hand.keypoints(linkage_posture(hand, spec, theta + spec.closing_sign * h, q_base))[0][k]
    v = b - a
    return v / np.linalg.norm(v)


def load_cell_frame(hand, spec: SEASpec, theta: float, q_base=None):
    """Palm-frame pose of the load cell face for contact at θ: (palm_from_face, normal).

    The face's +z (the normal) points at the finger, against the tip's path; the face
    touches the hemispherical end of the distal phalanx capsule at θ. The face is
    tilted so that the phalanx leaves it (:data:`FACE_CLEARANCE`): only the fingertip
    meets it.
    """
    k = tip_index(hand, spec)
    link = hand.keypoint_links[k]
    normal = -tip_path_direction(hand, spec, theta, q_base)
    q = linkage_posture(hand, spec, theta, q_base)
    poses = hand.link_poses(q)
    caps = [c for c in hand.capsules if c.link == link]
    if not caps:
        raise HandsimError(f"link {link!r} has no collision capsule")
    cap = caps[0]
    t = poses[hand.link_index(link)]
    tip = t[:3, :3] @ cap.p1 + t[:3, 3]  # the fingertip end of the distal capsule
    knuckle = t[:3, :3] @ cap.p0 + t[:3, 3]
    # Tilt the face (within the plane of the path and the phalanx) until the phalanx
    # leaves it at >= FACE_CLEARANCE: the tip's hemisphere is then the only point that
    # touches, never the cylinder across the face's edge.
    axis = (knuckle - tip) / np.linalg.norm(knuckle - tip)
    sin_min = math.sin(FACE_CLEARANCE)
    if axis @ normal < sin_min:
        perp = axis - (axis @ normal) * normal
        perp /= np.linalg.norm(perp)
        # the unit vector n in span(normal, perp) with n·axis = sin_min, nearest normal
        a_n, a_p = axis @ normal, axis @ perp
        phi = math.atan2(a_p, a_n)
        gamma = phi - math.acos(sin_min / math.hypot(a_n, a_p))
        normal = math.cos(gamma) * normal + math.sin(gamma) * perp
    point = tip - cap.radius * normal
    face = np.eye(4)
    z = normal
    x = np.cross([1.0, 0.0, 0.0], z)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    face[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    face[:3, 3] = point
    return face, normal


class LoadCell:
    """A fixed load cell: a static box whose +z face is the measuring face.

    ``true_force`` sums the hand's contact normal forces on the body projected on the
    face normal (N, compression > 0); ``read`` adds the sensor's noise and resolution.
    """

    def __init__(
        self,
        world: World,
        world_from_face: np.ndarray,
        half_extents=(0.015, 0.015, 0.005),
        mu: float = 0.6,
        contact_stiffness: float = 2.0e4,
        contact_damping: float = 50.0,
        sensors: SensorSpec | None = None,
        seed: int = 0,
    ):
        c = world.client
        self.world = world
        self.sensors = sensors or SensorSpec()
        self.rng = np.random.default_rng(seed)
        t = np.asarray(world_from_face, dtype=float)
        self.normal = t[:3, 2].copy()
        centre = t[:3, 3] - self.normal * half_extents[2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half_extents), physicsClientId=c)
        vis = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=list(half_extents),
            rgbaColor=[0.55, 0.55, 0.6, 1],
            physicsClientId=c,
        )
        self.body = p.createMultiBody(
            0.0,
            col,
            vis,
            basePosition=centre.tolist(),
            baseOrientation=matrix_to_quat_xyzw(t[:3, :3]).tolist(),
            physicsClientId=c,
        )
        soft = {}
        if contact_stiffness > 0:
            soft = {"contactStiffness": contact_stiffness, "contactDamping": contact_damping}
        p.changeDynamics(
            self.body, -1, lateralFriction=mu, restitution=0.0, physicsClientId=c, **soft
        )

    def true_force(self, sim_hand) -> float:
        pts = p.getContactPoints(sim_hand.body, self.body, physicsClientId=self.world.client)
        return float(sum(pt[9] * float(np.dot(pt[7], self.normal)) for pt in pts))

    def contact_links(self, sim_hand) -> tuple[str, ...]:
        pts = p.getContactPoints(sim_hand.body, self.body, physicsClientId=self.world.client)
        names = sim_hand._link_names
        return tuple(sorted({names.get(pt[3], str(pt[3])) for pt in pts}))

    def read(self, sim_hand) -> float:
        s = self.sensors
        f = self.true_force(sim_hand)
        if s.load_cell_noise:
            f += self.rng.normal(0.0, s.load_cell_noise)
        return float(quantise(f, s.load_cell_resolution))


class BenchSession:
    """One bench World: the hand on its side, one finger on its SEA, optionally a load cell."""

    def __init__(self, bench: Bench, world: World, sim_hand, drive: GloveDrive, spec: SEASpec):
        self.bench, self.world, self.sim_hand, self.drive, self.spec = (
            bench,
            world,
            sim_hand,
            drive,
            spec,
        )
        self.hand = sim_hand.hand
        self.cell: LoadCell | None = None
        self.cell_normal_palm: np.ndarray | None = None
        self._last_motor: float | None = None
        self._last_time = 0.0

    @property
    def name(self) -> str:
        return self.spec.name

    def place_finger(self, theta: float) -> None:
        """Teleport the finger onto its linkage at θ; the motor at zero spring force."""
        q = linkage_posture(self.hand, self.spec, theta)
        self.sim_hand.teleport(self.bench.world_from_palm_, q)
        self.drive.set_reference()
        self.drive.engage()
        self._last_motor = None

    def add_load_cell(self, theta_contact: float, seed: int = 0) -> LoadCell:
        face, normal = load_cell_frame(self.hand, self.spec, theta_contact)
        self.cell = LoadCell(
            self.world,
            self.bench.world_from_palm_ @ face,
            sensors=self.drive.sensors_,
            seed=seed,
        )
        self.cell_normal_palm = normal
        return self.cell

    def step(self, n: int = 1) -> None:
        self.world.step(n, before_step=self.drive.before_step)

    def sample(self) -> dict[str, float]:
        """Sensor readings and true values now (SI; column names as in the tables)."""
        st = self.drive.state(self.name)
        reading = self.drive.read(self.name)
        t = self.world.time
        if self._last_motor is None or t <= self._last_time:
            vel = 0.0
        else:
            vel = (reading.motor - self._last_motor) / (t - self._last_time)
        self._last_motor, self._last_time = reading.motor, t
        row = {
            "time_s": t,
            "command_m": st.command,
            "motor_m": reading.motor,
            "motor_velocity_mps": vel,
            "theta_rad": reading.theta,
            "theta_true_rad": st.theta,
            "spring_force_n": st.force,
        }
        if self.cell is not None:
            row["load_cell_n"] = self.cell.read(self.sim_hand)
            row["contact_force_n"] = self.cell.true_force(self.sim_hand)
        return row


class Bench:
    """The simulated bench of one glove finger (see the module docstring).

    Parameters
    ----------
    finger : the drive under test ("index" like the seed; any linear drive).
    postures : contact angles θc (rad) of the driven joint.
    repeats : push runs per posture; one drawn at random per posture is "test".
    n_pushes : sinusoidal pushes per run; push_period : seconds per push.
    peak_force : (low, high) range (N) of each push's intended peak tip force.
    approach : the finger starts this far (rad) short of contact.
    ident_amplitudes, ident_cycles, ident_period, ident_sets : the no-load excitation
        (m, cycles per amplitude, seconds per cycle, identical sets).
    sample_every : record every n-th simulation step (4 → 60 Hz).
    drives, sensors, sim_config : the drive specs (default :func:`default_drives`), the
        sensor models and the engine settings.
    seed : drives the push amplitudes, the train/test draw and every sensor's noise.
    """

    def __init__(
        self,
        finger: str = "index",
        postures: Sequence[float] = BENCH_POSTURES,
        repeats: int = 3,
        n_pushes: int = 3,
        push_period: float = 2.0,
        peak_force: tuple[float, float] = (5.0, 10.0),
        approach: float = math.radians(4.0),
        ident_amplitudes: Sequence[float] = IDENT_AMPLITUDES,
        ident_cycles: int = 4,
        ident_period: float = 1.0,
        ident_sets: int = 3,
        sample_every: int = 4,
        drives: Sequence[SEASpec] | None = None,
        sensors: SensorSpec | None = None,
        sim_config: SimConfig | None = None,
        gravity: bool = True,
        seed: int = 0,
    ):
        self.finger = finger
        self.postures = postures
        self.repeats = repeats
        self.n_pushes = n_pushes
        self.push_period = push_period
        self.peak_force = peak_force
        self.approach = approach
        self.ident_amplitudes = ident_amplitudes
        self.ident_cycles = ident_cycles
        self.ident_period = ident_period
        self.ident_sets = ident_sets
        self.sample_every = sample_every
        self.drives = drives
        self.sensors = sensors
        self.sim_config = sim_config
        self.gravity = gravity
        self.seed = seed

    def get_params(self) -> dict:
        import inspect

        return {
            k: getattr(self, k)
            for k in inspect.signature(type(self).__init__).parameters
            if k != "self"
        }

    # -- set-up -------------------------------------------------------------------------
    def spec(self, hand) -> SEASpec:
        """The drive under test."""
        return self._check(hand)

    def sensor_spec(self) -> SensorSpec:
        return self.sensors if self.sensors is not None else SensorSpec()

    def _check(self, hand) -> SEASpec:
        specs = tuple(self.drives) if self.drives is not None else default_drives(hand)
        by_name = {s.name: s for s in specs}
        if self.finger not in by_name:
            raise HandsimError(f"finger must be one of {sorted(by_name)}, got {self.finger!r}")
        spec = by_name[self.finger]
        if spec.kind != "linear":
            raise HandsimError(f"the bench tests linear drives; {self.finger!r} is {spec.kind}")
        if not (isinstance(self.repeats, int) and self.repeats >= 2):
            raise HandsimError(f"repeats must be an integer >= 2, got {self.repeats!r}")
        lo, hi = self.peak_force
        if not 0 < lo <= hi:
            raise HandsimError(
                f"peak_force must be (low, high) with 0 < low <= high, got {self.peak_force!r}"
            )
        if not (isinstance(self.sample_every, int) and self.sample_every >= 1):
            raise HandsimError(
                f"sample_every must be a positive integer, got {self.sample_every!r}"
            )
        self.drives_ = specs
        self.world_from_palm_ = bench_palm_pose()
        return spec

    @contextlib.contextmanager
    def session(self, hand, seed: int = 0) -> Iterator[BenchSession]:
        """A fresh World with the hand and the finger's drive (sensor noise from ``seed``)."""
        spec = self._check(hand)
        cfg = self.sim_config or SimConfig()
        with World(cfg, gravity=self.gravity) as world:
            sim_hand = world.add_hand(hand, self.world_from_palm_, hand.pose("open"))
            drive = GloveDrive(
                drives=self.drives_, active=[spec.name], sensors=self.sensors, seed=seed
            ).attach(world, sim_hand)
            yield BenchSession(self, world, sim_hand, drive, spec)

    def _record(self, session: BenchSession, n_steps: int, command, extra: dict) -> list[dict]:
        rows = []
        for i in range(n_steps):
            session.drive.command(session.name, command(i * session.world.config.dt))
            session.step(1)
            if (i + 1) % self.sample_every == 0:
                rows.append({**extra, **session.sample()})
        return rows

    # -- experiments ----------------------------------------------------------------------
    def identification(self, hand) -> Table:
        """No-load sinusoidal excitation (backlash identification) as a table."""
        rows: list[dict] = []
        with self.session(hand, seed=self.seed) as s:
            theta0 = float(hand.pose("open")[list(hand.joint_names).index(s.spec.joint)])
            for k in range(int(self.ident_sets)):
                s.place_finger(theta0)
                s.step(12)  # settle under gravity and the servos
                s.drive.engage()
                d0 = s.drive.state(s.name).motor
                s.sample()
                for amp in self.ident_amplitudes:
                    n = s.world.config.steps(self.ident_period * self.ident_cycles)
                    period = self.ident_period

                    def cmd(t, amp=amp, d0=d0, period=period):
                        return d0 + amp * (1.0 - math.cos(2.0 * math.pi * t / period)) / 2.0

                    rows += self._record(s, n, cmd, {"set": k, "amplitude_m": float(amp)})
        return _rows_to_table(rows)

    def push_plan(self, hand) -> list[dict]:
        """The runs of :meth:`pushes`: posture, repeat, split and peak motor positions."""
        spec = self._check(hand)
        rng = np.random.default_rng(self.seed)
        plan = []
        lo, hi = self.peak_force
        for i, theta_c in enumerate(self.postures):
            test = int(rng.integers(self.repeats))
            q_c = linkage_posture(hand, spec, theta_c)
            _, normal = load_cell_frame(hand, spec, theta_c)
            lever = tip_lever(hand, spec, q_c, -normal)
            for r in range(self.repeats):
                peaks = rng.uniform(lo, hi, size=int(self.n_pushes))
                # intended spring force for each peak tip force (lossless linkage)
                forces = peaks * lever / float(output_ratio(spec, theta_c))
                d_peak = [float(contact_motor_position(spec, theta_c, f)) for f in forces]
                plan.append(
                    {
                        "posture": i,
                        "theta_contact": float(theta_c),
                        "repeat": r,
                        "split": "test" if r == test else "train",
                        "peak_force": peaks,
                        "d_peak": d_peak,
                    }
                )
        return plan

    def pushes(self, hand, runs: Sequence[int] | None = None) -> Table:
        """Pushes against the load cell at every posture (all runs, or those indexed)."""
        plan = self.push_plan(hand)
        rows: list[dict] = []
        for j, run in enumerate(plan):
            if runs is not None and j not in runs:
                continue
            rows += self.push_run(hand, run, seed=self.seed * 1000 + j)
        return _rows_to_table(rows)

    def push_run(self, hand, run: dict, seed: int) -> list[dict]:
        theta_c = run["theta_contact"]
        with self.session(hand, seed=seed) as s:
            s.add_load_cell(theta_c, seed=seed + 1)
            s.place_finger(theta_c - s.spec.closing_sign * self.approach)
            d_free = s.drive.state(s.name).motor
            s.sample()
            extra = {
                "posture_rad": float(theta_c),
                "repeat": int(run["repeat"]),
                "split": run["split"],
            }
            n = s.world.config.steps(self.push_period)
            rows = []
            for d_peak in run["d_peak"]:

                def cmd(t, d_peak=d_peak):
                    w = (1.0 - math.cos(2.0 * math.pi * t / self.push_period)) / 2.0
                    return d_free + (d_peak - d_free) * w

                rows += self._record(s, n, cmd, extra)
        return rows


def _rows_to_table(rows: list[dict]) -> Table:
    if not rows:
        return {}
    keys = list(rows[0])
    out = {}
    for k in keys:
        values = [r[k] for r in rows]
        out[k] = np.array(values) if not isinstance(values[0], str) else np.array(values, dtype=str)
    return out
