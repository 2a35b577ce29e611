"""Fingertip force control of an SEA finger (seed 002, Sec. IV-B/C, Fig. 9, eq. 17).

``u = ĝ(y_d, θ) + kp e + ki ∫ e dt + kd ė``, ``e = y_d − f̂(d, θ)``: the motor position
command is the predicted motor position for the desired force (feed-forward) plus a
PID on the *estimated* force error, updated at ``rate`` (10 Hz, the seed's FreeRTOS
force-control threads). The estimators are any callables; :func:`lasso_models` and
:func:`model_based_models` wrap the two families of :mod:`handsim.glove.estimators`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence

import numpy as np

from handsim.errors import HandsimError
from handsim.glove.tables import Table

#: force model: (motor m, motor velocity m/s, theta rad) -> tip force (N)
ForceModel = Callable[[float, float, float], float]
#: motor model: (desired force N, theta rad) -> motor position (m)
MotorModel = Callable[[float, float], float]


class ForceController:
    """Feed-forward + PID force controller (estimator-style parameters).

    Parameters
    ----------
    force_model, motor_model : the estimators f̂(d, ḋ, θ) and ĝ(y, θ).
    kp, ki, kd : gains on the estimated force error (m/N, m/(N·s), m·s/N).
    rate : controller update rate (Hz).
    integral_limit : anti-windup bound on ki ∫e (m).
    """

    def __init__(
        self,
        force_model: ForceModel,
        motor_model: MotorModel,
        kp: float = 1.0e-4,
        ki: float = 2.0e-3,
        kd: float = 0.0,
        rate: float = 10.0,
        integral_limit: float = 0.003,
    ):
        self.force_model = force_model
        self.motor_model = motor_model
        self.kp = kp
        self.ki = ki
        self.kd = kd
        self.rate = rate
        self.integral_limit = integral_limit

    def get_params(self) -> dict:
        sig = inspect.signature(type(self).__init__)
        return {k: getattr(self, k) for k in sig.parameters if k != "self"}

    def reset(self) -> None:
        if not self.rate > 0:
            raise HandsimError(f"rate must be > 0 Hz, got {self.rate!r}")
        self.integral_ = 0.0
        self.last_error_: float | None = None
        self.estimate_ = 0.0

    def update(self, target: float, motor: float, velocity: float, theta: float) -> float:
        """One control period: the motor position command (m)."""
        if not hasattr(self, "integral_"):
            self.reset()
        dt = 1.0 / self.rate
        y_hat = float(self.force_model(motor, velocity, theta))
        e = float(target) - y_hat
        self.integral_ = float(
            np.clip(self.integral_ + self.ki * e * dt, -self.integral_limit, self.integral_limit)
        )
        de = 0.0 if self.last_error_ is None else (e - self.last_error_) / dt
        self.last_error_, self.estimate_ = e, y_hat
        return float(self.motor_model(target, theta)) + self.kp * e + self.integral_ + self.kd * de


def lasso_models(force_lasso, motor_lasso) -> tuple[ForceModel, MotorModel]:
    """Wrap fitted :class:`~handsim.glove.estimators.LassoPredictor` s (inputs (d, θ) and
    (y, θ))."""

    def force(motor, _velocity, theta):
        return float(force_lasso.predict(np.array([[motor, theta]]))[0])

    def motor(target, theta):
        return float(motor_lasso.predict(np.array([[target, theta]]))[0])

    return force, motor


def model_based_models(model, lever: Callable[[float], float]) -> tuple[ForceModel, MotorModel]:
    """Wrap a fitted :class:`~handsim.glove.estimators.ModelBasedForce`; ``lever(θ)``
    is the tip lever along the load direction."""

    def force(motor, velocity, theta):
        return float(model.predict(motor, velocity, theta, lever(theta)))

    def motor(target, theta):
        return float(model.predict_motor(target, theta, lever(theta)))

    return force, motor


def static_force_run(
    bench,
    hand,
    controller: ForceController,
    theta_contact: float,
    targets: Sequence[float] = (5.0, 6.0, 7.0, 8.0),
    hold: float = 2.0,
    seed: int = 0,
    label: str = "",
    ramp: float = 10.0,
) -> Table:
    """The seed's static force experiment at one posture: every target held ``hold`` s.

    The finger starts ``bench.approach`` short of the load cell; the first target is
    approached at ``ramp`` N/s (the finger meets the cell on the way), the later ones are
    steps. Rows are recorded at the bench's sampling rate with the target, the load cell
    reading and the true contact force.
    """
    rows: list[dict] = []
    controller.reset()
    with bench.session(hand, seed=seed) as s:
        s.add_load_cell(theta_contact, seed=seed + 1)
        s.place_finger(theta_contact - s.spec.closing_sign * bench.approach)
        dt = s.world.config.dt
        period = max(1, round(1.0 / (controller.rate * dt)))
        n_hold = s.world.config.steps(hold)
        reading = s.drive.read(s.name)
        last_motor, velocity = reading.motor, 0.0
        step = 0
        for k, target in enumerate(targets):
            for i in range(n_hold):
                if step % period == 0:
                    reading = s.drive.read(s.name)
                    velocity = (reading.motor - last_motor) / (period * dt) if step else 0.0
                    last_motor = reading.motor
                    command = min(target, ramp * (i + 1) * dt) if k == 0 else target
                    u = controller.update(command, reading.motor, velocity, reading.theta)
                    s.drive.command(s.name, u)
                s.step(1)
                step += 1
                if step % bench.sample_every == 0:
                    row = s.sample()
                    row.update(
                        {
                            "controller": label,
                            "posture_rad": float(theta_contact),
                            "target_n": float(target),
                            "target_index": k,
                            "time_in_target_s": (i + 1) * dt,
                            "estimate_n": controller.estimate_,
                        }
                    )
                    rows.append(row)
    from handsim.glove.bench import _rows_to_table

    return _rows_to_table(rows)


def control_metrics(table: Table, settle: float = 0.5) -> dict:
    """MSE (N²) of the load cell reading and of the true contact force against the
    target: over every sample, and after ``settle`` s in each target."""
    y_t = np.asarray(table["target_n"], float)
    steady = np.asarray(table["time_in_target_s"], float) > settle
    out = {}
    for name, col in (("load_cell", "load_cell_n"), ("contact", "contact_force_n")):
        err = np.asarray(table[col], float) - y_t
        out[f"mse_{name}_all_n2"] = float(np.mean(err**2))
        out[f"mse_{name}_steady_n2"] = float(np.mean(err[steady] ** 2))
    out["n_samples"] = len(y_t)
    return out
