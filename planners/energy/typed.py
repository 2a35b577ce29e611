"""The energy planner told the grasp type, as seed 004 runs it, or guessing it.

Seed 004 trains and tests within one grasp type. :func:`type_model` is the model of
one Feix type: :func:`planners.energy.training.train_model` on the reference grasps of
that type that held in physics (:mod:`planners.energy.references`, the shipped
``planners/data/energy_type_references.jsonl``), trained on first use and kept for the
process (deterministic: seed 0, 30 trees).

Without a type the planner either keeps its pooled model (``grasp_type=None``) or
guesses (``grasp_type="auto"``, :func:`guess_types`): the nearest reference object by
shape — principal extents, compared on a log scale, i.e. by proportions and size —
gives its grasp types; the planner merges their grasps force closure first, then by ε
(energies of different type models are on different scales).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from handsim.errors import HandsimError
from handsim.motion.taxonomy import check_grasp_id, grasp_name
from handsim.objects import load
from planners.closing import object_frame
from planners.dataset import AnnotatedGrasp, read_jsonl
from planners.energy.model import EnergyModel
from planners.energy.references import DEFAULT_PATH, by_type, held_only
from planners.energy.training import train_model

#: Training settings of the per-type models.
TREES = 30
SEED = 0


@functools.lru_cache(maxsize=4)
def _references(path: str, mtime: float) -> dict[int, tuple[AnnotatedGrasp, ...]]:
    return {g: tuple(r) for g, r in by_type(held_only(read_jsonl(path))).items()}


def _file(path: str | Path | None) -> tuple[str, float]:
    """(resolved path, modification time) of a reference file: the caches' key."""
    p = Path(path) if path is not None else DEFAULT_PATH
    if not p.is_file():
        raise HandsimError(f"reference grasp file not found: {p}")
    return str(p.resolve()), p.stat().st_mtime


def references(path: str | Path | None = None) -> dict[int, tuple[AnnotatedGrasp, ...]]:
    """Feix type -> its reference grasps that held (types without one are absent)."""
    return _references(*_file(path))


def check_type(grasp_type, path: str | Path | None = None) -> int:
    """A Feix number with references in ``path``, or an error listing those there are."""
    if isinstance(grasp_type, bool) or not isinstance(grasp_type, int | np.integer):
        raise HandsimError(
            "grasp_type must be None (the pooled model), 'auto' (guessed from the shape) or "
            f"a Feix grasp number 1..33, got {grasp_type!r}"
        )
    g = check_grasp_id(grasp_type, "grasp_type")
    refs = references(path)
    if g not in refs:
        have = ", ".join(f"{t} ({grasp_name(t)})" for t in refs)
        raise HandsimError(
            f"no reference grasp of type {g} ({grasp_name(g)}) held in physics; "
            f"types with references: {have}"
        )
    return g


@functools.lru_cache(maxsize=16)
def _model(grasp_type: int, path: str, mtime: float) -> EnergyModel:
    model = train_model(list(_references(path, mtime)[grasp_type]), n_trees=TREES, seed=SEED)
    model.metadata["grasp_type"] = grasp_type
    return model


def type_model(grasp_type, path: str | Path | None = None) -> EnergyModel:
    """The energy model trained on the held reference grasps of one type."""
    return _model(check_type(grasp_type, path), *_file(path))


def shape_key(obj) -> np.ndarray:
    """(3,) log principal extents (m), largest first: proportions and size."""
    _, extents = object_frame(obj)
    return np.log(np.maximum(np.asarray(extents, float), 1e-4))


@functools.lru_cache(maxsize=64)
def _object_shape(object_key: str) -> tuple[float, ...]:
    return tuple(shape_key(load(object_key)))


def guess_types(obj, path: str | Path | None = None) -> tuple[int, ...]:
    """The grasp types of the reference object nearest ``obj`` by :func:`shape_key`."""
    refs = references(path)
    owners: dict[str, set[int]] = {}
    for g, records in refs.items():
        for r in records:
            owners.setdefault(r.object_key, set()).add(g)
    if not owners:
        raise HandsimError("the reference grasp file holds no grasp that held")
    key = shape_key(obj)
    items = sorted(owners.items())
    dist = [float(np.linalg.norm(key - np.array(_object_shape(o)))) for o, _ in items]
    return tuple(sorted(items[int(np.argmin(dist))][1]))
