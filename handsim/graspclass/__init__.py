"""Grasp-type classification from joint motion (seed 001) and classifier-driven synergy
control of the simulated hand (docs/graspclass.md).

- :mod:`~handsim.graspclass.data`: the seed's groups, motion frames, splits, input checks.
- :mod:`~handsim.graspclass.cnn`: :class:`GraspTypeClassifier`, the seed's CNN (JAX).
- :mod:`~handsim.graspclass.models`: the scikit-learn baselines, trial-level votes.
- :mod:`~handsim.graspclass.synergies`: PCA synergies, variance, reconstruction R².
- :mod:`~handsim.graspclass.evaluate`, :mod:`~handsim.graspclass.report`,
  :mod:`~handsim.graspclass.study`: ``handsim graspclass evaluate``.
- :mod:`~handsim.graspclass.control`: predicted type -> synergy posture -> PyBullet.
"""

from handsim.graspclass.cnn import GraspTypeClassifier
from handsim.graspclass.data import SEED_GROUPS, check_frames, load_dataset
from handsim.graspclass.models import predict_trials
from handsim.graspclass.synergies import extract

__all__ = [
    "SEED_GROUPS",
    "GraspTypeClassifier",
    "check_frames",
    "extract",
    "load_dataset",
    "predict_trials",
]
