"""Force and motor-position prediction for an SEA finger (seed 002, Sec. IV and V-B/C).

Two families, fitted on the bench tables of :mod:`handsim.glove.bench`:

* **model-based** — the backlash model fitted on the no-load data (seed eq. 15, 16)
  plus the spring law and the finger's kinematics. The no-load motion gives the
  slope α and the push/pull offsets; under load the spring force is
  ``F̂ = k (d − d̂(θ))`` with ``d̂`` the inverse backlash model at the measured angle
  (eq. 16, the push/pull offsets blended by a sigmoid γ of the motor velocity), the
  joint torque ``T = F̂ · ds/dθ`` (virtual work through the output linkage, eq. 14 and
  18) and the tip force ``ŷ = T / lever`` where ``lever`` is ∂(tip · n)/∂θ of the
  fingertip keypoint along the load direction n (eq. 19: the force acts at the tip,
  along n). What the model does not know: the transmission loss, where exactly the
  finger touches, gravity, sensor noise.
* **model-free** — LASSO on polynomial features of the two measured inputs
  (scikit-learn: StandardScaler → PolynomialFeatures → StandardScaler → Lasso),
  ``ŷ = f(d, θ)`` for the force and ``d̂ = g(y, θ)`` for the motor position, with the
  polynomial order and λ swept as in the seed's Figs. 17, 18 and 21.

The seed writes the sigmoid as γ = 1/(1 + e^{−β d}); we read its argument as the
motor *velocity*, since eq. 15 switches between the push and pull branches on the sign
of ḋ. Choosing the order and λ uses the training runs only (two-fold cross-validation,
one fold per training repeat); the test run is never seen before the final score.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from handsim.errors import HandsimError
from handsim.sim.actuators import SEASpec, output_angle, output_position, output_ratio


class _Params:
    def get_params(self) -> dict:
        sig = inspect.signature(type(self).__init__)
        return {k: getattr(self, k) for k in sig.parameters if k != "self"}

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({inner})"

    def _require_fit(self, attr: str) -> None:
        if not hasattr(self, attr):
            raise HandsimError(f"{type(self).__name__} is not fitted; call fit(...) first")


def mse(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.mean((a - b) ** 2))


def _sigmoid(x):
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(x, float)))


# --- the backlash model ----------------------------------------------------------------


def play(motor, alpha: float, p_push: float, p_pull: float, s0: float | None = None):
    """The seed's backlash law (eq. 15) run along a motor trajectory.

    The output follows ``α (d − p_push)`` while the motor pushes and ``α (d − p_pull)``
    while it pulls, and holds its last value while the motor crosses the gap between
    them (the "otherwise" case): a play operator. Returns the output positions s
    (same shape as ``motor``).
    """
    d = np.asarray(motor, dtype=float)
    out = np.empty_like(d)
    lo_off, hi_off = max(p_push, p_pull), min(p_push, p_pull)
    s = alpha * (d[0] - 0.5 * (p_push + p_pull)) if s0 is None else float(s0)
    for i, di in enumerate(d):
        s = min(max(s, alpha * (di - lo_off)), alpha * (di - hi_off))
        out[i] = s
    return out


class BacklashModel(_Params):
    """α, p_push, p_pull of the seed's backlash model, fitted on no-load data.

    Parameters
    ----------
    beta : sharpness (s/m) of the sigmoid that blends the offsets by motor velocity in
        the inverse model (eq. 16); 2000 s/m: γ = 0.73 at 0.5 mm/s, 0.998 at 3 mm/s.
    """

    def __init__(self, beta: float = 2000.0):
        self.beta = beta

    def fit(self, spec: SEASpec, motor, theta, groups=None) -> BacklashModel:
        """Fit on sequences of motor positions (m) and joint angles (rad).

        ``groups`` (n,) labels the separate runs (the play operator restarts at each).
        First a linear fit per direction of motion (samples where the output moves),
        then least squares of the play operator over all samples.
        """
        d = np.asarray(motor, float)
        s = np.asarray(output_position(spec, np.asarray(theta, float)), float)
        if d.shape != s.shape or d.ndim != 1 or d.size < 10:
            raise HandsimError(
                f"motor and theta must be equal 1-D arrays (>= 10), got {d.shape} and {s.shape}"
            )
        g = np.zeros(d.size, int) if groups is None else np.asarray(groups)
        runs = [np.flatnonzero(g == k) for k in np.unique(g)]
        # initial guess: s = α d + c_dir on samples where both move the same way
        dd, ds = np.gradient(d), np.gradient(s)
        push = (dd > 0) & (ds > 0)
        pull = (dd < 0) & (ds < 0)
        if push.sum() < 3 or pull.sum() < 3:
            raise HandsimError("the no-load data must move the finger both ways")
        a = np.column_stack([d, push, pull])[push | pull].astype(float)
        coef, *_ = np.linalg.lstsq(a, s[push | pull], rcond=None)
        alpha0 = coef[0]
        x0 = np.array([alpha0, -coef[1] / alpha0, -coef[2] / alpha0])

        def residual(x):
            return np.concatenate([play(d[r], *x, s0=s[r[0]]) - s[r] for r in runs])

        sol = least_squares(residual, x0, x_scale=[1.0, 1e-3, 1e-3])
        self.alpha_, self.p_push_, self.p_pull_ = (float(v) for v in sol.x)
        self.spec_ = spec
        self.rmse_output_ = float(np.sqrt(np.mean(sol.fun**2)))
        return self

    @property
    def width_(self) -> float:
        """Identified dead band p_push − p_pull (m)."""
        self._require_fit("alpha_")
        return self.p_push_ - self.p_pull_

    def gamma(self, motor_velocity):
        """Push weight γ in [0, 1] (1 = pushing)."""
        return _sigmoid(self.beta * np.asarray(motor_velocity, float))

    def predict_motor(self, theta, motor_velocity=None):
        """Inverse model (eq. 16): motor position (m) for the measured angle; ``None``
        velocity means pushing (no smoothing, as the seed's feed-forward)."""
        self._require_fit("alpha_")
        s = np.asarray(output_position(self.spec_, np.asarray(theta, float)), float)
        gam = 1.0 if motor_velocity is None else self.gamma(motor_velocity)
        return s / self.alpha_ + self.p_push_ * gam + self.p_pull_ * (1.0 - gam)

    def predict_theta(self, motor, groups=None, theta0=None):
        """Forward model: joint angle (rad) along motor trajectories (play operator)."""
        self._require_fit("alpha_")
        d = np.asarray(motor, float)
        g = np.zeros(d.size, int) if groups is None else np.asarray(groups)
        s = np.empty_like(d)
        for k in np.unique(g):
            r = np.flatnonzero(g == k)
            s0 = None if theta0 is None else float(output_position(self.spec_, theta0[r[0]]))
            s[r] = play(d[r], self.alpha_, self.p_push_, self.p_pull_, s0=s0)
        return output_angle(self.spec_, s)


# --- kinematic levers ----------------------------------------------------------------


class LeverTable:
    """lever(θ) = ∂(tip · n)/∂θ on a θ grid per load direction, interpolated.

    ``hand`` and ``spec`` give the finger; ``normals`` maps a key (a posture id) to the
    load direction n (palm frame, the force on the finger is −y n).
    """

    def __init__(self, hand, spec: SEASpec, normals: dict, grid: int = 121):
        from handsim.glove.bench import linkage_posture, tip_lever

        lo, hi = (
            float(hand.lower[list(hand.joint_names).index(spec.joint)]),
            float(hand.upper[list(hand.joint_names).index(spec.joint)]),
        )
        self.thetas = np.linspace(lo, hi, grid)
        self.table = {
            key: np.array(
                [
                    tip_lever(hand, spec, linkage_posture(hand, spec, t), -np.asarray(n))
                    for t in self.thetas
                ]
            )
            for key, n in normals.items()
        }

    def __call__(self, theta, keys) -> np.ndarray:
        theta = np.atleast_1d(np.asarray(theta, float))
        keys = np.broadcast_to(np.asarray(keys), theta.shape)
        out = np.empty_like(theta)
        for key in np.unique(keys):
            m = keys == key
            if key not in self.table:
                raise HandsimError(f"no load direction for posture {key!r}")
            out[m] = np.interp(theta[m], self.thetas, self.table[key])
        return out


class ModelBasedForce(_Params):
    """Model-based tip force and motor position (seed IV-B), from a fitted backlash model.

    ``predict(motor, velocity, theta, lever)`` → tip force (N) along the load direction;
    ``predict_motor(force, theta, lever)`` → motor position (m) for a desired force.
    ``lever`` (n,) is ∂(tip · n)/∂θ (m/rad) at each sample (:class:`LeverTable`).
    """

    def __init__(self, backlash: BacklashModel, stiffness: float | None = None):
        self.backlash = backlash
        self.stiffness = stiffness

    def _k(self) -> float:
        self.backlash._require_fit("alpha_")
        return self.stiffness if self.stiffness is not None else self.backlash.spec_.stiffness

    def spring_force(self, motor, velocity, theta):
        """F̂ = k (d − d̂(θ)) (N): eq. 12 with the motor position compensated by eq. 16."""
        d_hat = self.backlash.predict_motor(theta, velocity)
        return self._k() * (np.asarray(motor, float) - d_hat)

    def predict(self, motor, velocity, theta, lever):
        spec = self.backlash.spec_
        torque = self.spring_force(motor, velocity, theta) * output_ratio(spec, theta)
        return torque / np.asarray(lever, float)

    def predict_motor(self, force, theta, lever):
        spec = self.backlash.spec_
        spring = np.asarray(force, float) * np.asarray(lever, float) / output_ratio(spec, theta)
        return self.backlash.predict_motor(theta, None) + spring / self._k()


# --- the model-free predictor -----------------------------------------------------------


def _pipeline_head(degree: int):
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    return make_pipeline(
        StandardScaler(), PolynomialFeatures(degree, include_bias=False), StandardScaler()
    )


class LassoPredictor(_Params):
    """LASSO on polynomial features of two inputs (seed IV-C, eq. 26-29).

    Parameters
    ----------
    degree : highest polynomial order m (all monomials of total degree ≤ m).
    alpha : λ of scikit-learn's Lasso (on standardised features and raw targets).
    max_iter, tol : coordinate-descent budget and tolerance.
    clip_inputs : clip each input to the range seen in training before predicting (a
        high-order polynomial extrapolates wildly; a controller that wanders outside the
        data would otherwise act on nonsense).
    """

    def __init__(
        self,
        degree: int = 10,
        alpha: float = 1e-3,
        max_iter: int = 20000,
        tol: float = 1e-4,
        clip_inputs: bool = True,
    ):
        self.degree = degree
        self.alpha = alpha
        self.max_iter = max_iter
        self.tol = tol
        self.clip_inputs = clip_inputs

    def fit(self, x, y) -> LassoPredictor:
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.linear_model import Lasso

        if not (isinstance(self.degree, int) and 1 <= self.degree <= 30):
            raise HandsimError(f"degree must be an integer in [1, 30], got {self.degree!r}")
        if not self.alpha > 0:
            raise HandsimError(f"alpha must be > 0, got {self.alpha!r}")
        x, y = _check_xy(x, y)
        self.x_min_, self.x_max_ = x.min(axis=0), x.max(axis=0)
        self.head_ = _pipeline_head(self.degree)
        z = self.head_.fit_transform(x)
        self.lasso_ = Lasso(alpha=self.alpha, max_iter=self.max_iter, tol=self.tol, precompute=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.lasso_.fit(z, y)
        return self

    @property
    def n_features_(self) -> int:
        self._require_fit("lasso_")
        return int(self.lasso_.coef_.size)

    @property
    def n_active_(self) -> int:
        """Features with a non-zero weight (plus nothing for the intercept)."""
        self._require_fit("lasso_")
        return int(np.count_nonzero(self.lasso_.coef_))

    def predict(self, x) -> np.ndarray:
        self._require_fit("lasso_")
        x = np.asarray(x, float).reshape(len(x), -1)
        if self.clip_inputs:
            x = np.clip(x, self.x_min_, self.x_max_)
        return self.lasso_.predict(self.head_.transform(x))


def _check_xy(x, y):
    x = np.asarray(x, float)
    y = np.asarray(y, float).reshape(-1)
    if x.ndim != 2 or x.shape[0] != y.size:
        raise HandsimError(f"x must be (n, d) with n = len(y), got {x.shape} and {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise HandsimError("x and y must be finite")
    return x, y


# --- sweeps (Figs. 17, 18, 21) ----------------------------------------------------------


@dataclass(frozen=True)
class SweepRow:
    degree: int
    alpha: float
    n_features: int
    n_active: int
    mse_train: float
    mse_test: float
    mse_cv: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _cv_mse(x, y, folds, degree, alpha, max_iter, tol) -> float:
    errs = []
    for k in np.unique(folds):
        tr, va = folds != k, folds == k
        m = LassoPredictor(degree, alpha, max_iter, tol).fit(x[tr], y[tr])
        errs.append(mse(m.predict(x[va]), y[va]) * va.sum())
    return float(np.sum(errs) / len(y))


def order_sweep(
    x_train,
    y_train,
    x_test,
    y_test,
    folds,
    degrees: Sequence[int] = range(3, 21),
    alpha: float = 1e-3,
    max_iter: int = 20000,
    tol: float = 1e-4,
) -> list[SweepRow]:
    """MSE (train, test, cross-validated on the training folds) and active features per
    polynomial order at a fixed λ (the seed's Figs. 17 and 21)."""
    x_train, y_train = _check_xy(x_train, y_train)
    x_test, y_test = _check_xy(x_test, y_test)
    folds = np.asarray(folds)
    rows = []
    for m in degrees:
        model = LassoPredictor(int(m), alpha, max_iter, tol).fit(x_train, y_train)
        rows.append(
            SweepRow(
                int(m),
                float(alpha),
                model.n_features_,
                model.n_active_,
                mse(model.predict(x_train), y_train),
                mse(model.predict(x_test), y_test),
                _cv_mse(x_train, y_train, folds, int(m), alpha, max_iter, tol),
            )
        )
    return rows


def pick_order(rows: Sequence[SweepRow], rel_tol: float = 0.05) -> int:
    """The smallest order whose cross-validated MSE is within ``rel_tol`` of the best
    (where the seed's "MSE decrease slows down")."""
    best = min(r.mse_cv for r in rows)
    return min(r.degree for r in rows if r.mse_cv <= best * (1.0 + rel_tol))


def lambda_sweep(
    x_train,
    y_train,
    x_test,
    y_test,
    folds,
    degree: int,
    n_lambdas: int = 100,
    keep: int = 50,
    eps: float = 1e-4,
    max_iter: int = 20000,
    tol: float = 1e-4,
) -> list[SweepRow]:
    """The seed's λ sweep (Figs. 18, 22): ``n_lambdas`` values from λ_max down to
    ``eps`` · λ_max (geometric), of which the ``keep`` smallest are evaluated."""
    from sklearn.linear_model import lasso_path

    x_train, y_train = _check_xy(x_train, y_train)
    x_test, y_test = _check_xy(x_test, y_test)
    head = _pipeline_head(degree)
    z = head.fit_transform(x_train)
    zt = head.transform(x_test)
    y_mean = y_train.mean()
    lam_max = float(np.max(np.abs(z.T @ (y_train - y_mean))) / len(y_train))
    alphas = np.geomspace(lam_max, lam_max * eps, n_lambdas)[-keep:]
    alphas = np.sort(alphas)[::-1]  # lasso_path wants them decreasing (warm starts)
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        _, coefs, _ = lasso_path(
            z, y_train - y_mean, alphas=alphas, max_iter=max_iter, tol=tol, precompute=True
        )
    folds = np.asarray(folds)
    cv = np.zeros(len(alphas))
    for k in np.unique(folds):
        tr, va = folds != k, folds == k
        h = _pipeline_head(degree)
        ztr, zva = h.fit_transform(x_train[tr]), h.transform(x_train[va])
        ym = y_train[tr].mean()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            _, c, _ = lasso_path(
                ztr, y_train[tr] - ym, alphas=alphas, max_iter=max_iter, tol=tol, precompute=True
            )
        cv += ((zva @ c + ym - y_train[va][:, None]) ** 2).sum(axis=0)
    cv /= len(y_train)
    rows = []
    for j, a in enumerate(alphas):
        w = coefs[:, j]
        rows.append(
            SweepRow(
                int(degree),
                float(a),
                int(w.size),
                int(np.count_nonzero(w)),
                mse(z @ w + y_mean, y_train),
                mse(zt @ w + y_mean, y_test),
                float(cv[j]),
            )
        )
    return sorted(rows, key=lambda r: r.alpha)


def pick_lambda(rows: Sequence[SweepRow], noise_var: float) -> float:
    """The largest λ whose cross-validated MSE is within ``noise_var`` of the best: the
    sparsest model that is as good as the best to the sensor's resolution (the seed
    chose λ "considering the resolution of the load cell")."""
    best = min(r.mse_cv for r in rows)
    return max(r.alpha for r in rows if r.mse_cv <= best + noise_var)


def sensor_variance(resolution: float, noise: float) -> float:
    """Variance of a reading with Gaussian ``noise`` (σ) rounded to ``resolution``."""
    return noise**2 + resolution**2 / 12.0


__all__ = [
    "BacklashModel",
    "LassoPredictor",
    "LeverTable",
    "ModelBasedForce",
    "SweepRow",
    "lambda_sweep",
    "mse",
    "order_sweep",
    "pick_lambda",
    "pick_order",
    "play",
    "sensor_variance",
]
