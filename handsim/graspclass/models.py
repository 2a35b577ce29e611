"""The models compared in the evaluation, and trial-level predictions for any of them.

- ``cnn``: seed 001's network (:class:`~handsim.graspclass.cnn.GraspTypeClassifier`).
- ``logistic``: multinomial logistic regression on the 16 standardised angles.
- ``mlp``: a two-layer perceptron (128, 128; ReLU, Adam, early stopping on 10 % of the
  training frames) on the 16 standardised angles.
- ``synergy-mlp``: the same perceptron on the synergy coordinates, the projections on
  the principal components that keep 95 % of the training frames' variance (the
  seed's postural synergy basis, fitted on the training split only).

Every model exposes ``fit(x, y)``, ``predict_proba(x)`` and ``classes_``; the
scikit-learn ones are wrapped so that their frames pass the same checks as the CNN's
(:func:`~handsim.graspclass.data.check_frames`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.decomposition import PCA
from sklearn.linear_model import LogisticRegression
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from handsim.errors import HandsimError
from handsim.graspclass.cnn import GraspTypeClassifier
from handsim.graspclass.data import check_frames, motion_frames
from handsim.motion.trials import Trial

MODELS = ("cnn", "logistic", "mlp", "synergy-mlp")


class CheckedPipeline:
    """A scikit-learn pipeline whose frames are checked like the CNN's."""

    def __init__(self, name: str, pipeline: Pipeline):
        self.name = name
        self.pipeline = pipeline

    def get_params(self) -> dict:
        return self.pipeline.get_params(deep=False) | {"name": self.name}

    def fit(self, frames, labels) -> CheckedPipeline:
        self.pipeline.fit(check_frames(frames), np.asarray(labels))
        self.classes_ = self.pipeline.classes_
        return self

    def predict_proba(self, frames) -> np.ndarray:
        return self.pipeline.predict_proba(check_frames(frames))

    def predict(self, frames) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(frames), axis=1)]


def _mlp(seed: int) -> MLPClassifier:
    return MLPClassifier(
        hidden_layer_sizes=(128, 128),
        early_stopping=True,
        validation_fraction=0.1,
        n_iter_no_change=5,
        max_iter=60,
        random_state=seed,
    )


def make_model(name: str, seed: int = 0, cnn_params: dict | None = None):
    """A fresh, unfitted model of :data:`MODELS`."""
    if name == "cnn":
        return GraspTypeClassifier(**{**(cnn_params or {}), "seed": seed})
    if name == "logistic":
        steps = [("scale", StandardScaler()), ("clf", LogisticRegression(max_iter=2000))]
    elif name == "mlp":
        steps = [("scale", StandardScaler()), ("clf", _mlp(seed))]
    elif name == "synergy-mlp":
        steps = [
            ("synergies", PCA(n_components=0.95, svd_solver="full")),
            ("scale", StandardScaler()),
            ("clf", _mlp(seed)),
        ]
    else:
        raise HandsimError(f"model must be one of {MODELS}, got {name!r}")
    return CheckedPipeline(name, Pipeline(steps))


@dataclass(frozen=True)
class TrialPredictions:
    """Trial-level predictions: ``predicted`` (m,) Feix numbers, ``confidence`` (m,)
    the winner's mean probability, ``proba`` (m, n_classes) mean frame probabilities."""

    predicted: np.ndarray
    confidence: np.ndarray
    proba: np.ndarray


def predict_trials(model, trials: Sequence[Trial], fraction: float = 1.0) -> TrialPredictions:
    """A soft vote per trial: the mean of the frame probabilities over the first
    ``fraction`` of its motion frames (every frame, 100 Hz); the winner is the type
    of the largest mean probability."""
    if not trials:
        raise HandsimError("trials must hold at least one trial, got none")
    parts = [motion_frames(t, fraction) for t in trials]
    starts = np.concatenate([[0], np.cumsum([len(p) for p in parts])[:-1]])
    proba = model.predict_proba(np.concatenate(parts))
    mean = np.add.reduceat(proba, starts, axis=0) / np.array([len(p) for p in parts])[:, None]
    best = np.argmax(mean, axis=1)
    return TrialPredictions(model.classes_[best], mean[np.arange(len(best)), best], mean)
