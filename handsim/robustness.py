"""A cheap robustness predictor: will a planned grasp hold in physics?

The physics verdict (:func:`handsim.sim.validate.validate`, seconds per grasp) is what
a grasp is judged by; ranking a planner's candidates by it is physics in the loop
(:class:`handsim.pipeline.PhysicsRanked`). This module predicts it in about a
millisecond from what the planner already knows, so that candidates can be ranked
without simulating them.

Features (:func:`grasp_features`, :data:`FEATURES`), all from the Grasp, its contacts
and QualityReport, the hand and the object:

- wrench-space quality: ε (L1), log₁₀ GWS volume, the force-closure margin, and the
  largest and smallest minimum grip force per weight over the analysis' gravity
  directions (log₁₀; a grasp that needs many times the object's weight to resist one
  direction is weak there);
- contacts: their number, the number of distinct fingers, palm and thumb contact;
- geometry: the normals' spread (1 − the length of their mean), the smallest
  eigenvalue of their scatter (normals that span all three directions hold against
  all pushes), the enclosure (1 − the length of the mean unit direction from the
  centre of mass to the contacts), the contact centroid's offset from the centre of
  mass and the smallest distance of a contact from a sharp edge of the mesh (both
  divided by the object's bounding radius);
- the exact penetration (mm) and the object's mass and largest and smallest extents.

The model (:class:`RobustnessModel`) is a scikit-learn pipeline (standardisation then
logistic regression, or gradient-boosted trees) fitted to the project's own simulated
verdicts, a table of features and outcomes (``handsim robustness build`` writes it,
:func:`fit` reads it). It predicts the probability that the strict ``disturb``
verdict holds.
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsim.errors import HandsimError
from handsim.grasp import Grasp

#: The feature columns, in order.
FEATURES = (
    "epsilon_l1",
    "log_gws_volume",
    "closure_margin",
    "log_grip_max",
    "log_grip_min",
    "n_contacts",
    "n_fingers",
    "palm_contact",
    "thumb_contact",
    "normal_spread",
    "normal_span",
    "enclosure",
    "centroid_offset",
    "edge_distance",
    "penetration_mm",
    "mass_kg",
    "extent_max_m",
    "extent_min_m",
)

#: A sharp edge: adjacent faces at least this far from coplanar (rad).
SHARP_EDGE_RAD = math.radians(40.0)

#: The estimators :func:`fit` knows.
MODELS = ("logistic", "boosting")


def _finger(link: str) -> str:
    return link.split("_", 1)[0]


def _log10(x: float, floor: float = 1e-9) -> float:
    return math.log10(max(float(x), floor)) if np.isfinite(x) else 3.0


def sharp_edges(mesh) -> np.ndarray:
    """(E, 2, 3) the mesh's edges whose faces meet at least :data:`SHARP_EDGE_RAD`
    from flat (m, object frame)."""
    angles = np.asarray(mesh.face_adjacency_angles)
    edges = np.asarray(mesh.face_adjacency_edges)[angles >= SHARP_EDGE_RAD]
    return np.asarray(mesh.vertices)[edges]


def _segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(P,) distance of each point to the nearest of the segments (E, 2, 3)."""
    if len(segments) == 0:
        return np.full(len(points), np.inf)
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("pij,ij->pi", ap, ab) / length2, 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=-1).min(axis=1)


def grasp_features(grasp: Grasp, obj, edges: np.ndarray | None = None) -> dict[str, float]:
    """The :data:`FEATURES` of one grasp of ``obj`` (contacts in the object frame,
    centre of mass at the origin). ``edges`` are ``sharp_edges(obj.mesh)``, computed
    when not given (pass them to score many grasps of one object)."""
    if not isinstance(grasp, Grasp):
        raise HandsimError(f"grasp must be a handsim.grasp.Grasp, got {type(grasp).__name__}")
    report, contacts = grasp.metrics, grasp.contacts
    if report is None or contacts is None or contacts.n == 0:
        raise HandsimError("a grasp needs its contacts and QualityReport to be scored")
    bounds = np.asarray(obj.bounds, float)
    extents = bounds[1] - bounds[0]
    radius = float(np.linalg.norm(np.asarray(obj.mesh.vertices), axis=1).max())
    points, normals = np.asarray(contacts.points), np.asarray(contacts.normals)
    links = [link for link in contacts.links if link]
    directions = points / np.maximum(np.linalg.norm(points, axis=1, keepdims=True), 1e-12)
    scatter = normals.T @ normals / len(normals)
    if edges is None:
        edges = sharp_edges(obj.mesh)
    edge = float(_segment_distance(points, edges).min()) / radius
    grip = np.asarray(report.grip_force_per_weight, float)
    grip = grip[np.isfinite(grip)] if grip.size else np.array([math.inf])
    return {
        "epsilon_l1": float(report.epsilon_l1),
        "log_gws_volume": _log10(report.gws_volume, 1e-12),
        "closure_margin": float(report.closure_margin),
        "log_grip_max": _log10(grip.max() if grip.size else math.inf),
        "log_grip_min": _log10(grip.min() if grip.size else math.inf),
        "n_contacts": float(contacts.n),
        "n_fingers": float(len({_finger(link) for link in links} - {"palm"})),
        "palm_contact": float(any(_finger(link) == "palm" for link in links)),
        "thumb_contact": float(any(_finger(link) == "thumb" for link in links)),
        "normal_spread": 1.0 - float(np.linalg.norm(normals.mean(axis=0))),
        "normal_span": float(np.linalg.eigvalsh(scatter)[0]),
        "enclosure": 1.0 - float(np.linalg.norm(directions.mean(axis=0))),
        "centroid_offset": float(np.linalg.norm(points.mean(axis=0))) / radius,
        "edge_distance": min(edge, 1.0),
        "penetration_mm": 1e3 * float(grasp.penetration or 0.0),
        "mass_kg": float(obj.mass),
        "extent_max_m": float(extents.max()),
        "extent_min_m": float(extents.min()),
    }


