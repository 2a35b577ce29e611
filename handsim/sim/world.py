"""The simulation world: one PyBullet client in DIRECT mode, owned by a context manager.

Every call passes ``physicsClientId``; nothing is module-level. ::

    with World(SimConfig()) as world:
        sim_hand = world.add_hand(hand, world_from_palm, q)
        ball = world.add_object(load("primitive:sphere:0.04:0.138"), np.eye(4), mu=0.6)
        with world.saved_state():
            world.step(240)          # restored on exit

PyBullet combines the two bodies' friction coefficients by *multiplying* them, so
the hand links and the table get coefficient 1 and the object carries the pair's
value μ: hand-object and table-object contacts then use exactly μ. ``add_object``
takes μ (validation passes the grasp's own, ``Grasp.mu``); ``config.mu`` overrides
it when set, and :data:`handsim.config.DEFAULT_MU` is used when neither is given.

Spinning and rolling friction combine differently, crosswise with the lateral
coefficients (Bullet's ``btManifoldResult``): ``spin = spin_a·μ_b + spin_b·μ_a``, and
the same for rolling. The hand links therefore carry 0 for both, and the hand-object
pair's values (``config.spinning_friction``, ``config.rolling_friction``) are the
object's alone; coefficient 1 there gave every hand-object contact ≈ 0.6 m of
spinning *and* rolling resistance, and three more solver rows per contact point.
Bullet adds the spinning-friction row only together with the two rolling rows, i.e.
only when the combined rolling friction is > 0: with the default
``rolling_friction = 0`` hand-object contacts have no torsional friction. The table
still carries 1 (table-object contacts: ≈ 0.6 m rolling resistance), which the
``lift`` protocol's tests currently rely on to keep a released ball in place.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pybullet as p

from handsim import bullet
from handsim.config import DEFAULT_MU
from handsim.errors import HandsimError
from handsim.hand import Hand
from handsim.objects.bullet import create_body
from handsim.rotations import matrix_to_quat_xyzw, pose_matrix, quat_xyzw_to_matrix
from handsim.sim.config import SimConfig, torque_cap
from handsim.synergy import DIP_RATIO

log = logging.getLogger(__name__)


class SimulationError(HandsimError):
    """PyBullet failed or the state became invalid (NaN) inside a simulation."""


def _inv(t: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def _link_from_inertial(client: int, body: int, link: int = -1) -> np.ndarray:
    info = p.getDynamicsInfo(body, link, physicsClientId=client)
    return pose_matrix(quat_xyzw_to_matrix(info[4]), info[3])


def _pose_from_bullet(pos, orn) -> np.ndarray:
    """(4, 4) from a PyBullet position and (x, y, z, w) quaternion.

    ``getMatrixFromQuaternion`` is Bullet's own conversion: ~1 µs against ~60 µs for
    scipy's Rotation, which mattered because the monitors read poses every step.
    """
    t = np.eye(4)
    t[:3, :3] = np.reshape(p.getMatrixFromQuaternion(orn), (3, 3))
    t[:3, 3] = pos
    return t


def base_pose(client: int, body: int, inertial_from_link: np.ndarray | None = None) -> np.ndarray:
    """world_from_link (4, 4) of a body's base *link frame* (not its inertial frame).

    ``inertial_from_link`` (4, 4), the inverse of the base's inertial frame, may be
    passed when cached (it is fixed once the body exists); it is read otherwise.
    """
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    if inertial_from_link is None:
        inertial_from_link = _inv(_link_from_inertial(client, body))
    return _pose_from_bullet(pos, orn) @ inertial_from_link


def reset_base_pose(client: int, body: int, world_from_link: np.ndarray) -> None:
    """Teleport a base so that its link frame is at ``world_from_link``; zero velocity."""
    t = np.asarray(world_from_link, float) @ _link_from_inertial(client, body)
    p.resetBasePositionAndOrientation(
        body, t[:3, 3].tolist(), matrix_to_quat_xyzw(t[:3, :3]).tolist(), physicsClientId=client
    )
    p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=client)


class SimObject:
    """A dynamic object body; its frame is the object frame (origin at the COM)."""

    def __init__(self, world: World, obj, body: int):
        self.world = world
        self.obj = obj
        self.body = body
        self.mass = float(obj.mass)
        self._inertial_from_link = _inv(_link_from_inertial(world.client, body))

    def pose(self) -> np.ndarray:
        """world_from_object (4, 4)."""
        return base_pose(self.world.client, self.body, self._inertial_from_link)

    def position(self) -> np.ndarray:
        """(3,) world position of the centre of mass (the object frame's origin), m."""
        pos, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        return np.array(pos)

    def position_is_finite(self) -> bool:
        """Whether the centre of mass is a finite point (no NaN blew up the state)."""
        pos, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        return all(map(math.isfinite, pos))

    def reset_pose(self, world_from_object: np.ndarray) -> None:
        reset_base_pose(self.world.client, self.body, world_from_object)

    def apply_force(self, force) -> None:
        """A world-frame force (N) at the centre of mass for the next step only."""
        pos, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        p.applyExternalForce(
            self.body,
            -1,
            list(map(float, force)),
            pos,
            p.WORLD_FRAME,
            physicsClientId=self.world.client,
        )


class SimHand:
    """The floating hand: palm held by a JOINT_FIXED constraint, fingers position-controlled.

    ``set_target(q15)`` sets the 15 independent targets; every step
    :meth:`apply_control` re-targets each DIP to 2/3 of its *measured* PIP (PyBullet
    ignores ``<mimic>``), keeps each PIP target within ``coupling_slack`` of the
    posture its measured DIP implies (so a blocked distal phalanx also stops the PIP,
    as in a linkage), and sends all 20 targets with their torque caps.
    """

    def __init__(self, world: World, hand: Hand, bh: bullet.BulletHand, constraint: int):
        self.world = world
        self.hand = hand
        self.bh = bh
        self.body = bh.body
        self.constraint = constraint
        cfg = world.config
        names = hand.all_joint_names
        self.joint_ids = [bh.joint_index[n] for n in names]
        self.forces = [torque_cap(n, cfg.torque_caps) for n in names]
        self._pip_of_dip = []  # (dip position in all_joint_names, pip position)
        for i, n in enumerate(names):
            if n.endswith("_dip"):
                self._pip_of_dip.append((i, names.index(n[: -len("dip")] + "pip")))
        self._dip = np.array([d for d, _ in self._pip_of_dip], dtype=int)
        self._pip = np.array([q for _, q in self._pip_of_dip], dtype=int)
        self._target20 = hand.expand(hand.pose("mean"))
        # The DIPs track 2/3 of the measured PIP with a stiff gain (dip_position_gain)
        # so that the coupled pair closes at the PIP's pace despite coupling_slack.
        self._kp = [cfg.position_gain] * len(names)
        for d in self._dip:
            self._kp[d] = cfg.dip_position_gain
        self._kd = [cfg.velocity_gain] * len(names)
        self._com_from_palm = _inv(_link_from_inertial(world.client, self.body))
        self._link_names = {v: k for k, v in bh.link_index.items()}
        self._zero_velocities = [0.0] * len(self.joint_ids)
        self.coupling_error_max = 0.0

    # -- palm -------------------------------------------------------------------
    def palm_pose(self) -> np.ndarray:
        """world_from_palm (4, 4), the palm link frame."""
        return base_pose(self.world.client, self.body, self._com_from_palm)

    def move(self, world_from_palm: np.ndarray) -> None:
        """Set the constraint's target palm pose (the solver pulls the palm there)."""
        t = np.asarray(world_from_palm, dtype=float)
        p.changeConstraint(
            self.constraint,
            jointChildPivot=t[:3, 3].tolist(),
            jointChildFrameOrientation=matrix_to_quat_xyzw(t[:3, :3]).tolist(),
            maxForce=self.world.config.constraint_max_force,
            physicsClientId=self.world.client,
        )

    def teleport(self, world_from_palm: np.ndarray, q: np.ndarray) -> None:
        """Reset palm pose, posture and targets without dynamics."""
        reset_base_pose(self.world.client, self.body, world_from_palm)
        bullet.set_hand_posture(self.hand, self.bh, q)
        self.move(world_from_palm)
        self.set_target(q)

    # -- fingers ------------------------------------------------------------------
    def set_torque_caps(self, caps: np.ndarray | None) -> None:
        """Per-joint torque caps (15,) (N·m) on the configured ones (None: back to
        them); each DIP keeps its own cap. A position target past an obstacle then
        presses with exactly its cap: a torque target, in the position controller."""
        cfg = self.world.config
        names = self.hand.all_joint_names
        base = np.array([torque_cap(n, cfg.torque_caps) for n in names])
        if caps is not None:
            caps = np.asarray(caps, float)
            index = {n: i for i, n in enumerate(self.hand.joint_names)}
            for j, n in enumerate(names):
                if n in index:  # the independent joints; DIPs and fixed ones keep theirs
                    base[j] = min(base[j], caps[index[n]])
        self.forces = base.tolist()

    def set_target(self, q: np.ndarray) -> None:
        """Joint targets (15,) (rad), clipped to the limits; DIPs follow PIPs each step."""
        q15 = self.hand.check_q(q)[0]
        q15 = np.clip(q15, self.hand.lower, self.hand.upper)
        self._target20 = self.hand.expand(q15)

    def joint_positions(self) -> np.ndarray:
        """(20,) measured angles of all joints (rad), in ``hand.all_joint_names`` order."""
        states = p.getJointStates(self.body, self.joint_ids, physicsClientId=self.world.client)
        return np.array([s[0] for s in states])

    def q(self) -> np.ndarray:
        """(15,) measured independent coordinates (rad)."""
        return self.hand.reduce(self.joint_positions())

    def coupling_error(self, q20: np.ndarray | None = None) -> float:
        """max |dip − 2/3 pip| over the four fingers (rad)."""
        q20 = self.joint_positions() if q20 is None else q20
        return float(np.max(np.abs(q20[self._dip] - DIP_RATIO * q20[self._pip])))

    def apply_control(self) -> None:
        q20 = self.joint_positions()
        err = self.coupling_error(q20)
        if not np.isfinite(err):
            raise SimulationError("hand joint state became NaN")
        self.coupling_error_max = max(self.coupling_error_max, err)
        target = self._target20.copy()
        target[self._dip] = DIP_RATIO * q20[self._pip]
        # A linkage, not two motors: the PIP may not run ahead of (or behind) its DIP
        # by more than coupling_slack, so a blocked distal phalanx stops the PIP too.
        slack = self.world.config.coupling_slack
        lead = q20[self._dip] / DIP_RATIO
        target[self._pip] = np.clip(
            target[self._pip], lead - slack / DIP_RATIO, lead + slack / DIP_RATIO
        )
        p.setJointMotorControlArray(
            self.body,
            self.joint_ids,
            p.POSITION_CONTROL,
            targetPositions=target.tolist(),
            targetVelocities=self._zero_velocities,
            forces=self.forces,
            positionGains=self._kp,
            velocityGains=self._kd,
            physicsClientId=self.world.client,
        )


@dataclass(frozen=True)
class Contact:
    """A hand-object contact point (world frame, SI)."""

    link: str
    position: np.ndarray  # (3,) on the object
    normal: np.ndarray  # (3,) from the object toward the hand
    distance: float  # negative = penetration (m)
    normal_force: float  # N


class World:
    """One PyBullet physics client (DIRECT mode) and the bodies in it.

    Parameters
    ----------
    config : engine, actuation and protocol parameters (:class:`SimConfig`).
    gravity : start with gravity on (−z, ``config.gravity``) or off.
    on_connect : called with the client id right after connecting, before any body
        exists (the EGL renderer plugin only draws bodies created after it loads).
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        gravity: bool = False,
        on_connect: Callable[[int], None] | None = None,
    ):
        self.config = config or SimConfig()
        self._gravity_on = bool(gravity)
        self._on_connect = on_connect
        self.client = -1
        self.hands: list[SimHand] = []
        self.objects: list[SimObject] = []
        self.table: int | None = None
        self.time = 0.0

    # -- lifetime -----------------------------------------------------------------
    def __enter__(self) -> World:
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise SimulationError("could not connect to PyBullet in DIRECT mode")
        self._apply_engine_parameters()
        if self._on_connect is not None:
            self._on_connect(self.client)  # before any body: e.g. load a renderer plugin
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.client >= 0:
            with contextlib.suppress(p.error):
                p.disconnect(physicsClientId=self.client)
        self.client = -1

    def _require(self) -> int:
        if self.client < 0:
            raise SimulationError("World is not open; use it as `with World(...) as world:`")
        return self.client

    def _apply_engine_parameters(self) -> None:
        cfg, c = self.config, self._require()
        p.setPhysicsEngineParameter(
            fixedTimeStep=cfg.dt,
            numSolverIterations=cfg.solver_iterations,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            enableConeFriction=1,
            physicsClientId=c,
        )
        self.set_gravity(self._gravity_on)

    def reset(self) -> None:
        """Remove every body and re-apply the engine parameters (resetSimulation clears them)."""
        c = self._require()
        p.resetSimulation(physicsClientId=c)
        self.hands, self.objects, self.table, self.time = [], [], None, 0.0
        self._apply_engine_parameters()

    def set_gravity(self, on: bool) -> None:
        self._gravity_on = bool(on)
        g = -self.config.gravity if on else 0.0
        p.setGravity(0.0, 0.0, g, physicsClientId=self._require())

    @contextlib.contextmanager
    def saved_state(self) -> Iterator[None]:
        """Save bodies, velocities and contact caches; restore them (and time, gravity) on exit.

        PyBullet's saveState does not cover constraint targets or motor targets:
        callers that change them inside the block set them again afterwards.
        """
        c = self._require()
        state = p.saveState(physicsClientId=c)
        time, gravity = self.time, self._gravity_on
        targets = [(h, h._target20.copy(), h.coupling_error_max) for h in self.hands]
        try:
            yield
        finally:
            p.restoreState(stateId=state, physicsClientId=c)
            p.removeState(state, physicsClientId=c)
            self.time = time
            self.set_gravity(gravity)
            for h, target, cmax in targets:
                h._target20 = target
                h.coupling_error_max = cmax

    # -- bodies ---------------------------------------------------------------------
    def add_table(self, height: float = 0.0) -> int:
        """A static plane at z = ``height`` (m), friction 1 (the object carries μ)."""
        c = self._require()
        col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        vis = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[0.4, 0.4, 0.001],
            rgbaColor=[0.75, 0.75, 0.72, 1],
            visualFramePosition=[0, 0, -0.001],
            physicsClientId=c,
        )
        body = p.createMultiBody(
            0.0, col, vis, basePosition=[0, 0, float(height)], physicsClientId=c
        )
        p.changeDynamics(
            body,
            -1,
            lateralFriction=1.0,
            spinningFriction=1.0,  # not 0 like the hand's: see the module docstring
            rollingFriction=1.0,
            restitution=0.0,
            physicsClientId=c,
        )
        self.table = body
        return body

    def add_hand(self, hand: Hand, world_from_palm: np.ndarray, q: np.ndarray) -> SimHand:
        """Load the hand with a floating base held at ``world_from_palm`` by a fixed constraint.

        Every joint's default velocity motor is disabled first; the fingers are then
        position-controlled to ``q`` (15,) with the configured torque caps.
        """
        c, cfg = self._require(), self.config
        t = np.asarray(world_from_palm, dtype=float)
        bh = bullet.load_hand_body(
            hand,
            c,
            t,
            q,
            fixed_base=False,
            self_collision=cfg.self_collision,
            merge_fixed_links=cfg.merge_fixed_links,
        )
        n = p.getNumJoints(bh.body, physicsClientId=c)
        p.setJointMotorControlArray(
            bh.body, list(range(n)), p.VELOCITY_CONTROL, forces=[0.0] * n, physicsClientId=c
        )
        soft = {}
        if cfg.contact_stiffness > 0:
            soft = {
                "contactStiffness": cfg.contact_stiffness,
                "contactDamping": cfg.contact_damping,
            }
        for link in range(-1, n):
            p.changeDynamics(
                bh.body,
                link,
                lateralFriction=1.0,
                spinningFriction=0.0,  # the object carries the pair's value (see top)
                rollingFriction=0.0,
                restitution=0.0,
                physicsClientId=c,
                **soft,
            )
        com_from_palm = _inv(_link_from_inertial(c, bh.body))
        constraint = p.createConstraint(
            bh.body,
            -1,
            -1,
            -1,
            p.JOINT_FIXED,
            [0, 0, 0],
            parentFramePosition=com_from_palm[:3, 3].tolist(),
            childFramePosition=t[:3, 3].tolist(),
            parentFrameOrientation=matrix_to_quat_xyzw(com_from_palm[:3, :3]).tolist(),
            childFrameOrientation=matrix_to_quat_xyzw(t[:3, :3]).tolist(),
            physicsClientId=c,
        )
        sim_hand = SimHand(self, hand, bh, constraint)
        sim_hand.move(t)
        sim_hand.set_target(q)
        self.hands.append(sim_hand)
        return sim_hand

    def add_object(self, obj, world_from_object: np.ndarray, mu: float | None = None) -> SimObject:
        """Create ``obj`` (a GraspObject) as a free body with hand and table friction
        ``mu`` (``config.mu`` overrides it; neither given: DEFAULT_MU)."""
        c, cfg = self._require(), self.config
        body = create_body(obj, c, world_from_object)
        if cfg.mu is not None:
            mu = cfg.mu
        mu = DEFAULT_MU if mu is None else float(mu)
        p.changeDynamics(
            body,
            -1,
            lateralFriction=mu,
            spinningFriction=cfg.torsional_friction or cfg.spinning_friction,
            # Bullet adds the torsional row only with the rolling ones
            rollingFriction=max(cfg.rolling_friction, 1e-6 if cfg.torsional_friction else 0.0),
            restitution=0.0,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=c,
        )
        sim_obj = SimObject(self, obj, body)
        self.objects.append(sim_obj)
        return sim_obj

    # -- stepping -----------------------------------------------------------------
    def step(self, n: int = 1, before_step: Callable[[int], None] | None = None) -> None:
        """Advance ``n`` steps; each step applies hand control, then ``before_step(i)``."""
        c = self._require()
        for i in range(int(n)):
            for h in self.hands:
                h.apply_control()
            if before_step is not None:
                before_step(i)
            p.stepSimulation(physicsClientId=c)
            self.time += self.config.dt

    # -- queries ------------------------------------------------------------------
    def contacts(self, sim_hand: SimHand, sim_obj: SimObject) -> list[Contact]:
        """Current hand-object contact points (after the last step)."""
        c = self._require()
        names = sim_hand._link_names
        pts = p.getContactPoints(sim_hand.body, sim_obj.body, physicsClientId=c)
        return [
            Contact(
                names.get(pt[3], str(pt[3])),
                np.array(pt[6]),
                np.array(pt[7]),
                float(pt[8]),
                float(pt[9]),
            )
            for pt in pts
        ]

    def deepest_contact(self, sim_hand: SimHand, sim_obj: SimObject) -> float:
        """Deepest hand-object penetration (m, ≥ 0) among the current contact points
        (after the last step); :meth:`contacts` without building them (every step)."""
        pts = p.getContactPoints(sim_hand.body, sim_obj.body, physicsClientId=self._require())
        if not pts:
            return 0.0
        return max(0.0, -min(pt[8] for pt in pts))

    def penetration(self, sim_hand: SimHand, sim_obj: SimObject) -> float:
        """Deepest hand-object penetration (m, ≥ 0) of the current poses (no stepping)."""
        c = self._require()
        pts = p.getClosestPoints(sim_hand.body, sim_obj.body, 0.0, physicsClientId=c)
        if not pts:
            return 0.0
        return max(0.0, -min(float(pt[8]) for pt in pts))
