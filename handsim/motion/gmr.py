"""Gaussian mixture regression of synergy-input trajectories (seed 003, eqs. 5–7).

Per task, the movements of every subject (each the mean of that subject's
repetitions, 100 frames of k synergy inputs) are pooled as points (φ, w) in
1 + k dimensions and a Gaussian mixture is fitted to them (scikit-learn's
GaussianMixture: full covariances, k-means initialisation, EM). The seed fixes three
components; here the number is chosen by the Bayesian information criterion over
1..``max_components`` (:func:`select_gmm`), and the seed's 3 can be forced.

Regression (:func:`gmr`, written out rather than taken from a library: it is a few
lines of linear algebra and the seed's variance formula is not a library's): for each
component n, the Gaussian conditioned on the phase φ has

    μ̂_n(φ) = μ_w,n + Σ_wφ,n Σ_φφ,n⁻¹ (φ − μ_φ,n)
    Σ̂_n    = Σ_ww,n − Σ_wφ,n Σ_φφ,n⁻¹ Σ_φw,n                          (eq. 6)

and responsibility β_n(φ) ∝ π_n N(φ; μ_φ,n, Σ_φφ,n). The conditional distribution of
w is the mixture Σ β_n N(μ̂_n, Σ̂_n); its exact mean is μ̂ = Σ β_n μ̂_n (eq. 7) and its
exact covariance Σ β_n (Σ̂_n + μ̂_n μ̂_nᵀ) − μ̂ μ̂ᵀ (``covariance="mixture"``, the
default). The seed's eq. 7 writes Σ β_n² Σ̂_n (``covariance="seed"``), which leaves out
the spread between the components' means and shrinks the band where two overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp
from sklearn.mixture import GaussianMixture

from handsim.errors import HandsimError

#: Largest number of components the BIC search tries.
MAX_COMPONENTS = 6
#: Added to the diagonal of every fitted covariance (scikit-learn's reg_covar).
REG_COVAR = 1e-6
COVARIANCES = ("mixture", "seed")


@dataclass(frozen=True)
class GMM:
    """A Gaussian mixture over (φ, w): weights (n,), means (n, d), covariances
    (n, d, d); dimension 0 is the phase."""

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    @property
    def n_components(self) -> int:
        return self.weights.size


def fit_gmm(data: np.ndarray, n_components: int, seed: int = 0) -> tuple[GMM, float]:
    """GMM of ``data`` (N, d) with ``n_components``, and its BIC."""
    data = np.asarray(data, float)
    if data.ndim != 2 or data.shape[0] < 2 * n_components:
        raise HandsimError(f"data must be (N, d) with N >= {2 * n_components}, got {data.shape}")
    gm = GaussianMixture(
        n_components=n_components,
        covariance_type="full",
        init_params="kmeans",
        reg_covar=REG_COVAR,
        max_iter=200,
        random_state=seed,
    ).fit(data)
    order = np.argsort(gm.means_[:, 0], kind="stable")  # components in phase order
    gmm = GMM(gm.weights_[order], gm.means_[order], gm.covariances_[order])
    return gmm, float(gm.bic(data))


def select_gmm(
    data: np.ndarray, max_components: int = MAX_COMPONENTS, seed: int = 0
) -> tuple[GMM, np.ndarray]:
    """The GMM with the lowest BIC over 1..max_components, and the BIC curve."""
    if max_components < 1:
        raise HandsimError(f"max_components must be >= 1, got {max_components}")
    fits = [fit_gmm(data, n, seed) for n in range(1, max_components + 1)]
    bic = np.array([b for _, b in fits])
    return fits[int(np.argmin(bic))][0], bic


def gmr(gmm: GMM, phase: np.ndarray, covariance: str = "mixture") -> tuple[np.ndarray, np.ndarray]:
    """Conditional mean (T, d−1) and covariance (T, d−1, d−1) of w given φ (T,)."""
    if covariance not in COVARIANCES:
        raise HandsimError(f"covariance must be one of {COVARIANCES}, got {covariance!r}")
    phase = np.asarray(phase, float).reshape(-1)
    mu_t = gmm.means[:, 0]  # (n,)
    mu_w = gmm.means[:, 1:]  # (n, k)
    s_tt = gmm.covariances[:, 0, 0]  # (n,)
    s_wt = gmm.covariances[:, 1:, 0]  # (n, k)
    s_ww = gmm.covariances[:, 1:, 1:]  # (n, k, k)
    dt = phase[:, None] - mu_t[None, :]  # (T, n)
    log_b = np.log(gmm.weights)[None, :] - 0.5 * (dt**2 / s_tt + np.log(2 * np.pi * s_tt))
    beta = np.exp(log_b - logsumexp(log_b, axis=1, keepdims=True))  # (T, n)
    mean_n = mu_w[None, :, :] + (dt / s_tt)[:, :, None] * s_wt[None, :, :]  # (T, n, k)
    cov_n = s_ww - np.einsum("ni,nj->nij", s_wt, s_wt) / s_tt[:, None, None]  # (n, k, k)
    mean = np.einsum("tn,tnk->tk", beta, mean_n)
    if covariance == "seed":
        cov = np.einsum("tn,nij->tij", beta**2, cov_n)
    else:
        second = cov_n[None] + np.einsum("tni,tnj->tnij", mean_n, mean_n)
        cov = np.einsum("tn,tnij->tij", beta, second) - np.einsum("ti,tj->tij", mean, mean)
    return mean, cov


@dataclass(frozen=True)
class Reference:
    """One task's reference trajectory: GMR mean (T, k) and covariance (T, k, k) at
    ``phase`` (T,), the mixture behind it and the BIC curve of the search (empty when
    the component count was fixed)."""

    phase: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    gmm: GMM
    bic: np.ndarray

    @property
    def sd(self) -> np.ndarray:
        """(T, k) standard deviation of each input: the variance band."""
        return np.sqrt(np.maximum(np.einsum("tii->ti", self.cov), 0.0))


def reference(
    sequences: np.ndarray,
    phase: np.ndarray,
    n_components: int | None = None,
    max_components: int = MAX_COMPONENTS,
    seed: int = 0,
    covariance: str = "mixture",
) -> Reference:
    """The GMM/GMR reference of ``sequences`` (S, T, k) sampled at ``phase`` (T,):
    ``n_components`` fixed (the seed's 3) or chosen by BIC (None)."""
    seq = np.asarray(sequences, float)
    phase = np.asarray(phase, float)
    if seq.ndim != 3 or seq.shape[1] != phase.size:
        raise HandsimError(f"sequences must be (S, {phase.size}, k), got {seq.shape}")
    data = np.concatenate(
        [np.broadcast_to(phase[None, :, None], (*seq.shape[:2], 1)), seq], axis=2
    ).reshape(-1, 1 + seq.shape[2])
    if n_components is None:
        gmm, bic = select_gmm(data, max_components, seed)
    else:
        gmm, _ = fit_gmm(data, n_components, seed)
        bic = np.zeros(0)
    mean, cov = gmr(gmm, phase, covariance)
    return Reference(phase, mean, cov, gmm, bic)