def feature_matrix(rows: Sequence[dict[str, float]]) -> np.ndarray:
    """(N, F) from feature dicts, columns in :data:`FEATURES` order."""
    return np.array([[float(r[name]) for name in FEATURES] for r in rows], dtype=float)


def _estimator(model: str, seed: int):
    from sklearn.ensemble import HistGradientBoostingClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    if model == "logistic":
        return make_pipeline(StandardScaler(), LogisticRegression(C=1.0, max_iter=2000))
    if model == "boosting":
        return HistGradientBoostingClassifier(
            max_depth=3, learning_rate=0.05, max_iter=200, l2_regularization=1.0, random_state=seed
        )
    raise HandsimError(f"model must be one of {list(MODELS)}, got {model!r}")


@dataclass(frozen=True)
class RobustnessModel:
    """A fitted predictor: ``probability(features)`` is P(the strict verdict holds)."""

    model: str
    estimator: object
    n_train: int
    n_objects: int

    def probability(self, features: np.ndarray | Sequence[dict[str, float]]) -> np.ndarray:
        """(N,) probabilities from a feature matrix (N, F) or feature dicts."""
        x = features if isinstance(features, np.ndarray) else feature_matrix(features)
        x = np.atleast_2d(np.asarray(x, float))
        if x.shape[1] != len(FEATURES):
            raise HandsimError(f"features must have {len(FEATURES)} columns, got {x.shape[1]}")
        return self.estimator.predict_proba(np.nan_to_num(x, nan=0.0))[:, 1]

    def score(self, grasps: Sequence[Grasp], obj) -> np.ndarray:
        """(N,) probabilities of grasps of one object."""
        edges = sharp_edges(obj.mesh)
        return self.probability([grasp_features(g, obj, edges) for g in grasps])


def fit(x: np.ndarray, y: np.ndarray, model: str = "logistic", seed: int = 0, groups=None):
    """A :class:`RobustnessModel` fitted to features ``x`` (N, F) and verdicts ``y``
    (N,) (1 = held); ``groups`` (N,) names each row's object (for the count only)."""
    x = np.nan_to_num(np.asarray(x, float), nan=0.0)
    y = np.asarray(y, int)
    if len(np.unique(y)) < 2:
        raise HandsimError("the training verdicts must contain both outcomes")
    est = _estimator(model, seed).fit(x, y)
    n_objects = len(set(groups)) if groups is not None else 0
    return RobustnessModel(model, est, len(y), n_objects)


def read_table(path: str | Path) -> tuple[np.ndarray, np.ndarray, list[str], list[dict]]:
    """Features (N, F), verdicts (N,), objects (N,) and the raw rows of a table written
    by ``handsim robustness build``."""
    path = Path(path)
    if not path.exists():
        raise HandsimError(f"no robustness table at {path}")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    missing = [n for n in (*FEATURES, "held", "object") if rows and n not in rows[0]]
    if missing or not rows:
        raise HandsimError(f"{path}: not a robustness table (missing {missing or 'rows'})")
    x = feature_matrix(rows)
    y = np.array([int(r["held"]) for r in rows])
    return x, y, [r["object"] for r in rows], rows


