"""Postural synergy extraction and reconstruction (seed 001 §4.2).

PCA of the joint-angle frames (the eigenvectors of their covariance, radians, not
standardised; scikit-learn ``PCA``): the variance of each component (the seed's
Fig. 5b), how many components keep 95 % of it (the seed: 5) and what the first three
keep (the seed: > 83 %). A frame q is reconstructed from the first k components as
q̃ = q̄ + V_k V_kᵀ (q − q̄), and judged by the seed's R² per joint,
R² = 1 − Σ (q − q̃)² / Σ (q − mean(q))², over all frames and over the frames of each
grasp type (the seed's Table 4, which uses the first three components).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.decomposition import PCA

from handsim.errors import HandsimError
from handsim.graspclass.data import FrameSet, check_frames

MAX_COMPONENTS = 5


@dataclass(frozen=True)
class SynergyAnalysis:
    """mean : (16,) q̄ (rad); components : (16, 16) columns V (unit vectors);
    variance : (16,) variance of each component (rad²); ratio : (16,) its share;
    n_95 : components for 95 %; r2_joint : (5, 16) R² of each joint reconstructed
    from 1..5 components over all frames; types : Feix numbers of ``r2_type``;
    r2_type : (n_types, 5, 16) the same within each type's frames."""

    mean: np.ndarray
    components: np.ndarray
    variance: np.ndarray
    ratio: np.ndarray
    n_95: int
    r2_joint: np.ndarray
    types: tuple[int, ...]
    r2_type: np.ndarray

    @property
    def first3(self) -> float:
        return float(self.ratio[:3].sum())

    def project(self, q: np.ndarray, k: int) -> np.ndarray:
        """(..., 16) angles reconstructed from their first ``k`` synergy coordinates."""
        if not 1 <= k <= self.components.shape[1]:
            raise HandsimError(f"k must be within 1..{self.components.shape[1]}, got {k}")
        v = self.components[:, :k]
        return self.mean + (np.asarray(q) - self.mean) @ v @ v.T


def r_squared(q: np.ndarray, q_rec: np.ndarray) -> np.ndarray:
    """(16,) the seed's R² per joint of reconstructed frames ``q_rec`` (n, 16) of ``q``."""
    resid = ((q - q_rec) ** 2).sum(axis=0)
    total = ((q - q.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, 1.0 - resid / total, np.nan)


def extract(frames: FrameSet, max_k: int = MAX_COMPONENTS) -> SynergyAnalysis:
    """PCA of ``frames.x`` and the reconstruction R² from 1..``max_k`` components."""
    x = check_frames(frames.x)
    if x.shape[0] < x.shape[1] + 1:
        raise HandsimError(f"synergy extraction needs at least 17 frames, got {x.shape[0]}")
    pca = PCA(svd_solver="full").fit(x)
    v = pca.components_.T
    ratio = pca.explained_variance_ratio_
    n_95 = int(np.searchsorted(np.cumsum(ratio), 0.95 - 1e-12) + 1)
    base = SynergyAnalysis(
        pca.mean_, v, pca.explained_variance_, ratio, n_95, np.zeros(0), (), np.zeros(0)
    )
    ks = range(1, max_k + 1)
    r2_joint = np.array([r_squared(x, base.project(x, k)) for k in ks])
    types = tuple(int(t) for t in np.unique(frames.y))
    r2_type = np.array(
        [
            [r_squared(x[frames.y == t], base.project(x[frames.y == t], k)) for k in ks]
            for t in types
        ]
    )
    return SynergyAnalysis(base.mean, v, base.variance, ratio, n_95, r2_joint, types, r2_type)


def synergy_postures(
    analysis: SynergyAnalysis, finals: np.ndarray, labels: Sequence[int], k: int
) -> dict[int, np.ndarray]:
    """Per type, its mean final posture (16,) projected on the first ``k`` synergies:
    ``finals`` (m, 16) the final postures of m trials, ``labels`` (m,) their types."""
    labels = np.asarray(labels)
    finals = check_frames(finals, "finals")
    return {
        int(t): analysis.project(finals[labels == t].mean(axis=0), k) for t in np.unique(labels)
    }
