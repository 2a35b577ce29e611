"""Perturbed executions of a grasp: how often it holds when the palm is slightly off.

One :func:`handsim.sim.validate.validate` call is deterministic: the planned palm pose
exactly, seed 0. A planner that picks grasps with that verdict
(:class:`handsim.pipeline.PhysicsRanked`) selects on whatever that one execution
happened to do, and grading it with the same verdict scores its own selection. So the
bench also grades each trial's top grasp on perturbed executions, and selection and
grading draw their perturbations from two disjoint seed ranges:

* **selection** (physics in the loop): :func:`selection_seeds`, in [1, 2³¹);
* **grading** (the bench's held-out columns, ``handsim simulate --perturbed``):
  :func:`grading_seeds`, in [2³¹, 2³²).

Each seed is a hash of a purpose tag, a key (the object spec, the same for every
planner, so planners are compared on the same perturbations), the trial or plan seed
and the run's index: the draws differ from object to object and from seed to seed. (A
fixed set of seeds for every object would give every grasp the same few palm offsets;
measured on the shared planned set, three such offsets decided most verdicts: of the 43
grasps that hold at the planned pose, 1 held all three runs with one set of three
offsets and 25 with another, at the same 1 mm / 1° noise.)

A perturbed execution moves the palm (and its pre-grasp and approach with it) by a
random rigid motion in the palm frame: translation with std :data:`POSE_NOISE_M`
(1 mm) and a rotation vector with std :data:`POSE_NOISE_RAD` (1°) per axis
(``SimConfig.pose_noise_m``, ``pose_noise_rad``). 1 mm is the tolerance the planners
certify penetration to (handsim.penetration), so a grasp certified to it should
survive an execution error of that size. The finger posture is the planned one; the
object's motion is measured from its planned pose relative to the *perturbed* palm, so
the perturbation itself is not counted as slip.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence

from handsim.errors import HandsimError
from handsim.sim.config import SimConfig
from handsim.sim.result import SimResult

#: Std (m) per axis of the palm translation of a perturbed execution.
POSE_NOISE_M = 0.001
#: Std (rad) per axis of the palm rotation vector of a perturbed execution (1°).
POSE_NOISE_RAD = math.radians(1.0)
#: The first grading seed; selection seeds lie in [1, GRADING_SEED_BASE).
GRADING_SEED_BASE = 2**31
#: The most perturbed executions one call may ask for.
MAX_RUNS = 100


def _count(name: str, n) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise HandsimError(f"{name} must be a non-negative integer, got {n!r}")
    return n


def check_runs(n) -> int:
    """``n`` as a number of perturbed executions (0 … :data:`MAX_RUNS`), or a clear error."""
    n = _count("perturbed executions", n)
    if n > MAX_RUNS:
        raise HandsimError(f"at most {MAX_RUNS} perturbed executions, got {n}")
    return n


def _hashed(tag: str, key: str, seed: int, n: int) -> list[int]:
    """``n`` integers in [0, 2³¹ − 1) from (tag, key, seed, index): SHA-256, stable
    across processes and machines."""
    n = check_runs(n)
    seed = _count("seed", seed)
    out = []
    for i in range(n):
        digest = hashlib.sha256(f"{tag}|{key}|{seed}|{i}".encode()).digest()
        out.append(int.from_bytes(digest[:8], "little") % (GRADING_SEED_BASE - 1))
    return out


def selection_seeds(key: str, seed: int, n: int) -> tuple[int, ...]:
    """The seeds, in [1, 2³¹), of ``n`` perturbed executions a planner may select with
    when planning ``key`` (the object spec) with ``seed``."""
    return tuple(1 + h for h in _hashed("select", key, seed, n))


def grading_seeds(key: str, seed: int, n: int) -> tuple[int, ...]:
    """The seeds, in [2³¹, 2³²), of ``n`` held-out executions grading a trial of
    ``key`` (the object spec) and ``seed``: never a selection seed."""
    return tuple(GRADING_SEED_BASE + h for h in _hashed("grade", key, seed, n))


def perturbed_config(
    config: SimConfig | None,
    pose_noise_m: float = POSE_NOISE_M,
    pose_noise_rad: float = POSE_NOISE_RAD,
) -> SimConfig:
    """``config`` (default: SimConfig()) with the palm pose noise of a perturbed run."""
    return (config or SimConfig()).replace(pose_noise_m=pose_noise_m, pose_noise_rad=pose_noise_rad)


def perturbed_verdicts(
    hand,
    obj,
    grasp,
    seeds: Sequence[int],
    protocol: str = "disturb",
    config: SimConfig | None = None,
    pose_noise_m: float = POSE_NOISE_M,
    pose_noise_rad: float = POSE_NOISE_RAD,
) -> list[SimResult]:
    """One :func:`~handsim.sim.validate.validate` per seed, the palm perturbed by that
    seed's draw (``pose_noise_m``, ``pose_noise_rad``: std per axis)."""
    from handsim.sim.validate import validate

    cfg = perturbed_config(config, pose_noise_m, pose_noise_rad)
    return [validate(hand, obj, grasp, protocol=protocol, seed=s, config=cfg) for s in seeds]


def hold_rate(results: Sequence[SimResult]) -> float:
    """The fraction of ``results`` that held (NaN for none)."""
    if not results:
        return math.nan
    return sum(bool(r.success) for r in results) / len(results)