def grouped_auc(x, y, groups, model: str = "logistic", folds: int = 5, seed: int = 0):
    """ROC AUC of ``model`` on objects it was not trained on: grouped k-fold by object
    (scikit-learn GroupKFold); the out-of-fold probabilities pooled. Returns the AUC and
    the (N,) out-of-fold probabilities."""
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import GroupKFold

    x = np.nan_to_num(np.asarray(x, float), nan=0.0)
    y = np.asarray(y, int)
    out = np.full(len(y), np.nan)
    n_groups = len(set(groups))
    if n_groups < 2:
        raise HandsimError("grouped folds need grasps of at least two objects")
    for train, test in GroupKFold(n_splits=min(folds, n_groups)).split(x, y, groups):
        if len(np.unique(y[train])) < 2:
            out[test] = y[train].mean()
            continue
        out[test] = _estimator(model, seed).fit(x[train], y[train]).predict_proba(x[test])[:, 1]
    return float(roc_auc_score(y, out)), out


#: Where the shipped tables live: ``robustness_<hand>.csv``.
DATA_DIR = Path(__file__).resolve().parent / "data"


def table_path(hand: str) -> Path:
    """The shipped robustness table of a hand model."""
    return DATA_DIR / f"robustness_{hand}.csv"


@functools.lru_cache(maxsize=8)
def default_model(hand: str = "hand15", model: str = "logistic") -> RobustnessModel:
    """The predictor fitted to the shipped table of ``hand`` (cached per process;
    fitting takes well under a second, and fitting at load keeps the table, not a
    pickled estimator, the shipped artefact)."""
    path = table_path(hand)
    if not path.exists():
        raise HandsimError(
            f"no robustness table for hand {hand!r} ({path}); build one with "
            f"`handsim robustness build --hand {hand}`"
        )
    x, y, groups, _ = read_table(path)
    return fit(x, y, model, 0, groups)


def write_table(path: str | Path, rows: Sequence[dict], provenance: str) -> Path:
    """Write robustness rows as CSV, the first line a ``# provenance`` comment."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not rows:
        raise HandsimError("no rows to write: every planner run failed")
    with path.open("w", newline="") as f:
        f.write(f"# {provenance}\n")
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def top1_rates(rows: Sequence[dict], probs: np.ndarray) -> dict[str, float]:
    """Over the (object, seed) groups of a table: how often the planner's own first
    grasp held, how often the grasp with the highest ``probs`` held, and how often
    any grasp held (the best a ranking can do)."""
    groups: dict[tuple[str, str], list[int]] = {}
    for i, r in enumerate(rows):
        groups.setdefault((r["object"], str(r["seed"])), []).append(i)
    held = np.array([int(r["held"]) for r in rows])
    planner = predictor = anyone = 0
    for idx in groups.values():
        first = min(idx, key=lambda i: int(rows[i]["rank"]))
        best = max(idx, key=lambda i: (probs[i], -int(rows[i]["rank"])))
        planner += held[first]
        predictor += held[best]
        anyone += held[idx].max()
    n = max(len(groups), 1)
    return {
        "groups": len(groups),
        "planner": planner / n,
        "predictor": predictor / n,
        "any": anyone / n,
    }


def evaluation_report(table=None, hand: str = "hand15", test=None) -> str:
    """Markdown: per model the ROC AUC on unseen objects (grouped 5-fold by object)
    and the top-1 hold rates of :func:`top1_rates` with out-of-fold probabilities;
    with ``test``, the same on that table with the model fitted to all of ``table``."""
    from sklearn.metrics import roc_auc_score

    path = Path(table) if table else table_path(hand)
    x, y, objects, rows = read_table(path)
    lines = [
        f"Robustness predictor on {path.name}: {len(y)} grasps of {len(set(objects))} "
        f"objects, {int(y.sum())} held ({y.mean():.1%}).",
        "",
        "| model | table | ROC AUC (unseen objects) | top-1 planner | top-1 predictor "
        "| some grasp |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    test_data = read_table(test) if test else None
    for model in MODELS:
        auc, oof = grouped_auc(x, y, objects, model)
        rates = top1_rates(rows, oof)
        lines.append(
            f"| {model} | {path.name} (5-fold by object) | {auc:.3f} | {rates['planner']:.1%} "
            f"| {rates['predictor']:.1%} | {rates['any']:.1%} |"
        )
        if test_data is not None:
            tx, ty, _, trows = test_data
            probs = fit(x, y, model, 0, objects).probability(tx)
            tauc = roc_auc_score(ty, probs) if len(np.unique(ty)) == 2 else math.nan
            t = top1_rates(trows, probs)
            lines.append(
                f"| {model} | {Path(test).name} (fitted to all of the first) | {tauc:.3f} "
                f"| {t['planner']:.1%} | {t['predictor']:.1%} | {t['any']:.1%} |"
            )
    return "\n".join(lines)
