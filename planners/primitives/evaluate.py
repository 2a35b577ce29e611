"""The issue's evaluation of the primitives model: leave-one-object-out prediction and
category discovery.

- :func:`leave_one_out`: for every task, the GPs of its category are refitted (the
  hyper-parameters optimised again) without it and predict its trajectory from its
  descriptor; the prediction is compared with the task's own GMR reference — RMS
  synergy-input error over the trajectory, joint-angle error at the final posture
  (mean absolute over the 15 joints and the largest), and whether the GP's ±2σ band
  covers each key value. A category-mean predictor (the mean of the same training
  tasks' key values) is scored beside it. The primitives themselves are not refitted:
  the PCA of every posture of the set stays, as in the seed's analysis.
- :func:`discover_categories`: the per-object reference trajectories (key values)
  clustered by Ward's agglomerative clustering into as many clusters as the seed has
  categories, and the contingency table against the seed's categories with the
  adjusted Rand index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from sklearn.cluster import AgglomerativeClustering
from sklearn.metrics import adjusted_rand_score

from handsim.objects.descriptor import CATEGORIES
from planners.primitives.model import PrimitivesModel, category_members, fit_category


@dataclass(frozen=True)
class LooRow:
    """One held-out task: errors of the GP and of the category mean."""

    object: str
    grasp_id: int
    category: int
    n_train: int
    rms_w: float  #: RMS synergy-input error over the trajectory (normalised units)
    final_joint_deg: float  #: mean |Δq| over the 15 joints at the final posture (deg)
    final_joint_max_deg: float  #: the largest joint error at the final posture (deg)
    coverage: float  #: share of the key values inside the GP's ±2σ band
    mean_sd: float  #: mean predictive standard deviation over the key values
    baseline_rms_w: float  #: the category mean's RMS synergy-input error
    baseline_final_joint_deg: float  #: the category mean's final-posture error (deg)


def _errors(model: PrimitivesModel, i: int, key_pred: np.ndarray) -> tuple[float, float, float]:
    dense = PchipInterpolator(model.key_phases, key_pred, axis=0)(model.phase)
    rms = float(np.sqrt(np.mean((dense - model.mean[i]) ** 2)))
    prim = model.primitives
    dq = np.degrees(np.abs(prim.to_joints(dense[-1]) - prim.to_joints(model.mean[i, -1])))
    return rms, float(dq.mean()), float(dq.max())


def leave_one_out(model: PrimitivesModel, seed: int = 0) -> list[LooRow]:
    """One :class:`LooRow` per task whose category keeps at least 2 training tasks."""
    cats = model.categories
    rows = []
    for i, task in enumerate(model.tasks):
        idx = list(category_members(cats, task.category, model.min_objects, exclude=i))
        if len(idx) < 2:
            continue
        gp = fit_category(
            (model.features, model.key, cats), task.category, model.min_objects, seed, exclude=i
        )
        mean, sd = gp.predict(model.features[i])
        mean, sd = mean[0], sd[0]
        inside = np.abs(model.key[i] - mean) <= 2.0 * sd
        rms, final, final_max = _errors(model, i, mean)
        b_rms, b_final, _ = _errors(model, i, model.key[idx].mean(axis=0))
        rows.append(
            LooRow(
                task.object,
                task.grasp_id,
                task.category,
                len(idx),
                rms,
                final,
                final_max,
                float(inside.mean()),
                float(sd.mean()),
                b_rms,
                b_final,
            )
        )
    return rows


def category_summary(rows: list[LooRow]) -> list[dict[str, float | int | str]]:
    """Per category (and "all"): tasks, median final-posture error, median RMS error,
    2σ coverage, and the category-mean baseline's medians."""
    out = []
    groups = {c: [r for r in rows if r.category == c] for c in sorted({r.category for r in rows})}
    groups["all"] = rows
    for c, rs in groups.items():
        if not rs:
            continue
        out.append(
            {
                "category": c if c == "all" else f"{c} {CATEGORIES[c - 1]}",
                "tasks": len(rs),
                "median_final_joint_deg": float(np.median([r.final_joint_deg for r in rs])),
                "median_rms_w": float(np.median([r.rms_w for r in rs])),
                "coverage_2sd": float(np.mean([r.coverage for r in rs])),
                "baseline_median_final_joint_deg": float(
                    np.median([r.baseline_final_joint_deg for r in rs])
                ),
                "baseline_median_rms_w": float(np.median([r.baseline_rms_w for r in rs])),
            }
        )
    return out


@dataclass(frozen=True)
class Discovery:
    """Clusters of the per-object trajectories against the seed's categories.

    labels : (n,) cluster of each task (0-based, ordered by the first task in each);
    table : (5, n_clusters) counts, rows the seed's categories 1..5; ari : the
    adjusted Rand index of clusters vs categories (1 = the same partition, ~0 = chance).
    """

    labels: np.ndarray
    table: np.ndarray
    ari: float


def discover_categories(model: PrimitivesModel, n_clusters: int = len(CATEGORIES)) -> Discovery:
    """Ward clustering of the tasks' key values as they are: the primitives are
    orthonormal in normalised joint space, so distances between trajectories are
    distances between the postures they reconstruct (within the k primitives)."""
    x = model.key.reshape(len(model.tasks), -1)
    raw = AgglomerativeClustering(n_clusters=n_clusters, linkage="ward").fit_predict(x)
    first = {}
    for lab in raw:
        first.setdefault(int(lab), len(first))
    labels = np.array([first[int(lab)] for lab in raw])
    cats = model.categories
    table = np.zeros((len(CATEGORIES), n_clusters), dtype=int)
    for c, lab in zip(cats, labels, strict=True):
        table[c - 1, lab] += 1
    return Discovery(labels, table, float(adjusted_rand_score(cats, labels)))
