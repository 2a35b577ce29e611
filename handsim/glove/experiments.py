"""The runs behind ``handsim glove identify | estimate | control | grasp``.

Each function takes the hand, the :class:`~handsim.glove.bench.Bench` (or the trial
settings) and an output folder, and writes CSV tables (units in the column names),
a markdown summary (identification.md, estimation.md, control.md, grasp.md) and PNG
plots there; each returns a dict of the headline numbers.
Progress is reported through an optional ``progress(done, total)`` callable (the CLI
passes a tqdm bar; the library never prints).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from handsim.glove.bench import Bench, load_cell_frame
from handsim.glove.control import (
    ForceController,
    control_metrics,
    lasso_models,
    model_based_models,
    static_force_run,
)
from handsim.glove.estimators import (
    BacklashModel,
    LassoPredictor,
    LeverTable,
    ModelBasedForce,
    lambda_sweep,
    mse,
    order_sweep,
    pick_lambda,
    pick_order,
    sensor_variance,
)
from handsim.glove.tables import Table, concat, markdown_table, read_csv, write_csv
from handsim.sim.actuators import encoder_step

log = logging.getLogger(__name__)

Progress = Callable[[int, int], None] | None


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _tick(progress: Progress, done: int, total: int) -> None:
    if progress is not None:
        progress(done, total)


# --- identify -------------------------------------------------------------------------


def identify(hand, bench: Bench, out, progress: Progress = None) -> dict:
    """No-load excitation → ``identification.csv``, the fitted backlash model
    (``backlash.json``), ``identification.png``."""
    out = Path(out)
    table = bench.identification(hand)
    _tick(progress, 1, 2)
    write_csv(out / "identification.csv", table)
    spec = bench.spec(hand)
    model = BacklashModel().fit(spec, table["motor_m"], table["theta_rad"], groups=table["set"])
    d_hat = model.predict_motor(table["theta_rad"], table["motor_velocity_mps"])
    result = {
        "finger": bench.finger,
        "alpha": model.alpha_,
        "p_push_mm": model.p_push_ * 1e3,
        "p_pull_mm": model.p_pull_ * 1e3,
        "dead_band_mm": model.width_ * 1e3,
        "dead_band_true_mm": spec.backlash * 1e3,
        "motor_rmse_mm": float(np.sqrt(mse(d_hat, table["motor_m"]))) * 1e3,
        "output_rmse_mm": model.rmse_output_ * 1e3,
        "beta_s_per_m": model.beta,
        "n_samples": len(table["time_s"]),
    }
    (out / "backlash.json").write_text(json.dumps(result, indent=1) + "\n")
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    th = np.degrees(table["theta_rad"])
    ax[0].plot(
        table["time_s"] - table["time_s"][0], table["motor_m"] * 1e3, lw=0.8, label="encoder"
    )
    ax[0].plot(
        table["time_s"] - table["time_s"][0], d_hat * 1e3, lw=0.8, label="backlash model (eq. 16)"
    )
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("motor position (mm)")
    ax[0].legend()
    ax[1].plot(table["motor_m"] * 1e3, th, lw=0.6, label="measured")
    th_model = np.degrees(model.predict_theta(table["motor_m"], table["set"], table["theta_rad"]))
    ax[1].plot(table["motor_m"] * 1e3, th_model, lw=0.6, label="model (eq. 15)")
    ax[1].set_xlabel("motor position (mm)")
    ax[1].set_ylabel(f"{spec.joint} angle (deg)")
    ax[1].legend()
    fig.suptitle(
        f"No-load backlash identification ({bench.finger}): dead band "
        f"{result['dead_band_mm']:.2f} mm (true {result['dead_band_true_mm']:.2f} mm)"
    )
    fig.tight_layout()
    fig.savefig(out / "identification.png", dpi=110)
    plt.close(fig)
    (out / "identification.md").write_text(
        "# Backlash identification (no load)\n\n"
        + markdown_table([result], digits=3)
        + "\nSinusoidal motor excitation, amplitudes "
        + ", ".join(f"{a * 1e3:g}" for a in bench.ident_amplitudes)
        + f" mm, {bench.ident_cycles} cycles each, {bench.ident_sets} sets.\n"
    )
    _tick(progress, 2, 2)
    return result


# --- estimate -------------------------------------------------------------------------


def _folds(table: Table) -> np.ndarray:
    """Cross-validation folds over the training runs: per posture, the k-th training
    repeat is fold k; a posture with a single training repeat is cut in two halves."""
    folds = np.zeros(len(table["time_s"]), int)
    train = table["split"] == "train"
    for t in np.unique(table["posture_rad"]):
        reps = sorted(set(table["repeat"][(table["posture_rad"] == t) & train]))
        for k, r in enumerate(reps):
            folds[(table["posture_rad"] == t) & (table["repeat"] == r)] = k
        if len(reps) == 1:
            idx = np.flatnonzero((table["posture_rad"] == t) & (table["repeat"] == reps[0]))
            folds[idx[len(idx) // 2 :]] = 1
    return folds


def pushes_table(hand, bench: Bench, out, progress: Progress = None) -> Table:
    """Run (or reuse) the load-cell pushes; ``pushes.csv`` in ``out``."""
    path = Path(out) / "pushes.csv"
    plan = bench.push_plan(hand)
    tables = []
    for j, run in enumerate(plan):
        tables.append(_rows(bench.push_run(hand, run, seed=bench.seed * 1000 + j)))
        _tick(progress, j + 1, len(plan))
    table = concat(tables)
    write_csv(path, table)
    return table


def _rows(rows):
    from handsim.glove.bench import _rows_to_table

    return _rows_to_table(rows)


def fit_estimators(hand, bench: Bench, ident: Table, pushes: Table, degrees=range(3, 21)):
    """Everything ``estimate`` computes, as plain data (used by ``control`` too).

    Long because the stages run in order in one place, sharing their state.
    """
    spec = bench.spec(hand)
    backlash = BacklashModel().fit(spec, ident["motor_m"], ident["theta_rad"], groups=ident["set"])
    normals = {
        float(t): load_cell_frame(hand, spec, float(t))[1] for t in np.unique(pushes["posture_rad"])
    }
    levers = LeverTable(hand, spec, normals)
    train = pushes["split"] == "train"
    test = ~train
    y = pushes["load_cell_n"]
    lever = levers(pushes["theta_rad"], pushes["posture_rad"])
    model = ModelBasedForce(backlash)
    y_mb = model.predict(
        pushes["motor_m"], pushes["motor_velocity_mps"], pushes["theta_rad"], lever
    )
    sensors = bench.sensor_spec()
    noise = sensor_variance(sensors.load_cell_resolution, sensors.load_cell_noise)
    folds = _folds(pushes)
    x = np.column_stack([pushes["motor_m"], pushes["theta_rad"]])
    f_order = order_sweep(x[train], y[train], x[test], y[test], folds[train], degrees)
    f_degree = pick_order(f_order)
    f_lambda = lambda_sweep(x[train], y[train], x[test], y[test], folds[train], f_degree)
    f_alpha = pick_lambda(f_lambda, noise)
    force_lasso = LassoPredictor(f_degree, f_alpha).fit(x[train], y[train])
    # motor position for a desired force: samples with a positive measured force (seed V-C)
    pos = y > 0
    xd = np.column_stack([y, pushes["theta_rad"]])
    d = pushes["motor_m"]
    m_tr, m_te = train & pos, test & pos
    enc = encoder_step(spec, sensors)
    enc_var = enc**2 / 12.0
    d_order = order_sweep(xd[m_tr], d[m_tr], xd[m_te], d[m_te], folds[m_tr], degrees, alpha=1e-7)
    d_degree = pick_order(d_order)
    d_lambda = lambda_sweep(xd[m_tr], d[m_tr], xd[m_te], d[m_te], folds[m_tr], d_degree)
    d_alpha = pick_lambda(d_lambda, enc_var)
    motor_lasso = LassoPredictor(d_degree, d_alpha).fit(xd[m_tr], d[m_tr])
    d_mb = model.predict_motor(y, pushes["theta_rad"], lever)
    y_mf = force_lasso.predict(x)
    d_mf = motor_lasso.predict(xd)
    summary = [
        {
            "quantity": "tip force (N²)",
            "method": "model-based (backlash + kinematics)",
            "mse_train": mse(y_mb[train], y[train]),
            "mse_test": mse(y_mb[test], y[test]),
            "order": "",
            "lambda": "",
            "active_features": "",
        },
        {
            "quantity": "tip force (N²)",
            "method": "model-free (LASSO)",
            "mse_train": mse(y_mf[train], y[train]),
            "mse_test": mse(y_mf[test], y[test]),
            "order": f_degree,
            "lambda": f"{f_alpha:.3g}",
            "active_features": f"{force_lasso.n_active_}/{force_lasso.n_features_}",
        },
        {
            "quantity": "motor position (mm²)",
            "method": "model-based (backlash + kinematics)",
            "mse_train": mse(d_mb[m_tr], d[m_tr]) * 1e6,
            "mse_test": mse(d_mb[m_te], d[m_te]) * 1e6,
            "order": "",
            "lambda": "",
            "active_features": "",
        },
        {
            "quantity": "motor position (mm²)",
            "method": "model-free (LASSO)",
            "mse_train": mse(d_mf[m_tr], d[m_tr]) * 1e6,
            "mse_test": mse(d_mf[m_te], d[m_te]) * 1e6,
            "order": d_degree,
            "lambda": f"{d_alpha:.3g}",
            "active_features": f"{motor_lasso.n_active_}/{motor_lasso.n_features_}",
        },
    ]
    predictions = {
        "time_s": pushes["time_s"],
        "posture_rad": pushes["posture_rad"],
        "repeat": pushes["repeat"],
        "split": pushes["split"],
        "load_cell_n": y,
        "contact_force_n": pushes["contact_force_n"],
        "force_model_based_n": y_mb,
        "force_model_free_n": y_mf,
        "motor_m": d,
        "motor_model_based_m": d_mb,
        "motor_model_free_m": d_mf,
    }
    return {
        "spec": spec,
        "backlash": backlash,
        "model_based": model,
        "levers": levers,
        "normals": normals,
        "force_lasso": force_lasso,
        "motor_lasso": motor_lasso,
        "force_order": f_order,
        "force_lambda": f_lambda,
        "motor_order": d_order,
        "motor_lambda": d_lambda,
        "summary": summary,
        "predictions": predictions,
        "noise_var": noise,
    }


def _sweep_table(rows, scale: float = 1.0) -> Table:
    return {
        "degree": np.array([r.degree for r in rows]),
        "lambda": np.array([r.alpha for r in rows]),
        "n_features": np.array([r.n_features for r in rows]),
        "n_active": np.array([r.n_active for r in rows]),
        "mse_train": np.array([r.mse_train for r in rows]) * scale,
        "mse_test": np.array([r.mse_test for r in rows]) * scale,
        "mse_cv": np.array([r.mse_cv for r in rows]) * scale,
    }


def _plot_sweep(ax, rows, x, xlabel, unit, scale=1.0, logx=False):
    xs = [getattr(r, x) for r in rows]
    ax.plot(xs, [r.mse_train * scale for r in rows], "o-", ms=3, label="train")
    ax.plot(xs, [r.mse_test * scale for r in rows], "s-", ms=3, label="test")
    ax.plot(xs, [r.mse_cv * scale for r in rows], "^--", ms=3, label="cross-validated (train)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"MSE ({unit})")
    if logx:
        ax.set_xscale("log")
    ax2 = ax.twinx()
    ax2.plot(xs, [r.n_active for r in rows], "k:", lw=1, label="active features")
    ax2.set_ylabel("active features")
    ax.legend(loc="upper right", fontsize=7)


def estimate(
    hand,
    bench: Bench,
    out,
    ident: Table | None = None,
    pushes: Table | None = None,
    progress: Progress = None,
) -> dict:
    """Load-cell pushes, both estimators, the order and λ sweeps → CSV, md, PNG."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if ident is None:
        path = out / "identification.csv"
        ident = read_csv(path) if path.is_file() else bench.identification(hand)
        if not path.is_file():
            write_csv(path, ident)
    if pushes is None:
        pushes = pushes_table(hand, bench, out, progress)
    fit = fit_estimators(hand, bench, ident, pushes)
    write_csv(out / "estimates.csv", fit["predictions"])
    write_csv(out / "force_order_sweep.csv", _sweep_table(fit["force_order"]))
    write_csv(out / "force_lambda_sweep.csv", _sweep_table(fit["force_lambda"]))
    write_csv(out / "motor_order_sweep_mm2.csv", _sweep_table(fit["motor_order"], 1e6))
    write_csv(out / "motor_lambda_sweep_mm2.csv", _sweep_table(fit["motor_lambda"], 1e6))
    summary = fit["summary"]
    ratio = summary[0]["mse_test"] / summary[1]["mse_test"]
    plt = _plt()
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    _plot_sweep(ax[0, 0], fit["force_order"], "degree", "highest polynomial order", "N²")
    ax[0, 0].set_title("force: order sweep (seed Fig. 17)")
    _plot_sweep(ax[0, 1], fit["force_lambda"], "alpha", "λ", "N²", logx=True)
    ax[0, 1].set_title(f"force: λ sweep at order {summary[1]['order']} (seed Fig. 18)")
    _plot_sweep(ax[1, 0], fit["motor_order"], "degree", "highest polynomial order", "mm²", 1e6)
    ax[1, 0].set_title("motor position: order sweep (seed Fig. 21)")
    _plot_sweep(ax[1, 1], fit["motor_lambda"], "alpha", "λ", "mm²", 1e6, logx=True)
    ax[1, 1].set_title(f"motor position: λ sweep at order {summary[3]['order']} (seed Fig. 22)")
    fig.tight_layout()
    fig.savefig(out / "sweeps.png", dpi=110)
    plt.close(fig)
    pred = fit["predictions"]
    test = pred["split"] == "test"
    fig, ax = plt.subplots(figsize=(12, 4))
    idx = np.flatnonzero(test)
    ax.plot(pred["load_cell_n"][idx], lw=0.8, color="k", label="load cell")
    ax.plot(pred["force_model_based_n"][idx], lw=0.8, label="model-based")
    ax.plot(pred["force_model_free_n"][idx], lw=0.8, label="model-free (LASSO)")
    ax.set_xlabel("test sample (postures in order, not time related)")
    ax.set_ylabel("tip force (N)")
    ax.legend()
    ax.set_title(
        f"Force prediction on the test runs: test MSE {summary[0]['mse_test']:.2f} "
        f"(model-based) vs {summary[1]['mse_test']:.2f} N² (model-free), {ratio:.1f}×"
    )
    fig.tight_layout()
    fig.savefig(out / "force_test.png", dpi=110)
    plt.close(fig)
    text = ["# Force and motor-position estimation (load-cell bench)\n"]
    text.append(markdown_table(summary, digits=3))
    text.append(
        f"\nModel-free vs model-based test MSE: {ratio:.1f}× lower "
        f"(seed 002: 1.46 / 0.25 = 5.8×).\n"
    )
    text.append(
        f"\nOrder picked: smallest within 5 % of the best cross-validated MSE; λ: "
        f"largest within the sensor variance ({fit['noise_var']:.4f} N² for force) "
        "of the best cross-validated MSE.\n"
    )
    (out / "estimation.md").write_text("\n".join(text))
    return {
        "summary": summary,
        "ratio_test": ratio,
        "fit": fit,
    }


