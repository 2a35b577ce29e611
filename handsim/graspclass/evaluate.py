"""The evaluation of ``handsim graspclass evaluate``: every problem (the seed's three
groups, all 33 types) × split (pooled, subject-disjoint) × model, as plain records.

For each problem and split the models are trained on the same training frames and
tested on the same test trials: frame accuracy (every ``stride``-th motion frame of the
test trials), trial accuracy (soft vote over all of a trial's motion frames, and over
its first 50 % and 25 %), accuracy by movement phase (tenths of the motion), the
frame-level and trial-level confusion matrices, and for the CNN the training curve.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from handsim.graspclass.data import (
    SEED_ACCURACY_PCT,
    SPLITS,
    frame_set,
    motion_frames,
    select_types,
    split_trials,
)
from handsim.graspclass.models import MODELS, make_model, predict_trials
from handsim.motion.trials import Trial

log = logging.getLogger(__name__)

#: Trial-level predictions from the first share of each trial's motion.
FRACTIONS = (1.0, 0.5, 0.25)
PHASES = 10


@dataclass(frozen=True)
class Result:
    """One (problem, split, model): the numbers of summary.csv plus the details."""

    problem: str
    types: tuple[int, ...]
    split: str
    model: str
    train_frames: int
    test_frames: int
    test_trials: int
    frame_accuracy: float
    trial_accuracy: dict[float, float]  # fraction of the motion -> accuracy
    phase_accuracy: np.ndarray  # (PHASES,) frame accuracy by tenth of the motion
    confusion_frames: np.ndarray  # (n, n) rows true, columns predicted (types order)
    confusion_trials: np.ndarray
    train_s: float
    history: object = None  # cnn.History for the CNN
    params: dict = field(default_factory=dict)

    def row(self) -> dict:
        out = {
            "problem": self.problem,
            "types": " ".join(str(t) for t in self.types),
            "split": self.split,
            "model": self.model,
            "train_frames": self.train_frames,
            "test_frames": self.test_frames,
            "test_trials": self.test_trials,
            "frame_accuracy_pct": round(100 * self.frame_accuracy, 2),
        }
        for f in FRACTIONS:
            key = "trial_accuracy_pct" if f == 1.0 else f"trial_first{round(100 * f)}_accuracy_pct"
            out[key] = round(100 * self.trial_accuracy[f], 2)
        out["train_s"] = round(self.train_s, 2)
        out["seed_accuracy_pct"] = SEED_ACCURACY_PCT.get(self.problem, "")
        return out


def confusion(true: np.ndarray, pred: np.ndarray, types: Sequence[int]) -> np.ndarray:
    index = {t: i for i, t in enumerate(types)}
    out = np.zeros((len(types), len(types)), dtype=int)
    for a, b in zip(true, pred, strict=True):
        out[index[int(a)], index[int(b)]] += 1
    return out


def _phases(trials: Sequence[Trial], stride: int) -> np.ndarray:
    """Movement phase (0..1) of every frame of :func:`frame_set` (same order)."""
    out = []
    for t in trials:
        n = len(motion_frames(t))
        out.append(np.arange(0, n, stride) / n)
    return np.concatenate(out)


def evaluate_model(
    name: str,
    problem: str,
    types: Sequence[int],
    split: str,
    train: Sequence[Trial],
    test: Sequence[Trial],
    seed: int = 0,
    stride: int = 5,
    cnn_params: dict | None = None,
) -> Result:
    """Train model ``name`` on ``train`` and test it on ``test``."""
    ftr, fte = frame_set(train, stride), frame_set(test, stride)
    model = make_model(name, seed, cnn_params)
    t0 = time.perf_counter()
    if name == "cnn":
        model.fit(ftr.x, ftr.y, fte.x, fte.y)
        train_s = model.history_.train_s
    else:
        model.fit(ftr.x, ftr.y)
        train_s = time.perf_counter() - t0
    pred = model.predict(fte.x)
    hit = pred == fte.y
    phase = np.minimum((_phases(test, stride) * PHASES).astype(int), PHASES - 1)
    y_trials = np.array([t.grasp_id for t in test])
    trial_acc, trial_pred = {}, None
    for f in FRACTIONS:
        tp = predict_trials(model, test, f)
        trial_acc[f] = float(np.mean(tp.predicted == y_trials))
        trial_pred = tp.predicted if f == 1.0 else trial_pred
    return Result(
        problem=problem,
        types=tuple(types),
        split=split,
        model=name,
        train_frames=len(ftr),
        test_frames=len(fte),
        test_trials=len(test),
        frame_accuracy=float(hit.mean()),
        trial_accuracy=trial_acc,
        phase_accuracy=np.array([hit[phase == p].mean() for p in range(PHASES)]),
        confusion_frames=confusion(fte.y, pred, types),
        confusion_trials=confusion(y_trials, trial_pred, types),
        train_s=train_s,
        history=getattr(model, "history_", None),
        params=model.get_params(),
    )


def run(
    trials: Sequence[Trial],
    problems: dict[str, tuple[int, ...]],
    splits: Sequence[str] = SPLITS,
    models: Sequence[str] = MODELS,
    seed: int = 0,
    stride: int = 5,
    cnn_params: dict | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Result]:
    """Every problem × split × model (see the module docstring)."""
    say = progress or log.info
    out = []
    for problem, types in problems.items():
        sel = select_types(trials, types)
        for split in splits:
            test_mask = split_trials(sel, split, seed)
            train = [t for t, m in zip(sel, test_mask, strict=True) if not m]
            test = [t for t, m in zip(sel, test_mask, strict=True) if m]
            for name in models:
                t0 = time.perf_counter()
                r = evaluate_model(
                    name, problem, types, split, train, test, seed, stride, cnn_params
                )
                say(
                    f"{problem} / {split} / {name}: frames {100 * r.frame_accuracy:.1f} %, "
                    f"trials {100 * r.trial_accuracy[1.0]:.1f} % "
                    f"({time.perf_counter() - t0:.0f} s)"
                )
                out.append(r)
    return out
