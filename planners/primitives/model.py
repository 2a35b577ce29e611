"""The primitives model: hand primitives, one GMR reference per task, GPs per category.

:func:`fit_model` runs seed 003's pipeline on a trajectory set
(:class:`handsim.motion.primitives.TrajectorySet`): PCA of every posture (the whole
set), then per task (:mod:`planners.primitives.tasks`) each subject's mean movement
in synergy inputs, a GMM on (φ, w) with BIC-chosen components and its GMR reference
(:mod:`handsim.motion.gmr`), the reference's key values at :data:`KEY_PHASES`, and per
category the GPs from the shape descriptor to those key values
(:mod:`planners.primitives.gp`). :meth:`PrimitivesModel.predict` gives a new object's
trajectory with its predictive standard deviation.

The model file (``.npz``, format :data:`MODEL_FORMAT`, no pickles) stores the
primitives, every task's descriptor, reference and key values, and the GPs' fitted
hyper-parameters; loading refits the GPs with those hyper-parameters fixed (exact,
milliseconds). The shipped model (``planners/data/primitives_default.npz``) was made by
``handsim primitives fit --out planners/data/primitives_default.npz`` (provenance in
``planners/data/README_primitives.md``).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from handsim.errors import HandsimError
from handsim.motion.gmr import MAX_COMPONENTS, reference
from handsim.motion.primitives import (
    N_FRAMES,
    Primitives,
    TrajectorySet,
    fit_primitives,
    from_motions,
)
from handsim.motion.synth import TrajectoryGenerator
from handsim.objects import catalogue_specs, load
from handsim.objects.curvature import FEATURE_NAMES, ShapeFeatures, shape_features
from planners.primitives.gp import TrajectoryGP, fit_gp
from planners.primitives.tasks import (
    PARTNER,
    Task,
    dataset_objects,
    dataset_tasks,
    seed_table,
    seed_tasks,
)

MODEL_FORMAT = "handsim-primitives-1"
DEFAULT_MODEL = "primitives_default.npz"
#: Phases at which a reference trajectory is summarised for the GPs.
KEY_PHASES = np.linspace(0.0, 1.0, 11)
#: A category with fewer training objects than this borrows its partner's.
MIN_OBJECTS = 3


@dataclass(frozen=True)
class Prediction:
    """A predicted trajectory: key values (P, k) and their standard deviation at
    ``key_phases`` (P,), the category whose GPs made it and the tasks they learnt from."""

    key_phases: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    category: int
    members: tuple[int, ...]

    def dense(self, phase: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
        """(T, k) the trajectory at ``phase`` (T,): shape-preserving cubic (PCHIP)
        through the key values, plus ``offset`` (P, k) if given (a draw)."""
        key = self.mean if offset is None else self.mean + offset
        return PchipInterpolator(self.key_phases, key, axis=0)(np.asarray(phase, float))


@dataclass(frozen=True)
class PrimitivesModel:
    """What :func:`fit_model` learns (see the module docstring).

    tasks : the n tasks; features (n, f); phase (F,); mean, sd (n, F, k): each task's
    GMR reference and band; key (n, P, k) its key values; n_components (n,) and bic
    (n, max) of its GMM; thetas : category -> (k, n_theta) GP hyper-parameters.
    """

    primitives: Primitives
    tasks: tuple[Task, ...]
    features: np.ndarray
    phase: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    key: np.ndarray
    n_components: np.ndarray
    bic: np.ndarray
    thetas: dict[int, np.ndarray]
    key_phases: np.ndarray = field(default_factory=lambda: KEY_PHASES.copy())
    min_objects: int = MIN_OBJECTS
    metadata: dict[str, Any] = field(default_factory=dict)
    _gps: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def categories(self) -> np.ndarray:
        return np.array([t.category for t in self.tasks])

    def members(self, category: int, exclude: int | None = None) -> tuple[int, ...]:
        """Task indices a category's GPs learn from (:func:`category_members`)."""
        return category_members(self.categories, category, self.min_objects, exclude)

    def gp(self, category: int) -> TrajectoryGP:
        """The category's GPs, refitted once from the stored hyper-parameters."""
        if category not in self._gps:
            if category not in self.thetas:
                raise HandsimError(f"the model has no GP for category {category}")
            idx = list(self.members(category))
            self._gps[category] = fit_gp(
                self.features[idx], self.key[idx], thetas=self.thetas[category]
            )
        return self._gps[category]

    def predict(
        self, features: ShapeFeatures | np.ndarray, category: int | None = None
    ) -> Prediction:
        """A new object's trajectory from its descriptor (its own category unless given)."""
        if isinstance(features, ShapeFeatures):
            category = features.category if category is None else category
            features = features.vector
        if category is None:
            raise HandsimError("category must be given with a bare descriptor vector")
        mean, sd = self.gp(category).predict(features)
        return Prediction(self.key_phases, mean[0], sd[0], category, self.members(category))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        p = self.primitives
        header = {
            "format": MODEL_FORMAT,
            "feature_names": list(FEATURE_NAMES),
            "tasks": [[t.object, t.grasp_id, t.category] for t in self.tasks],
            "categories": sorted(self.thetas),
            "min_objects": self.min_objects,
            "metadata": self.metadata,
        }
        arrays = {
            "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
            **{
                f"prim/{n}": getattr(p, n)
                for n in ("lower", "upper", "centre", "components", "variance", "variance_ratio")
            },
            "prim/n_samples": np.array(p.n_samples),
            **{
                n: getattr(self, n)
                for n in (
                    "features",
                    "phase",
                    "mean",
                    "sd",
                    "key",
                    "n_components",
                    "bic",
                    "key_phases",
                )
            },
            **{f"theta/{c}": th for c, th in self.thetas.items()},
        }
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> PrimitivesModel:
        path = Path(path)
        if not path.is_file():
            raise HandsimError(f"primitives model file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(bytes(z["header"]).decode())
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, KeyError) as exc:
            raise HandsimError(f"{path} is not a primitives model (.npz): {exc}") from None
        if header.get("format") != MODEL_FORMAT:
            raise HandsimError(
                f"{path}: format must be {MODEL_FORMAT!r}, got {header.get('format')!r}"
            )
        prim = Primitives(
            *(
                data[f"prim/{n}"]
                for n in ("lower", "upper", "centre", "components", "variance", "variance_ratio")
            ),
            n_samples=int(data["prim/n_samples"]),
        )
        return cls(
            primitives=prim,
            tasks=tuple(Task(o, int(g), int(c)) for o, g, c in header["tasks"]),
            **{
                n: data[n]
                for n in (
                    "features",
                    "phase",
                    "mean",
                    "sd",
                    "key",
                    "n_components",
                    "bic",
                    "key_phases",
                )
            },
            thetas={int(c): data[f"theta/{c}"] for c in header["categories"]},
            min_objects=int(header["min_objects"]),
            metadata=dict(header["metadata"]),
        )