# --- control --------------------------------------------------------------------------

CONTROL_POSTURES = tuple(np.radians([12.0, 19.0, 25.0]))


def control(
    hand,
    bench: Bench,
    out,
    fit: dict | None = None,
    postures=CONTROL_POSTURES,
    targets: Sequence[float] = (5.0, 6.0, 7.0, 8.0),
    hold: float = 2.0,
    progress: Progress = None,
) -> dict:
    """Static force control at every newton 5–8 N at several postures, both estimators."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if fit is None:
        ident_path, push_path = out / "identification.csv", out / "pushes.csv"
        ident = read_csv(ident_path) if ident_path.is_file() else bench.identification(hand)
        pushes = read_csv(push_path) if push_path.is_file() else pushes_table(hand, bench, out)
        fit = fit_estimators(hand, bench, ident, pushes)
    spec = fit["spec"]
    tables, rows = [], []
    total, done = 2 * len(postures), 0
    for theta in postures:
        normal = load_cell_frame(hand, spec, float(theta))[1]
        levers = LeverTable(hand, spec, {0: normal})

        def lever(t, levers=levers):
            return float(levers(t, 0)[0])

        for name, models in (
            ("model-free", lasso_models(fit["force_lasso"], fit["motor_lasso"])),
            ("model-based", model_based_models(fit["model_based"], lever)),
        ):
            ctrl = ForceController(*models)
            table = static_force_run(
                bench, hand, ctrl, float(theta), targets, hold, seed=bench.seed + done, label=name
            )
            tables.append(table)
            m = control_metrics(table)
            rows.append({"controller": name, "posture_deg": float(np.degrees(theta)), **m})
            done += 1
            _tick(progress, done, total)
    table = concat(tables)
    write_csv(out / "control.csv", table)
    overall = []
    for name in ("model-free", "model-based"):
        sub = {k: v[table["controller"] == name] for k, v in table.items()}
        overall.append({"controller": name, "posture_deg": "all", **control_metrics(sub)})
    rows += overall
    plt = _plt()
    fig, axes = plt.subplots(len(postures), 1, figsize=(10, 2.6 * len(postures)), squeeze=False)
    for ax, theta in zip(axes[:, 0], postures, strict=True):
        for name, style in (("model-free", "-"), ("model-based", "--")):
            m = (table["controller"] == name) & (np.abs(table["posture_rad"] - theta) < 1e-9)
            t = table["time_s"][m] - table["time_s"][m][0]
            ax.plot(t, table["load_cell_n"][m], style, lw=0.8, label=f"load cell, {name}")
        ax.plot(t, table["target_n"][m], "k", lw=1.2, label="target")
        ax.set_ylabel("force (N)")
        ax.set_title(f"posture {np.degrees(theta):.0f}°", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "control.png", dpi=110)
    plt.close(fig)
    cols = [
        "controller",
        "posture_deg",
        "mse_load_cell_all_n2",
        "mse_load_cell_steady_n2",
        "mse_contact_all_n2",
        "mse_contact_steady_n2",
        "n_samples",
    ]
    (out / "control.md").write_text(
        "# Static force control, every newton 5–8 N\n\n"
        + markdown_table(rows, cols, digits=3)
        + "\n`steady`: samples more than 0.5 s after each target change; `all`: every "
        "sample. Reference: the load cell reading (as the seed) and the simulated contact "
        "force. Seed 002: MSE 0.42 N² model-free.\n"
    )
    return {"rows": rows, "overall": overall}
