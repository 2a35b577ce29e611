"""Gaussian processes from the shape descriptor to a reference trajectory's key values.

As the seed ("according to the number of synergy inputs, several GPs were trained";
one set per category), one scikit-learn ``GaussianProcessRegressor`` per synergy
input maps the descriptor d (:data:`handsim.objects.curvature.FEATURE_NAMES`,
standardised over the category's training objects) to that input's GMR mean at the
key phases (P outputs sharing one kernel). The kernel (:func:`kernel`):

    k(d, d') = c · exp(−½ Σ_i (d_i − d'_i)² / ℓ_i²) + σ_n² δ(d, d')

a constant times an anisotropic RBF (the seed's RBF; one length scale ℓ_i per
descriptor value, 0.1..100 in standardised units) plus white noise σ_n² (the seed's
σ_n² I of eq. 8; 1e-5..1 of the normalised output variance). Outputs are normalised
per key value (``normalize_y``); hyper-parameters maximise the log marginal
likelihood (L-BFGS-B, ``n_restarts`` restarts from draws of ``seed``). The
predictive mean is eq. 9; the predictive standard deviation includes σ_n.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from handsim.errors import HandsimError

#: Random restarts of the hyper-parameter search.
N_RESTARTS = 3


def kernel(n_features: int):
    """The documented kernel (module docstring) with its starting values."""
    return ConstantKernel(1.0, (1e-2, 1e2)) * RBF(
        length_scale=np.ones(n_features), length_scale_bounds=(0.1, 100.0)
    ) + WhiteKernel(1e-2, (1e-5, 1.0))


@dataclass(frozen=True)
class TrajectoryGP:
    """One GP per synergy input over standardised descriptors.

    x_mean, x_scale : (f,) the standardisation of the training descriptors.
    gps : k fitted regressors, each (P,) outputs.
    """

    x_mean: np.ndarray
    x_scale: np.ndarray
    gps: tuple[GaussianProcessRegressor, ...]

    @property
    def thetas(self) -> np.ndarray:
        """(k, n_theta) the fitted log hyper-parameters (what a model file stores)."""
        return np.stack([gp.kernel_.theta for gp in self.gps])

    def predict(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and standard deviation, each (m, P, k), for descriptors (m, f)."""
        x = (np.atleast_2d(np.asarray(features, float)) - self.x_mean) / self.x_scale
        means, sds = [], []
        for gp in self.gps:
            mu, sd = gp.predict(x, return_std=True)
            means.append(mu.reshape(x.shape[0], -1))
            sds.append(sd.reshape(x.shape[0], -1))
        return np.stack(means, axis=2), np.stack(sds, axis=2)


def fit_gp(
    features: np.ndarray,
    targets: np.ndarray,
    seed: int = 0,
    thetas: np.ndarray | None = None,
    n_restarts: int = N_RESTARTS,
) -> TrajectoryGP:
    """GPs from descriptors (n, f) to key values (n, P, k).

    ``thetas`` (k, n_theta): use these hyper-parameters instead of optimising (a
    model file's; the fit is then exact and takes milliseconds)."""
    x = np.asarray(features, float)
    y = np.asarray(targets, float)
    if x.ndim != 2 or y.ndim != 3 or x.shape[0] != y.shape[0]:
        raise HandsimError(
            f"features (n, f) and targets (n, P, k) must match, got {x.shape}, {y.shape}"
        )
    if x.shape[0] < 2:
        raise HandsimError(f"a GP needs at least 2 training objects, got {x.shape[0]}")
    x_mean = x.mean(axis=0)
    x_scale = x.std(axis=0)
    x_scale[x_scale < 1e-12] = 1.0
    xs = (x - x_mean) / x_scale
    gps = []
    for j in range(y.shape[2]):
        if thetas is None:
            gp = GaussianProcessRegressor(
                kernel(x.shape[1]),
                normalize_y=True,
                n_restarts_optimizer=n_restarts,
                random_state=np.random.RandomState(seed + j),
            )
        else:
            gp = GaussianProcessRegressor(
                kernel(x.shape[1]).clone_with_theta(np.asarray(thetas[j], float)),
                normalize_y=True,
                optimizer=None,
            )
        with warnings.catch_warnings():
            # a length scale at its bound means "this descriptor value does not matter"
            warnings.simplefilter("ignore", ConvergenceWarning)
            gps.append(gp.fit(xs, y[:, :, j]))
    return TrajectoryGP(x_mean, x_scale, tuple(gps))