def category_members(
    categories: np.ndarray,
    category: int,
    min_objects: int = MIN_OBJECTS,
    exclude: int | None = None,
) -> tuple[int, ...]:
    """Indices of the tasks of ``category`` (less ``exclude``), with its
    :data:`~planners.primitives.tasks.PARTNER`'s added when fewer than ``min_objects``."""
    idx = [i for i, c in enumerate(categories) if c == category and i != exclude]
    if len(idx) < min_objects:
        idx += [i for i, c in enumerate(categories) if c == PARTNER[category] and i != exclude]
    return tuple(sorted(idx))


def default_model_path() -> Path:
    return Path(str(resources.files("planners").joinpath("data", DEFAULT_MODEL)))


@functools.lru_cache(maxsize=4)
def _load_cached(path: str, mtime: float) -> PrimitivesModel:
    return PrimitivesModel.load(path)


def resolve_model(model: str | Path | PrimitivesModel | None) -> PrimitivesModel:
    """A model from None (the shipped default), a path, or a model."""
    if isinstance(model, PrimitivesModel):
        return model
    path = default_model_path() if model is None else Path(model)
    if not path.is_file():
        raise HandsimError(f"primitives model file not found: {path}")
    return _load_cached(str(path.resolve()), path.stat().st_mtime)


# ---------------------------------------------------------------------- fitting
#: The task sets (planners.primitives.tasks): "seed" (the shipped model's) or "dataset".
PROTOCOLS = ("seed", "dataset")


def protocol_tasks(protocol: str) -> list[Task]:
    """The tasks of a task set, every object's category from its descriptor."""
    if protocol == "seed":
        objects = [spec.split(":", 1)[1] for spec in catalogue_specs()]
        return seed_tasks({o: catalogue_features(o).category for o in objects})
    if protocol == "dataset":
        return dataset_tasks({o: catalogue_features(o).category for o in dataset_objects()})
    raise HandsimError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")


