"""``handsim primitives evaluate``'s tables and plots for one task set.

:func:`evaluate_protocol` generates the task set's movements, fits the model on them
(timed), and writes into ``out``: ``variance.csv`` (the explained-variance curve,
pooled and per subject) and ``variance.png``; ``per_subject.csv`` (each subject's own
primitives: variance at k, the k the 87 % rule picks, principal-angle cosines to the
pooled primitives); ``gmr.csv`` (per task: the BIC-chosen component count, the BIC
curve, how closely the GMR mean follows the subjects' mean movement with that count
and with the seed's three); ``reference_<object>.png`` (Fig. 8A, one task per
category); ``loo.csv`` and ``loo_summary.csv``
(:func:`~planners.primitives.evaluate.leave_one_out`); ``held_out.png``;
``clusters.csv`` and ``contingency.csv``
(:func:`~planners.primitives.evaluate.discover_categories`). It returns the numbers
the summary quotes. Rendering the hand (the ±2σ pictures) is left to the caller:
planners never touch PyBullet.
"""

from __future__ import annotations

import csv
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from handsim.motion import primitives_plots as plots
from handsim.motion.gmr import MAX_COMPONENTS, reference
from handsim.motion.primitives import (
    SEED_VARIANCE,
    components_for,
    fit_per_subject,
    subspace_cosines,
)
from handsim.objects.descriptor import CATEGORIES
from planners.primitives.evaluate import category_summary, discover_categories, leave_one_out
from planners.primitives.model import (
    PrimitivesModel,
    fit_category,
    fit_model,
    protocol_generator,
    protocol_tasks,
    synthetic_set,
    task_sequences,
)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> Path:
    """Rows of dicts as a CSV with a header (floats to 6 significant digits)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in r.items()})
    return path


def _variance_tables(ts, model: PrimitivesModel, out: Path) -> dict[str, Any]:
    pooled = model.primitives
    per = fit_per_subject(ts, pooled.k)
    curves = np.array([np.cumsum(p.variance_ratio) for p in per.values()])
    rows = [
        {
            "components": n + 1,
            "pooled_explained_pct": 100 * float(np.cumsum(pooled.variance_ratio)[n]),
            "subject_min_pct": 100 * float(curves[:, n].min()),
            "subject_median_pct": 100 * float(np.median(curves[:, n])),
            "subject_max_pct": 100 * float(curves[:, n].max()),
        }
        for n in range(pooled.variance_ratio.size)
    ]
    write_csv(out / "variance.csv", rows)
    subj = []
    for s, p in per.items():
        cos = subspace_cosines(p, pooled)
        subj.append(
            {
                "subject": s,
                f"explained_k{pooled.k}_pct": 100 * p.explained,
                "k_for_87pct": components_for(p.variance_ratio, SEED_VARIANCE),
                "min_cosine_to_pooled": float(cos.min()),
                "mean_cosine_to_pooled": float(cos.mean()),
            }
        )
    write_csv(out / "per_subject.csv", subj)
    plots.variance_curve(pooled, per, out / "variance.png")
    return {
        "explained_pct": 100 * pooled.explained,
        "k_for_87pct": components_for(pooled.variance_ratio, SEED_VARIANCE),
        "subject_explained_pct": [r[f"explained_k{pooled.k}_pct"] for r in subj],
        "subject_k_for_87pct": [r["k_for_87pct"] for r in subj],
        "subject_min_cosine": [r["min_cosine_to_pooled"] for r in subj],
    }


def _gmr_tables(ts, model: PrimitivesModel, out: Path, seed: int) -> dict[str, Any]:
    rows = []
    shown: set[int] = set()
    for i, task in enumerate(model.tasks):
        seqs = task_sequences(ts, model.primitives, task)
        avg = seqs.mean(axis=0)
        three = reference(seqs, model.phase, 3, seed=seed)
        row = {
            "object": task.object,
            "grasp_id": task.grasp_id,
            "category": task.category,
            "n_components_bic": int(model.n_components[i]),
            "rms_to_subject_mean_bic": float(np.sqrt(np.mean((model.mean[i] - avg) ** 2))),
            "rms_to_subject_mean_3": float(np.sqrt(np.mean((three.mean - avg) ** 2))),
            "mean_band_sd": float(model.sd[i].mean()),
        }
        row.update({f"bic_{n + 1}": float(b) for n, b in enumerate(model.bic[i])})
        rows.append(row)
        if task.category not in shown:
            shown.add(task.category)
            ref = reference(seqs, model.phase, int(model.n_components[i]), seed=seed)
            title = (
                f"{task.object} (grasp {task.grasp_id}): {ref.gmm.n_components} components, ±2 sd"
            )
            plots.reference_band(ref, seqs, out / f"reference_{task.object}.png", title)
    write_csv(out / "gmr.csv", rows)
    counts = np.bincount(model.n_components, minlength=MAX_COMPONENTS + 1)[1:]
    return {
        "bic_components": {str(n + 1): int(c) for n, c in enumerate(counts)},
        "median_rms_bic": float(np.median([r["rms_to_subject_mean_bic"] for r in rows])),
        "median_rms_3": float(np.median([r["rms_to_subject_mean_3"] for r in rows])),
    }


def _loo_tables(model: PrimitivesModel, out: Path, seed: int) -> dict[str, Any]:
    rows = leave_one_out(model, seed)
    write_csv(out / "loo.csv", [asdict(r) for r in rows])
    summary = category_summary(rows)
    write_csv(out / "loo_summary.csv", summary)
    cases, cats = [], model.categories
    for c in sorted(set(cats)):
        i = int(np.flatnonzero(cats == c)[0])
        if not any(r.object == model.tasks[i].object for r in rows):
            continue
        gp = fit_category(
            (model.features, model.key, cats), int(c), model.min_objects, seed, exclude=i
        )
        mean, sd = gp.predict(model.features[i])
        cases.append((model.tasks[i].object, model.mean[i], mean[0], sd[0]))
    if cases:
        plots.held_out(model.phase, model.key_phases, cases, out / "held_out.png")
    return {"loo": summary}


def _clusters(model: PrimitivesModel, out: Path) -> dict[str, Any]:
    d = discover_categories(model)
    write_csv(
        out / "clusters.csv",
        [
            {
                "object": t.object,
                "grasp_id": t.grasp_id,
                "category": t.category,
                "cluster": int(c) + 1,
            }
            for t, c in zip(model.tasks, d.labels, strict=True)
        ],
    )
    table = [
        {
            "category": f"{c + 1} {CATEGORIES[c]}",
            **{f"cluster_{j + 1}": int(v) for j, v in enumerate(row)},
        }
        for c, row in enumerate(d.table)
    ]
    write_csv(out / "contingency.csv", table)
    return {"adjusted_rand_index": d.ari, "contingency": table}


def evaluate_protocol(
    protocol: str,
    out: str | Path,
    n_subjects: int = 30,
    seed: int = 0,
    k: int = 4,
    n_components: int | None = None,
) -> tuple[PrimitivesModel, dict[str, Any]]:
    """Fit and evaluate one task set (module docstring); the model and the numbers."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    gen = protocol_generator(protocol, n_subjects, seed)
    ts = synthetic_set(gen)
    t1 = time.perf_counter()
    tasks = protocol_tasks(protocol)
    model = fit_model(
        ts, tasks, k, n_components, seed=seed, metadata={"protocol": protocol, **gen.get_params()}
    )
    t2 = time.perf_counter()
    summary: dict[str, Any] = {
        "protocol": protocol,
        "trials": int(ts.n),
        "tasks": len(tasks),
        "subjects": n_subjects,
        "generate_time_s": t1 - t0,
        "fit_time_s": t2 - t1,
    }
    summary.update(_variance_tables(ts, model, out))
    summary.update(_gmr_tables(ts, model, out, seed))
    t3 = time.perf_counter()
    summary.update(_loo_tables(model, out, seed))
    summary["loo_time_s"] = time.perf_counter() - t3
    summary.update(_clusters(model, out))
    return model, summary
