"""Synthetic grasp-motion trials in the HUST layout, made from hand15's own postures.

Every trial moves the hand from a subject's rest posture to the final posture of a
(grasp, object) pair (:mod:`handsim.motion.postures`, the project's closing on the
catalogue object, interpolated at the subject's hand size), with the subject's
posture style added, along a minimum-jerk-like path with per-joint lags, a skewed
velocity profile, an optional reach-to-grasp opening and an occasional overshoot;
angles are read out in the HUST joint set with seed 000's noise. Every distribution
and its source is listed in docs/motion.md; :data:`DISTRIBUTIONS` holds the numbers.

Determinism: subject ``i``'s profile comes from ``default_rng([seed, i])``, the motion
of a trial from ``default_rng([seed, subject, grasp, object index, repetition])`` and
its noise from the same sequence with a trailing 1, so a subset of subjects or grasps
gives the same trials as the full set, and two noise levels give the same motions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import betainc

from handsim.errors import HandsimError
from handsim.hand import load_hand
from handsim.motion.postures import load_table
from handsim.motion.taxonomy import GRASP_IDS, GRASP_OBJECTS, check_grasp_id
from handsim.motion.trials import Trial, from_hand15
from handsim.synergy import santello

#: Hand length of the model (mm) and adult hand lengths (mean, sd) in mm:
#: Pheasant & Haslegrave, *Bodyspace* (3rd ed., 2006), British adults 19–65.
MODEL_HAND_LENGTH_MM = 186.5
DISTRIBUTIONS: dict[str, object] = {
    "hand_length_mm": {"F": (174.0, 9.0), "M": (189.0, 10.0)},
    "hand_scale_clip": (0.85, 1.15),
    # per-subject posture style: N(0, sd) on the first five Santello synergies
    "style_sd": (0.15, 0.12, 0.10, 0.08, 0.06),
    # per-trial variation: N(0, sd) on the same synergies
    "trial_sd": (0.05, 0.05, 0.04, 0.03, 0.03),
    # rest posture: the open pose moved toward q̄ by U(lo, hi) per subject, then
    # N(0, 2°) per joint and trial
    "rest_blend": (0.2, 0.5),
    "rest_jitter_deg": 2.0,
    # reaction time / resting period before the movement starts (s)
    "reaction_subject_s": (0.25, 0.6),  # per-subject mean, uniform
    "reaction_trial_sd_s": 0.08,
    # movement duration (s): per-subject mean U(lo, hi), per-trial × lognormal(0, sd)
    "duration_subject_s": (0.8, 1.6),
    "duration_trial_sigma": 0.15,
    "duration_clip_s": (0.6, 2.0),
    "hold_s": 0.3,  # the grasp is held this long at the end of the trial
    # velocity profile: minimum jerk on a Beta(a, b)-CDF time warp, a, b ~ U(lo, hi)
    "warp_ab": (0.75, 1.35),
    # per-joint lags as a fraction of the duration: per-subject finger lag U(0, hi),
    # plus N(0, sd) per joint and trial, clipped to [0, 0.3]
    "finger_lag_max": 0.12,
    "joint_lag_sd": 0.03,
    # reach-to-grasp opening: amplitude U(0, hi) of (open - rest) per subject,
    # peaking at 40 % of the movement (Jeannerod 1984: max aperture at ~60–70 % of the
    # reach; the fingers' own movement starts later)
    "opening_max": 0.25,
    # overshoot: probability per trial, amplitude U(lo, hi) of the travel
    "overshoot_p": 0.25,
    "overshoot_amp": (0.03, 0.10),
}


@dataclass(frozen=True)
class SubjectProfile:
    subject: int
    sex: str
    hand_length_mm: float
    hand_scale: float
    style_z: np.ndarray  # (5,) synergy offset of the final postures
    rest: np.ndarray  # (15,) rest posture (rad)
    reaction_s: float
    duration_s: float
    finger_lag: np.ndarray  # (5,) thumb, index, middle, ring, little (fraction of D)
    opening: float


@dataclass(frozen=True)
class Motion:
    """One trial's clean movement in hand15 coordinates, before the HUST read-out and
    the noise (what :meth:`TrajectoryGenerator.subject_motions` returns).

    object_index : the object's place (0..2) in the grasp's :data:`GRASP_OBJECTS` list.
    time : (T,) s; q : (T, 15) rad, ``Hand.joint_names`` order (finger abductions too,
    which the HUST set does not measure); onset_s, end_s : the movement's start and end.
    """

    subject: int
    sex: str
    grasp_id: int
    object: str
    object_index: int
    repetition: int
    time: np.ndarray
    q: np.ndarray
    onset_s: float
    end_s: float


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Flash & Hogan (1985) minimum-jerk position profile on tau in [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)


class TrajectoryGenerator:
    """Synthetic HUST-layout dataset.

    Parameters
    ----------
    n_subjects : subjects 1..n (odd numbers female, even male: 15 + 15 for 30).
    grasps : Feix grasp numbers to generate (default all 33).
    objects_per_grasp : 1..3 objects of each grasp's list (:data:`GRASP_OBJECTS`).
    repetitions : repetitions per (grasp, object).
    rate_hz : sampling rate (HUST's CyberGlove: ~100 Hz).
    noise : "uniform" (seed 000 eq. 12: U(−noise_deg, noise_deg) per joint and frame)
        or "gaussian" (N(0, noise_deg²/3): the same variance).
    noise_deg : noise amplitude (deg); 5 as seed 000.
    seed : base seed.
    pairs : (grasp, object) pairs to generate instead of ``grasps`` × their objects
        (``grasps`` and ``objects_per_grasp`` are then ignored); the i-th pair takes
        object index 3 + i in the trial's seed sequence, so its motions differ from
        the default pairs'.
    table : the final-posture CSV (the format of
        :func:`handsim.motion.postures.build_table`) to read; None: the shipped one.
    """

    def __init__(
        self,
        *,
        n_subjects: int = 30,
        grasps: Sequence[int] | None = None,
        objects_per_grasp: int = 3,
        repetitions: int = 3,
        rate_hz: float = 100.0,
        noise: str = "uniform",
        noise_deg: float = 5.0,
        seed: int = 0,
        pairs: Sequence[tuple[int, str]] | None = None,
        table: str | None = None,
    ):
        self.n_subjects = n_subjects
        self.grasps = grasps
        self.objects_per_grasp = objects_per_grasp
        self.repetitions = repetitions
        self.rate_hz = rate_hz
        self.noise = noise
        self.noise_deg = noise_deg
        self.seed = seed
        self.pairs = pairs
        self.table = table

    def get_params(self) -> dict:
        return {
            "n_subjects": self.n_subjects,
            "grasps": None if self.grasps is None else list(self.grasps),
            "objects_per_grasp": self.objects_per_grasp,
            "repetitions": self.repetitions,
            "rate_hz": self.rate_hz,
            "noise": self.noise,
            "noise_deg": self.noise_deg,
            "seed": self.seed,
            "pairs": None if self.pairs is None else [[int(g), str(o)] for g, o in self.pairs],
            "table": self.table,
        }

    def _validate(self) -> tuple[int, ...]:
        if not isinstance(self.n_subjects, int | np.integer) or self.n_subjects < 1:
            raise HandsimError(f"n_subjects must be an integer >= 1, got {self.n_subjects!r}")
        if self.objects_per_grasp not in (1, 2, 3):
            raise HandsimError(f"objects_per_grasp must be 1, 2 or 3, got {self.objects_per_grasp}")
        if not isinstance(self.repetitions, int | np.integer) or self.repetitions < 1:
            raise HandsimError(f"repetitions must be an integer >= 1, got {self.repetitions!r}")
        if not 10.0 <= self.rate_hz <= 1000.0:
            raise HandsimError(f"rate_hz must be within 10..1000 Hz, got {self.rate_hz}")
        if self.noise not in ("uniform", "gaussian"):
            raise HandsimError(f"noise must be 'uniform' or 'gaussian', got {self.noise!r}")
        if not 0.0 <= self.noise_deg <= 30.0:
            raise HandsimError(f"noise_deg must be within 0..30, got {self.noise_deg}")
        grasps = GRASP_IDS if self.grasps is None else tuple(self.grasps)
        if not grasps:
            raise HandsimError("grasps must name at least one Feix grasp")
        return tuple(check_grasp_id(g, "grasps") for g in grasps)

    # ------------------------------------------------------------------ subjects
    def subject(self, i: int) -> SubjectProfile:
        d = DISTRIBUTIONS
        hand = load_hand("hand15")
        rng = np.random.default_rng([self.seed, i])
        sex = "F" if i % 2 == 1 else "M"
        mean, sd = d["hand_length_mm"][sex]
        length = float(rng.normal(mean, sd))
        scale = float(np.clip(length / MODEL_HAND_LENGTH_MM, *d["hand_scale_clip"]))
        style = rng.normal(0.0, d["style_sd"])
        blend = rng.uniform(*d["rest_blend"])
        rest = (1 - blend) * hand.pose("open") + blend * hand.pose("mean")
        return SubjectProfile(
            subject=i,
            sex=sex,
            hand_length_mm=length,
            hand_scale=scale,
            style_z=style,
            rest=rest,
            reaction_s=float(rng.uniform(*d["reaction_subject_s"])),
            duration_s=float(rng.uniform(*d["duration_subject_s"])),
            finger_lag=rng.uniform(0.0, d["finger_lag_max"], size=5),
            opening=float(rng.uniform(0.0, d["opening_max"])),
        )

    # ------------------------------------------------------------------ trials
    def generate(self) -> list[Trial]:
        """All trials, subject by subject, grasp by grasp."""
        grasps = self._validate()
        out = []
        for i in range(1, self.n_subjects + 1):
            out.extend(self.subject_trials(i, grasps))
        return out

    def subject_trials(self, i: int, grasps: Sequence[int] | None = None) -> list[Trial]:
        """Subject ``i``'s trials: each :meth:`subject_motions` movement read out in the
        HUST joint set with the noise."""
        return [self._readout(m) for m in self.subject_motions(i, grasps)]

    def motions(self) -> list[Motion]:
        """Every trial's clean movement in hand15 coordinates, subject by subject."""
        grasps = self._validate()
        out = []
        for i in range(1, self.n_subjects + 1):
            out.extend(self.subject_motions(i, grasps))
        return out

    def subject_motions(self, i: int, grasps: Sequence[int] | None = None) -> list[Motion]:
        """Subject ``i``'s movements in hand15 coordinates (no read-out, no noise): the
        same motions :meth:`subject_trials` reads out."""
        grasps = self._validate() if grasps is None else grasps
        hand = load_hand("hand15")
        basis = santello(hand=hand).truncate(5)
        table = load_table(self.table)
        prof = self.subject(i)
        finger_of = np.array([_finger_index(n) for n in hand.joint_names])
        out = []
        for g, k, obj in self._pairs(grasps):
            q_final0 = table.posture(g, obj, prof.hand_scale)
            for rep in range(1, self.repetitions + 1):
                out.append(self._motion(hand, basis, prof, finger_of, g, k, obj, rep, q_final0))
        return out

    def _pairs(self, grasps: Sequence[int]) -> list[tuple[int, int, str]]:
        """(grasp, object index, object) of every movement kind generated."""
        if self.pairs is not None:
            return [
                (check_grasp_id(g, "pairs"), 3 + i, str(o)) for i, (g, o) in enumerate(self.pairs)
            ]
        return [
            (g, k, obj)
            for g in grasps
            for k, obj in enumerate(GRASP_OBJECTS[g][: self.objects_per_grasp])
        ]

    def _motion(self, hand, basis, prof, finger_of, g, k, obj, rep, q_final0) -> Motion:
        d = DISTRIBUTIONS
        rng = np.random.default_rng([self.seed, prof.subject, g, k, rep])
        z = prof.style_z + rng.normal(0.0, d["trial_sd"])
        q_final = np.clip(q_final0 + basis.S @ z, hand.lower, hand.upper)
        rest = prof.rest + rng.normal(0.0, np.radians(d["rest_jitter_deg"]), size=15)
        rest = np.clip(rest, hand.lower, hand.upper)
        onset = max(0.1, prof.reaction_s + rng.normal(0.0, d["reaction_trial_sd_s"]))
        dur = prof.duration_s * float(np.exp(rng.normal(0.0, d["duration_trial_sigma"])))
        dur = float(np.clip(dur, *d["duration_clip_s"]))
        n = int(np.ceil((onset + dur + d["hold_s"]) * self.rate_hz)) + 1
        t = np.arange(n) / self.rate_hz
        a, b = rng.uniform(*d["warp_ab"], size=2)
        lag = prof.finger_lag[finger_of] + rng.normal(0.0, d["joint_lag_sd"], size=15)
        lag = np.clip(lag, 0.0, 0.3)
        u = (t - onset) / dur  # movement phase, (n,)
        tau = np.clip((u[:, None] - lag[None, :]) / (1.0 - lag[None, :]), 0.0, 1.0)
        s = minimum_jerk(betainc(a, b, tau))
        travel = q_final - rest
        q = rest + s * travel
        # reach-to-grasp opening toward the open pose, peaking at 40 % of the movement
        up = np.clip(u, 0.0, 1.0)[:, None]
        bump = np.where(
            up < 0.4, np.sin(0.5 * np.pi * up / 0.4), np.cos(0.5 * np.pi * (up - 0.4) / 0.6)
        )
        q = q + prof.opening * (bump**2) * (hand.pose("open") - rest)
        if rng.uniform() < d["overshoot_p"]:
            amp = rng.uniform(*d["overshoot_amp"])
            late = np.clip((tau - 0.75) / 0.25, 0.0, 1.0)
            q = q + amp * np.sin(np.pi * late) * travel
        q = np.clip(q, hand.lower, hand.upper)
        return Motion(
            subject=prof.subject,
            sex=prof.sex,
            grasp_id=g,
            object=obj,
            object_index=k,
            repetition=rep,
            time=t,
            q=q,
            onset_s=float(onset),
            end_s=float(onset + dur),
        )

    def _readout(self, m: Motion) -> Trial:
        """The movement in the HUST joint set plus seed 000's glove noise."""
        angles = from_hand15(m.q)
        noise_rng = np.random.default_rng(
            [self.seed, m.subject, m.grasp_id, m.object_index, m.repetition, 1]
        )
        amp = np.radians(self.noise_deg)
        if self.noise == "uniform":
            angles = angles + noise_rng.uniform(-amp, amp, size=angles.shape)
        else:
            angles = angles + noise_rng.normal(0.0, amp / np.sqrt(3.0), size=angles.shape)
        return Trial(
            subject=m.subject,
            sex=m.sex,
            grasp_id=m.grasp_id,
            object=m.object,
            repetition=m.repetition,
            time=m.time,
            angles=angles,
            onset_s=m.onset_s,
            end_s=m.end_s,
        )


def _finger_index(joint: str) -> int:
    return ("thumb", "index", "middle", "ring", "little").index(joint.split("_")[0])
