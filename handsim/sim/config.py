"""Simulation parameters: one frozen dataclass, every default documented.

All values are SI (s, m, kg, N, N·m, rad); the few thresholds quoted in mm or
degrees say so in their names. See docs/simulation.md for why each default was
chosen.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType

from handsim.config import GRAVITY
from handsim.errors import HandsimError

#: Torque cap (N·m) per joint class, matched to the joint name's suffix/prefix.
#: A phalanx of ~40 mm with a 0.4 N·m cap presses ~5-10 N at its pad: a firm
#: human-like grip on a 0.1-0.5 kg object, far below PyBullet's default 100000.
DEFAULT_TORQUE_CAPS = MappingProxyType(
    {
        "thumb_1": 0.8,
        "thumb_2": 0.8,
        "thumb_3": 0.6,
        "thumb_4": 0.4,
        "abd": 0.3,
        "mcp": 0.6,
        "pip": 0.4,
        "dip": 0.3,
    }
)


def torque_cap(joint: str, caps=DEFAULT_TORQUE_CAPS) -> float:
    """The cap (N·m) for a joint name: an exact key first, then its ``_suffix``."""
    if joint in caps:
        return float(caps[joint])
    suffix = joint.rsplit("_", 1)[-1]
    if suffix in caps:
        return float(caps[suffix])
    raise HandsimError(f"torque_caps has no entry for joint {joint!r} (keys {sorted(caps)})")


@dataclass(frozen=True)
class SimConfig:
    """Engine, actuation and protocol parameters.

    Engine
    ------
    dt : time step (s), 1/240 (PyBullet's default, the rate its contact ERP is tuned for).
    solver_iterations : constraint solver iterations per step, 400. The verdict depends
        on iterations per simulated second, not on the step, and at 100 it had not
        converged: 43 of the 230 shared grasps held, 94 at 400, 103 at 800 and 105 at
        1600, every change from fail to hold (benchmarks/bench_convergence.py,
        docs/simulation.md). 800 is converged (99.1 % agreement with 1600); 400 costs
        half as much and differs from 1600 on 11 of the 230, each a fail that holds at 1600.
    mu : tangential (lateral) friction of hand-object and table-object contacts; None
        (default) uses the grasp's own ``Grasp.mu``, the μ it was planned and scored
        with; a number overrides it (for studies of friction).
    spinning_friction : torsional friction coefficient (m), small: a soft-finger-like
        resistance to spinning about the contact normal.
    rolling_friction : rolling resistance (m), 0.
    gravity : magnitude (m/s²) along −z of the world where a protocol turns it on.

    Hand
    ----
    constraint_max_force : maxForce (N) of the JOINT_FIXED constraint holding the
        floating palm; ~100× the hand's weight (0.47 kg · g ≈ 4.6 N).
    torque_caps : per-joint caps (N·m), see :data:`DEFAULT_TORQUE_CAPS`.
    position_gain, velocity_gain : PyBullet POSITION_CONTROL gains (Kp, Kd). Kp = 1
        makes a free finger track the closing motion (0.35 s from open to power) with
        no lag; with 0.3 the PIPs were still 1.2 rad short at the end of closing, so
        the MCPs met the object first and pushed it away before the fingers wrapped.
    dip_position_gain : Kp of the DIPs, which track 2/3 · measured PIP each step.
    self_collision : collide the hand's links with each other (parents excluded).
    merge_fixed_links : fold the massless keypoint/fingertip frames into their parent
        links when loading (12 fewer links; steps 25-35 % faster in contact, see
        benchmarks/bench_sim.py). On by default since hand-object spinning and rolling
        friction were corrected (handsim.sim.world); the reference power grasp holds
        either way.
    contact_stiffness, contact_damping : optional compliant hand contacts (N/m,
        N·s/m) on every hand link; 0 (default) keeps PyBullet's rigid contacts (a
        3e4 N/m pad spring was tried and held the test grasps worse).
    coupling_slack : how far (rad, in DIP terms) a PIP target may lead the measured
        DIP: each step the DIP target is 2/3 of the measured PIP, and the PIP target
        is kept within ±slack/(2/3) of 3/2 · measured DIP. The slack bounds the PIP's
        speed (a position motor's speed is proportional to its error): 0.05 lets the
        pair follow the closing motion while the coupling error stays ≈ 0.02 rad.
        (A JOINT_GEAR was tried and rejected: its axis convention depends on the link
        frames and it coupled the index and middle fingers with the wrong sign.)

    Execution
    ---------
    pregrasp_backoff : when a grasp has no pre-grasp pose, start this far (m) behind
        the planned palm along the palm normal (+z of the palm frame).
    approach_time, close_time, squeeze_time, settle_time : durations (s) of moving
        to the planned pose, closing the fingers to the planned q, ramping the
        squeeze in, and letting the grip settle.
    grip : how the closed hand holds the object (:func:`handsim.sim.execute.grip_targets`).
        ``"press"`` (strict, default): the joints the planned contact forces load
        (τ = Jᵀ f) aim ``squeeze_rad`` (0.05 rad) past the planned q in τ's direction
        and press with their configured caps; the other joints hold their posture.
        The fingers press where the plan put them instead of sweeping on.
        ``"squeeze"`` (lenient): the targets move ``squeeze_rad`` (0.3 rad there)
        along the first synergy; every blocked joint presses at its cap and the free
        ones sweep on, which pushes the object (20–90° on the quick bench's synergy
        grasps, docs/simulation.md). ``"force"``: as ``"press"`` with each loaded
        joint's cap set to its |τ| for ``grip_safety`` times the grasp's minimum grip
        force; measured, a joint capped at its planned torque yields to a 1 g push.
    grip_safety : the planned grip force's multiple of the minimum grip force.
    squeeze_rad : how far past the planned q the grip's targets go (rad, at the joint
        that moves most).
    pose_noise_m, pose_noise_rad : std of a random perturbation of the planned
        palm pose drawn from ``seed`` (0 by default: validation is deterministic).

    Protocols
    ---------
    reference : what the object's motion is measured from. ``"planned"`` (strict,
        default): the planned object pose relative to the palm, so that what
        closing and the grip do to the object counts; ``"closed"`` (lenient): the
        pose after closing and squeezing.
    max_run_penetration_mm : the deepest hand-object penetration allowed during the
        run (PyBullet's contact depth); deeper fails the grasp (strict 5 mm; the
        lenient protocol has no bound).
    torsional_friction : torsional (spinning) friction coefficient of hand-object
        contacts (m): 0 by default (hard fingers, as the analysis), DexGraspBench's
        0.02 in its preset. Bullet adds the torsional row only with the rolling ones,
        so a value > 0 also sets rolling friction to 1e-6 m.
    early_exit : stop as soon as the verdict is known (default): at the first push that
        fails (the later ones are not simulated, nor reported) and when the penetration
        bound is exceeded (while closing: no push runs); these cannot change a verdict.
        With ``settled_window > 0`` also at the end of a push whose object has settled
        (below). False simulates every push in full (the ``"reference"`` preset).
    settled_window, settled_mm, settled_deg : a push ends early when over the last
        ``settled_window`` seconds the object moved less than ``settled_mm`` and
        ``settled_deg`` in the palm frame and that drift, continued to the end of the
        push, stays short of both thresholds. Off (``settled_window = 0``) by default:
        with 0.25 s, 0.1 mm, 0.1° it changed 1 of 230 verdicts (an object crept and
        then slipped) and ended almost no push of a held grasp (docs/simulation.md).
    disturb_time : duration (s) of each of the six 1-g disturbances.
    disturb_accel : acceleration (m/s²) of each disturbance (one g).
    max_displacement_mm, max_rotation_deg : success thresholds of ``disturb``.
    max_planned_penetration_mm : a grasp whose planned pose penetrates the object
        deeper fails without simulation.
    lift_height, lift_time, hold_time : ``lift`` raises the palm by lift_height (m) in
        lift_time (s) and holds for hold_time (s).
    shake_amplitude, shake_period, shake_cycles : then shakes ±amplitude (m) along
        world x and y, shake_cycles cycles of shake_period (s) each.
    max_lift_drift_mm : success threshold of ``lift`` (object drift in the palm frame).
    """

    dt: float = 1.0 / 240.0
    solver_iterations: int = 400
    mu: float | None = None
    spinning_friction: float = 0.002
    rolling_friction: float = 0.0
    gravity: float = GRAVITY

    constraint_max_force: float = 500.0
    torque_caps: MappingProxyType = field(default_factory=lambda: DEFAULT_TORQUE_CAPS)
    position_gain: float = 1.0
    dip_position_gain: float = 1.0
    velocity_gain: float = 1.0
    self_collision: bool = True
    merge_fixed_links: bool = True
    coupling_slack: float = 0.05
    contact_stiffness: float = 0.0
    contact_damping: float = 100.0

    pregrasp_backoff: float = 0.06
    approach_time: float = 0.25
    close_time: float = 0.35
    squeeze_time: float = 0.15
    settle_time: float = 0.1
    grip: str = "press"
    grip_safety: float = 2.0
    squeeze_rad: float = 0.05
    pose_noise_m: float = 0.0
    pose_noise_rad: float = 0.0

    reference: str = "planned"
    max_run_penetration_mm: float = 5.0
    torsional_friction: float = 0.0
    early_exit: bool = True
    settled_window: float = 0.0
    settled_mm: float = 0.1
    settled_deg: float = 0.1
    disturb_time: float = 2.0
    disturb_accel: float = GRAVITY
    max_displacement_mm: float = 50.0
    max_rotation_deg: float = 15.0
    max_planned_penetration_mm: float = 10.0

    lift_height: float = 0.15
    lift_time: float = 1.0
    hold_time: float = 1.0
    shake_amplitude: float = 0.02
    shake_period: float = 0.5
    shake_cycles: int = 1
    max_lift_drift_mm: float = 20.0

    def __post_init__(self) -> None:
        positive = ("dt", "gravity", "constraint_max_force", "close_time", "disturb_time")
        for name in positive:
            value = getattr(self, name)
            if not value > 0:
                raise HandsimError(f"{name} must be > 0, got {value!r}")
        if self.mu is not None and not self.mu >= 0:
            raise HandsimError(f"mu must be >= 0 or None, got {self.mu!r}")
        nonneg = (
            "spinning_friction",
            "rolling_friction",
            "approach_time",
            "squeeze_time",
            "settle_time",
            "squeeze_rad",
            "pose_noise_m",
            "pose_noise_rad",
            "pregrasp_backoff",
            "lift_time",
            "hold_time",
            "shake_amplitude",
            "grip_safety",
            "max_run_penetration_mm",
            "torsional_friction",
            "settled_window",
            "settled_mm",
            "settled_deg",
        )
        for name in nonneg:
            value = getattr(self, name)
            if not value >= 0:
                raise HandsimError(f"{name} must be >= 0, got {value!r}")
        if self.grip not in GRIPS:
            raise HandsimError(f"grip must be one of {list(GRIPS)}, got {self.grip!r}")
        if self.reference not in ("planned", "closed"):
            raise HandsimError(f"reference must be 'planned' or 'closed', got {self.reference!r}")
        if not (isinstance(self.solver_iterations, int) and self.solver_iterations >= 1):
            raise HandsimError(
                f"solver_iterations must be a positive integer, got {self.solver_iterations!r}"
            )
        for key, value in dict(self.torque_caps).items():
            if not 0 < float(value) <= 10.0:
                raise HandsimError(f"torque_caps[{key!r}] must be in (0, 10] N·m, got {value!r}")
        object.__setattr__(self, "torque_caps", MappingProxyType(dict(self.torque_caps)))

    @classmethod
    def preset(cls, name: str) -> SimConfig:
        """A named protocol setting: ``"strict"`` (the defaults), ``"lenient"`` (the
        earlier verdict: motion from the closed state, 1 s pushes, a 0.3 rad squeeze
        along the first synergy, no bound on the penetration during the run),
        ``"dexgraspbench"`` (strict with DexGraspBench's parameters: μ 0.6, torsional
        friction 0.02, 2 s pushes, 5 cm / 15°)."""
        if name not in PRESETS:
            raise HandsimError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
        return cls(**PRESETS[name])

    def replace(self, **changes) -> SimConfig:
        """A copy with some fields changed (names checked)."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise HandsimError(f"unknown SimConfig fields {unknown}; known: {sorted(known)}")
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """Every field (the manifest's record of the simulator's parameters)."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict, where: str = "sim") -> SimConfig:
        """A SimConfig from some of its fields (e.g. a bench config's ``sim`` table),
        on top of ``preset`` when the table names one (default "strict")."""
        data = dict(data)
        try:
            return cls.preset(data.pop("preset", "strict")).replace(**data)
        except HandsimError as exc:
            raise HandsimError(f"{where}: {exc}") from None
        except TypeError as exc:
            raise HandsimError(f"{where}: {exc}") from None

    def steps(self, seconds: float) -> int:
        """Number of steps covering ``seconds`` (at least one for a positive duration)."""
        n = round(seconds / self.dt)
        return max(n, 1) if seconds > 0 else 0


def _plain(value):
    return dict(value) if isinstance(value, MappingProxyType) else value


#: The grips of :attr:`SimConfig.grip`.
GRIPS = ("press", "squeeze", "force")

#: The named protocol settings of :meth:`SimConfig.preset` (fields that differ).
PRESETS: dict[str, dict] = {
    "strict": {},
    "lenient": {
        "reference": "closed",
        "disturb_time": 1.0,
        "grip": "squeeze",
        "squeeze_rad": 0.3,
        "max_run_penetration_mm": float("inf"),
    },
    "dexgraspbench": {"mu": 0.6, "torsional_friction": 0.02, "disturb_time": 2.0},
    # the strict verdict without the early exit: every push simulated in full
    "reference": {"early_exit": False},
}
