"""Grasp-type classification data: the seed's groups, frames and labels, splits, and the
checks every frame passes before a model sees it.

Seed 001 (Liu et al., Sensors 22 (2022) 831, §3) classifies single frames of 16 joint
angles. A trial's frames from its movement onset to its end are its examples: the
resting frames before the movement carry no grasp (the seed's Table 2 sample starts
with the joints already moving). The onset is the trial's own ``onset_s`` when known
(synthetic data) and otherwise detected (:func:`movement_onset`). Consecutive frames at
100 Hz differ by little more than the glove noise, so frames are taken every
``stride``-th (default 5: 20 Hz) for training and frame-level testing; the trial-level
predictions use every frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsim.errors import HandsimError
from handsim.motion.loaders import read_trials
from handsim.motion.synth import TrajectoryGenerator
from handsim.motion.taxonomy import GRASP_IDS, GRASP_NAMES
from handsim.motion.trials import HUST_JOINTS, HUST_RANGE_DEG, Trial

N_JOINTS = len(HUST_JOINTS)

#: Seed 001 §2-3: the three groups of three grasp types (Feix numbers). "Palmar" is
#: Feix 30 (the seed's word; Feix 9, "Palmar Pinch", is another type).
SEED_GROUPS: dict[str, tuple[int, ...]] = {
    "group 1": (1, 10, 11),  # large diameter, power disk, power sphere: 94 %
    "group 2": (2, 16, 30),  # small diameter, lateral, palmar: 89 %
    "group 3": (1, 18, 22),  # large diameter, extension type, parallel extension: 43 %
}
#: The seed's Table 3 accuracies (%), the targets of groups 1 and 2.
SEED_ACCURACY_PCT = {"group 1": 94.0, "group 2": 89.0, "group 3": 43.0}
ALL_TYPES = "all 33"

#: Built-in dataset names: the synthetic set of docs/motion.md (30 subjects, seed 0).
BUILTIN = {"synthetic": {"n_subjects": 30, "seed": 0}}

#: Plausible range of each joint (rad): :data:`HUST_RANGE_DEG` (AAOS ranges widened
#: by 30°), the same the readers check files against.
RANGE_RAD = np.radians(np.array([HUST_RANGE_DEG[j] for j in HUST_JOINTS]))


def check_frames(frames, name: str = "frames") -> np.ndarray:
    """(n, 16) joint angles (rad) as a float array, or HandsimError.

    Refused, never predicted: another joint count than the 16 of the HUST set, NaN or
    infinite values, and angles outside the joints' plausible ranges — which is what
    degrees passed as radians look like (a 60° flexion read as 60 rad). One frame (16,)
    is accepted as (1, 16).
    """
    try:
        a = np.asarray(frames, dtype=float)
    except (TypeError, ValueError):
        raise HandsimError(f"{name} must be an (n, 16) array of joint angles (rad)") from None
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != N_JOINTS:
        raise HandsimError(
            f"{name} must be (n, {N_JOINTS}) joint angles (rad) in the HUST order "
            f"{', '.join(HUST_JOINTS)}; got shape {np.shape(frames)}"
        )
    if a.shape[0] == 0:
        raise HandsimError(f"{name} must hold at least one frame, got none")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        r, c = (int(v) for v in bad[0])
        raise HandsimError(
            f"{name}[{r}, {c}] ({HUST_JOINTS[c]}) must be a finite angle (rad), got {a[r, c]}"
        )
    out = (a < RANGE_RAD[:, 0]) | (a > RANGE_RAD[:, 1])
    if out.any():
        r, c = (int(v) for v in np.argwhere(out)[0])
        lo, hi = RANGE_RAD[c]
        hint = (
            "; the values look like degrees, radians expected (np.radians)"
            if np.abs(a).max() > 2 * np.pi
            else ""
        )
        raise HandsimError(
            f"{name}[{r}, {c}] ({HUST_JOINTS[c]}) = {a[r, c]:.3f} rad is outside the "
            f"plausible range [{lo:.2f}, {hi:.2f}] rad{hint}"
        )
    return a


def check_types(types: Sequence[int], name: str = "types") -> tuple[int, ...]:
    out = tuple(int(t) for t in types)
    bad = [t for t in out if t not in GRASP_NAMES]
    if len(out) < 2 or bad or len(set(out)) != len(out):
        raise HandsimError(
            f"{name} must be at least two distinct Feix grasp numbers 1..33, got {list(types)}"
        )
    return out


def load_dataset(name_or_path: str | Path, subjects: int | None = None) -> list[Trial]:
    """Trials of a built-in dataset (``"synthetic"``), a dataset folder (its
    ``trials.npz``) or a trials file (``.npz`` / HUST ``.csv``).

    ``subjects``: keep the first N subjects (a built-in set is generated only for them).
    """
    if subjects is not None and (not isinstance(subjects, int) or subjects < 2):
        raise HandsimError(f"subjects must be an integer >= 2, got {subjects!r}")
    text = str(name_or_path)
    if text in BUILTIN:
        params = dict(BUILTIN[text])
        if subjects is not None:
            params["n_subjects"] = min(subjects, params["n_subjects"])
        return TrajectoryGenerator(**params).generate()
    path = Path(text)
    if not path.exists():
        raise HandsimError(
            f"dataset must be a built-in name ({', '.join(BUILTIN)}), a dataset folder or a "
            f"trials file; {text!r} is none of them"
        )
    trials = read_trials(path / "trials.npz" if path.is_dir() else path)
    if subjects is not None:
        keep = set(sorted({t.subject for t in trials})[:subjects])
        trials = [t for t in trials if t.subject in keep]
    return trials


def movement_onset(trial: Trial, threshold_deg: float = 8.0, baseline: int = 10) -> int:
    """First frame of the movement: ``trial.onset_s`` when known, else the first frame
    whose largest joint departure from the mean of the first ``baseline`` frames
    exceeds ``threshold_deg`` (0 when none does)."""
    if np.isfinite(trial.onset_s):
        return int(np.searchsorted(trial.time, trial.onset_s))
    rest = trial.angles[:baseline].mean(axis=0)
    moved = np.abs(trial.angles - rest).max(axis=1) > np.radians(threshold_deg)
    return int(np.argmax(moved)) if moved.any() else 0


def motion_frames(trial: Trial, fraction: float = 1.0) -> np.ndarray:
    """(m, 16) the trial's frames from its movement onset, the first ``fraction`` of
    them (at least one)."""
    if not 0.0 < fraction <= 1.0:
        raise HandsimError(f"fraction must be within (0, 1], got {fraction}")
    a = trial.angles[movement_onset(trial) :]
    return a[: max(1, int(np.ceil(fraction * len(a))))]


@dataclass(frozen=True)
class FrameSet:
    """Frames of many trials: ``x`` (n, 16) rad, ``y`` (n,) Feix numbers, ``trial``
    (n,) index into the trial list the set was made from, ``subject`` (n,)."""

    x: np.ndarray
    y: np.ndarray
    trial: np.ndarray
    subject: np.ndarray

    def take(self, mask: np.ndarray) -> FrameSet:
        return FrameSet(self.x[mask], self.y[mask], self.trial[mask], self.subject[mask])

    def __len__(self) -> int:
        return int(self.y.size)


def frame_set(trials: Sequence[Trial], stride: int = 5) -> FrameSet:
    """Every ``stride``-th motion frame of every trial."""
    if not isinstance(stride, int) or stride < 1:
        raise HandsimError(f"stride must be an integer >= 1, got {stride!r}")
    if not trials:
        raise HandsimError("trials must hold at least one trial, got none")
    xs, ys, ts, ss = [], [], [], []
    for i, tr in enumerate(trials):
        a = motion_frames(tr)[::stride]
        xs.append(a)
        ys.append(np.full(len(a), tr.grasp_id))
        ts.append(np.full(len(a), i))
        ss.append(np.full(len(a), tr.subject))
    return FrameSet(np.concatenate(xs), np.concatenate(ys), np.concatenate(ts), np.concatenate(ss))


def select_types(trials: Sequence[Trial], types: Sequence[int]) -> list[Trial]:
    keep = set(types)
    out = [t for t in trials if t.grasp_id in keep]
    missing = keep - {t.grasp_id for t in out}
    if missing:
        raise HandsimError(f"the dataset has no trial of grasp type(s) {sorted(missing)}")
    return out


def problems(groups: str) -> dict[str, tuple[int, ...]]:
    """The classification problems of ``--groups``: "seed" (the three groups), "all"
    (the 33 types) or "seed,all"."""
    out: dict[str, tuple[int, ...]] = {}
    for part in str(groups).split(","):
        part = part.strip()
        if part == "seed":
            out.update(SEED_GROUPS)
        elif part == "all":
            out[ALL_TYPES] = GRASP_IDS
        else:
            raise HandsimError(f"groups must be 'seed', 'all' or 'seed,all', got {groups!r}")
    return out


SPLITS = ("pooled", "subject-disjoint")


def split_trials(trials: Sequence[Trial], split: str, seed: int = 0) -> np.ndarray:
    """(len(trials),) bool: True for the test trials of ``split``.

    "pooled" (the seed's: every subject's data in one pool): a third of the trials
    drawn at random, so test subjects are seen in training but test trials are not (a
    random split of frames would put neighbouring, near-identical frames of one trial
    on both sides). "subject-disjoint": every third subject (3rd, 6th, ... of the sorted
    numbers; both sexes) is tested and none of their trials is trained on.
    """
    if split == "pooled":
        rng = np.random.default_rng([seed, 1])
        return rng.permutation(len(trials)) < round(len(trials) / 3)
    if split == "subject-disjoint":
        subjects = np.array([t.subject for t in trials])
        unique = np.unique(subjects)
        if unique.size < 3:
            raise HandsimError(
                f"a subject-disjoint split needs at least 3 subjects, got {unique.size}"
            )
        return np.isin(subjects, held_out_subjects(unique))
    raise HandsimError(f"split must be one of {SPLITS}, got {split!r}")


def held_out_subjects(subjects: Sequence[int]) -> np.ndarray:
    """Every third subject of the sorted list (the 3rd, 6th, ...)."""
    return np.sort(np.asarray(subjects))[2::3]