def protocol_generator(protocol: str, n_subjects: int = 30, seed: int = 0) -> TrajectoryGenerator:
    """The synthetic generator of a task set: "dataset" the project's 99 pairs, "seed"
    the seed tasks' pairs on their shipped final postures."""
    if protocol == "dataset":
        return TrajectoryGenerator(n_subjects=n_subjects, seed=seed)
    pairs = [(t.grasp_id, t.object) for t in protocol_tasks(protocol)]
    return TrajectoryGenerator(n_subjects=n_subjects, seed=seed, pairs=pairs, table=seed_table())


def synthetic_set(gen: TrajectoryGenerator, noise_deg: float = 5.0) -> TrajectorySet:
    """A generator's movements as trajectories, with ``noise_deg`` glove noise (subject
    by subject, so the raw 100 Hz motions of only one subject are in memory at a time)."""
    parts = [
        from_motions(gen.subject_motions(i), gen.rate_hz, noise_deg, gen.seed)
        for i in range(1, gen.n_subjects + 1)
    ]
    return TrajectorySet(
        *(
            np.concatenate([getattr(p, n) for p in parts])
            for n in ("subject", "grasp_id", "object", "repetition", "q")
        )
    )


@functools.lru_cache(maxsize=64)
def catalogue_features(object_id: str) -> ShapeFeatures:
    """The shape descriptor of a catalogue object (``ycb:<id>``)."""
    obj = load(f"ycb:{object_id}")
    return shape_features(obj.mesh, obj.descriptor)


def task_sequences(ts: TrajectorySet, primitives: Primitives, task: Task) -> np.ndarray:
    """(S, F, k) each subject's mean movement of ``task`` in synergy inputs."""
    sel = ts.select((ts.object == task.object) & (ts.grasp_id == task.grasp_id))
    if sel.n == 0:
        raise HandsimError(f"no movement of grasp {task.grasp_id} on {task.object!r} in the set")
    w = primitives.to_inputs(sel.q)
    return np.stack([w[sel.subject == s].mean(axis=0) for s in np.unique(sel.subject)])


def fit_category(
    model_arrays: tuple[np.ndarray, np.ndarray, np.ndarray],
    category: int,
    min_objects: int,
    seed: int,
    exclude: int | None = None,
) -> TrajectoryGP:
    """The GPs of one category from (features, key values, categories) of the tasks."""
    features, key, categories = model_arrays
    idx = list(category_members(categories, category, min_objects, exclude))
    return fit_gp(features[idx], key[idx], seed=seed)


def fit_model(
    ts: TrajectorySet,
    tasks: list[Task],
    k: int = 4,
    n_components: int | None = None,
    max_components: int = MAX_COMPONENTS,
    min_objects: int = MIN_OBJECTS,
    seed: int = 0,
    metadata: dict[str, Any] | None = None,
) -> PrimitivesModel:
    """Seed 003's pipeline on ``ts`` (module docstring) for ``tasks``: primitives of
    every posture in ``ts``; ``n_components`` None picks each task's GMM by BIC."""
    prim = fit_primitives(ts.postures(), k)
    tasks = tuple(tasks)
    phase = np.linspace(0.0, 1.0, ts.q.shape[1])
    refs = [
        reference(task_sequences(ts, prim, t), phase, n_components, max_components, seed)
        for t in tasks
    ]
    features = np.stack([catalogue_features(t.object).vector for t in tasks])
    key = np.stack([PchipInterpolator(phase, r.mean, axis=0)(KEY_PHASES) for r in refs])
    cats = np.array([t.category for t in tasks])
    thetas = {
        int(c): fit_category((features, key, cats), int(c), min_objects, seed).thetas
        for c in np.unique(cats)
    }
    bic = np.full((len(tasks), max_components), np.nan)
    for i, r in enumerate(refs):
        bic[i, : r.bic.size] = r.bic
    meta = {**(metadata or {}), "k": k, "n_trials": int(ts.n)}
    return PrimitivesModel(
        primitives=prim,
        tasks=tasks,
        features=features,
        phase=phase,
        mean=np.stack([r.mean for r in refs]),
        sd=np.stack([r.sd for r in refs]),
        key=key,
        n_components=np.array([r.gmm.n_components for r in refs]),
        bic=bic,
        thetas=thetas,
        min_objects=min_objects,
        metadata=meta,
    )


__all__ = [
    "DEFAULT_MODEL",
    "KEY_PHASES",
    "MODEL_FORMAT",
    "N_FRAMES",
    "Prediction",
    "PrimitivesModel",
    "catalogue_features",
    "category_members",
    "default_model_path",
    "fit_model",
    "protocol_generator",
    "protocol_tasks",
    "resolve_model",
    "synthetic_set",
    "task_sequences",
]
