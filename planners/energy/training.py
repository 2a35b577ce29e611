"""Learning stage of the energy planner: an :class:`EnergyModel` from annotated grasps."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from handsim.errors import HandsimError
from planners import features as feat
from planners.energy.model import (
    PARTS,
    TAU,
    TILT_NAMES,
    EnergyModel,
    Forest,
    PosePrior,
    pose_vector,
)


def train_model(
    records,
    *,
    n_trees: int = 30,
    max_leaf_nodes: int = 256,
    min_samples_leaf: int = 5,
    n_clusters: int = 3,
    n_samples: int | None = None,
    seed: int = 0,
    objects: dict[str, Any] | None = None,
    joint_names: tuple[str, ...] | None = None,
    cache: dict[str, tuple] | None = None,
) -> EnergyModel:
    """Learn an EnergyModel from annotated grasps (planners.dataset.AnnotatedGrasp).

    objects : optional object-key -> object (anything with ``.mesh``) to avoid loading;
        otherwise ``handsim.objects.load`` loads each record's object (its mesh file,
        else its spec).
    n_samples : FPS samples per shape (default: 1000·A, capped as in planners.features).
    cache : optional dict reused across calls (object key -> samples, geodesic graph),
        e.g. by the leave-one-out evaluation.
    """
    records = list(records)
    if not records:
        raise HandsimError("train_model needs at least one annotated grasp")
    t0 = time.perf_counter()
    if joint_names is None:
        from handsim.hand import load_hand

        joint_names = load_hand("hand15").joint_names
    cache = {} if cache is None else cache
    rows, targets, n_unassigned, poses, used = _training_rows(
        records, dict(objects or {}), cache, seed, n_samples, joint_names
    )
    forests = _fit_forests(rows, targets, n_trees, max_leaf_nodes, min_samples_leaf, seed)
    names = (*joint_names, *TILT_NAMES)
    prior = PosePrior.fit(np.array(poses), names, n_clusters=n_clusters, seed=seed)
    meta = {
        "n_grasps": len(records),
        "objects": sorted(used),
        "n_trees": n_trees,
        "max_leaf_nodes": max_leaf_nodes,
        "n_clusters": n_clusters,
        "seed": seed,
        "tau_m": TAU,
        "train_time_s": round(time.perf_counter() - t0, 2),
    }
    return EnergyModel(forests, n_unassigned / len(records), prior, feat.FEATURE_NAMES, meta)


def _training_rows(records, objects, cache, seed, n_samples, joint_names):
    """Per part the feature rows and targets V = exp(−g² / τ²) of every shape sample,
    the count of records leaving each part unassigned, the pose vectors and the object
    keys used. ``cache`` (object key -> samples, geodesic graph) is filled as it goes."""
    from planners.dataset import GROUND, UNASSIGNED

    used: set[str] = set()
    rows: dict[str, list[np.ndarray]] = {p: [] for p in PARTS}
    targets: dict[str, list[np.ndarray]] = {p: [] for p in PARTS}
    n_unassigned = np.zeros(len(PARTS))
    poses = []
    for k, rec in enumerate(records):
        key = rec.object_key
        if key not in cache:
            obj = objects.get(key)
            if obj is None:
                obj = rec.load_object()
            samples = feat.surface_samples(obj.mesh, seed=seed, n=n_samples)
            cache[key] = (samples, feat.geodesic_graph(obj.mesh))
        samples, graph = cache[key]
        used.add(key)
        if rec.joint_names and tuple(rec.joint_names) != tuple(joint_names):
            raise HandsimError(
                f"record {k} ({rec.object}): joint_names differ from the hand's {joint_names}"
            )
        poses.append(pose_vector(rec.q, rec.world_from_palm))
        pts = []
        parts = []
        for i, p in enumerate(PARTS):
            a = rec.assignment(p)
            if isinstance(a, str):
                if a not in (GROUND, UNASSIGNED):
                    raise HandsimError(f"record {k}: bad assignment {a!r} for {p}")
                n_unassigned[i] += 1
            else:
                pts.append(a)
                parts.append(p)
        if pts:
            g = feat.geodesic_distances(graph, np.array(pts), samples.points)
            v = np.exp(-(g**2) / TAU**2)
            for p, vi in zip(parts, v, strict=True):
                rows[p].append(samples.features)
                targets[p].append(vi)
    return rows, targets, n_unassigned, poses, used


def _fit_forests(rows, targets, n_trees, max_leaf_nodes, min_samples_leaf, seed):
    """Part -> the regression forest V_p (None for a part never in contact)."""
    from sklearn.ensemble import RandomForestRegressor

    forests: dict[str, Forest | None] = {}
    for i, p in enumerate(PARTS):
        if not rows[p]:
            forests[p] = None
            continue
        x = np.vstack(rows[p])
        y = np.concatenate(targets[p])
        rf = RandomForestRegressor(
            n_estimators=n_trees,
            max_leaf_nodes=max_leaf_nodes,
            min_samples_leaf=min_samples_leaf,
            max_features=0.5,
            random_state=seed + i,
            n_jobs=1,
        )
        rf.fit(x, y)
        forests[p] = Forest.from_sklearn(rf)
    return forests
