"""The energy planner's learned model: key parts, pose vectors, regression forests,
the pose prior (eq. 4) and the model file (a plain ``.npz``, see docs/energy.md)."""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from handsim.errors import HandsimError
from handsim.hand import KEYPOINT_NAMES
from planners import features as feat

PARTS = KEYPOINT_NAMES
#: Eq. (5) groups: forces of the first group are compared with those of the second.
GROUP_FINGERS = ("index_tip", "middle_tip", "ring_tip", "little_tip")
GROUP_OPPOSED = ("thumb_tip", "palm_centre", "palm_forward")
#: 3-finger symmetry pairs (joint, its middle-finger counterpart). middle_abd is fixed
#: at 0 in hand15, so abduction has no counterpart.
SYMMETRY_PAIRS = (
    ("ring_mcp", "middle_mcp"),
    ("ring_pip", "middle_pip"),
    ("little_mcp", "middle_mcp"),
    ("little_pip", "middle_pip"),
)
TILT_NAMES = ("tilt_x", "tilt_y", "tilt_z")

#: τ with exp(−(2 cm)² / τ²) = 0.4.
TAU = 0.02 / np.sqrt(-np.log(0.4))
#: Lower bound of V in −log V (the paper's 0.1).
V_FLOOR = 0.1
#: Smallest standard deviation of a prior Gaussian (rad): few training grasps per
#: cluster would otherwise make the prior stiffer than the data warrant.
SIGMA_FLOOR = 0.1
#: Weight of the non-penetration residual in the θ solve, relative to w_dist.
MODEL_FORMAT = "handsim.energy_model/1"
DEFAULT_MODEL = "energy_default.npz"


# ====================================================================== rotations
def rot_z(psi) -> np.ndarray:
    """(…, 3, 3) rotations about the up axis."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros((*psi.shape, 3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out


def split_yaw(rotation: np.ndarray) -> tuple[float, np.ndarray]:
    """rotation = rot_z(ψ) @ tilt. ψ is the heading of the palm normal (palm −z)
    projected on the horizontal plane, or of the finger direction (+y) when the palm
    faces up or down."""
    r = np.asarray(rotation, dtype=float)
    d = -r[:, 2]
    if np.hypot(d[0], d[1]) < 0.3:
        d = r[:, 1]
    psi = float(np.arctan2(d[1], d[0]))
    return psi, rot_z(-psi) @ r


# ====================================================================== forests
@dataclass(frozen=True)
class Forest:
    """A regression forest as padded node arrays (T trees × N nodes); leaves have
    ``left == -1``. Prediction is the mean of the trees' leaf values."""

    left: np.ndarray  # (T, N) int32
    right: np.ndarray  # (T, N) int32
    feature: np.ndarray  # (T, N) int16
    threshold: np.ndarray  # (T, N) float64
    value: np.ndarray  # (T, N) float32

    @classmethod
    def from_sklearn(cls, model) -> Forest:
        trees = [e.tree_ for e in model.estimators_]
        n = max(t.node_count for t in trees)
        shape = (len(trees), n)
        left = np.full(shape, -1, np.int32)
        right = np.full(shape, -1, np.int32)
        feature = np.zeros(shape, np.int16)
        threshold = np.zeros(shape, np.float64)
        value = np.zeros(shape, np.float32)
        for i, t in enumerate(trees):
            k = t.node_count
            left[i, :k] = t.children_left
            right[i, :k] = t.children_right
            feature[i, :k] = np.maximum(t.feature, 0)
            threshold[i, :k] = t.threshold
            value[i, :k] = t.value[:, 0, 0]
        return cls(left, right, feature, threshold, value)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """(n,) predictions for features (n, F)."""
        x = np.asarray(x, dtype=float)
        n_trees = self.left.shape[0]
        rows = np.arange(n_trees)[:, None]
        node = np.zeros((n_trees, len(x)), dtype=np.int64)
        cols = np.arange(len(x))[None, :]
        while True:
            left = self.left[rows, node]
            active = left >= 0
            if not active.any():
                break
            f = self.feature[rows, node]
            go_left = x[cols, f] <= self.threshold[rows, node]
            nxt = np.where(go_left, left, self.right[rows, node])
            node = np.where(active, nxt, node)
        return self.value[rows, node].mean(axis=0).astype(float)


# ====================================================================== prior
@dataclass(frozen=True)
class PosePrior:
    """Eq. (4): per-cluster independent Gaussians and the symmetry Gaussians.

    names : (D,) pose-vector dimensions (15 joints, then the 3 tilt components).
    weights : (L,) cluster fractions; mu, sigma : (L, D).
    sym : (P, 2) indices (joint, middle-finger counterpart); sym_mu, sym_sigma : (P,).
    """

    names: tuple[str, ...]
    weights: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    sym: np.ndarray
    sym_mu: np.ndarray
    sym_sigma: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.names) - 3

    def cluster_terms(self, x: np.ndarray) -> np.ndarray:
        """(N, L) Σ_i (x_i − μ_i^l)² / (σ_i^l)² for pose vectors (N, D)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return (((x[:, None, :] - self.mu[None]) / self.sigma[None]) ** 2).sum(axis=2)

    def symmetry_term(self, x: np.ndarray) -> np.ndarray:
        """(N,) Σ_pairs (|θ_i − θ_sym| − μ_sym)² / σ_sym²."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if len(self.sym) == 0:
            return np.zeros(len(x))
        d = np.abs(x[:, self.sym[:, 0]] - x[:, self.sym[:, 1]])
        return (((d - self.sym_mu) / self.sym_sigma) ** 2).sum(axis=1)

    def energy(self, x: np.ndarray) -> np.ndarray:
        """E_pose (N,) of eq. (4) (the symmetry term does not depend on the cluster)."""
        return self.cluster_terms(x).min(axis=1) + self.symmetry_term(x)

    def sample(self, n: int, rng: np.random.Generator, lower=None, upper=None):
        """(n, D) pose vectors and (n,) cluster labels; joints clipped to the limits."""
        labels = rng.choice(len(self.weights), size=n, p=self.weights)
        x = self.mu[labels] + self.sigma[labels] * rng.standard_normal((n, len(self.names)))
        if lower is not None:
            j = self.n_joints
            x[:, :j] = np.clip(x[:, :j], lower, upper)
        return x, labels

    @classmethod
    def fit(
        cls, x: np.ndarray, names: tuple[str, ...], n_clusters: int = 3, seed: int = 0
    ) -> PosePrior:
        from sklearn.cluster import KMeans

        x = np.asarray(x, dtype=float)
        if len(x) < 1:
            raise HandsimError("the pose prior needs at least one training pose")
        k = int(min(n_clusters, len(x)))
        if k > 1:
            labels = KMeans(n_clusters=k, n_init=10, random_state=seed).fit_predict(x)
        else:
            labels = np.zeros(len(x), dtype=int)
        mu, sigma, w = [], [], []
        for c in range(k):
            xc = x[labels == c]
            if len(xc) == 0:
                continue
            mu.append(xc.mean(axis=0))
            sigma.append(np.maximum(xc.std(axis=0), SIGMA_FLOOR))
            w.append(len(xc))
        idx = {n: i for i, n in enumerate(names)}
        sym = np.array(
            [(idx[a], idx[b]) for a, b in SYMMETRY_PAIRS if a in idx and b in idx], dtype=int
        ).reshape(-1, 2)
        d = np.abs(x[:, sym[:, 0]] - x[:, sym[:, 1]]) if len(sym) else np.zeros((len(x), 0))
        return cls(
            names=tuple(names),
            weights=np.array(w, float) / float(np.sum(w)),
            mu=np.array(mu),
            sigma=np.array(sigma),
            sym=sym,
            sym_mu=d.mean(axis=0),
            sym_sigma=np.maximum(d.std(axis=0), SIGMA_FLOOR),
        )


def pose_vector(q: np.ndarray, world_from_palm: np.ndarray) -> np.ndarray:
    """(18,) joints followed by the wrist tilt (rotation vector, yaw removed)."""
    _, tilt = split_yaw(np.asarray(world_from_palm)[:3, :3])
    return np.r_[np.asarray(q, dtype=float), Rotation.from_matrix(tilt).as_rotvec()]


# ====================================================================== model
@dataclass(frozen=True)
class EnergyModel:
    """The learned interaction model: forests V_p, unassigned statistics, pose prior.

    forests : part -> Forest, or None for a part never in contact in training (V = 0).
    unassigned_v : (7,) M_(ground or unassigned) / M per part.
    """

    forests: dict[str, Forest | None]
    unassigned_v: np.ndarray
    prior: PosePrior
    feature_names: tuple[str, ...] = feat.FEATURE_NAMES
    metadata: dict[str, Any] = field(default_factory=dict)

    def predict(self, features: np.ndarray) -> np.ndarray:
        """(7, n) V_p at samples with features (n, F), clipped to [0, 1]."""
        features = np.asarray(features, dtype=float)
        if features.ndim != 2 or features.shape[1] != len(self.feature_names):
            raise HandsimError(
                f"features must be (n, {len(self.feature_names)}), got {features.shape}"
            )
        out = np.zeros((len(PARTS), len(features)))
        for i, p in enumerate(PARTS):
            f = self.forests.get(p)
            if f is not None:
                out[i] = f.predict(features)
        return np.clip(out, 0.0, 1.0)

    def save(self, path: str | Path) -> None:
        """Write the model as a compressed ``.npz`` (no pickles)."""
        arrays: dict[str, np.ndarray] = {}
        for p, f in self.forests.items():
            if f is None:
                continue
            for name in ("left", "right", "feature", "threshold", "value"):
                arrays[f"forest/{p}/{name}"] = getattr(f, name)
        pr = self.prior
        arrays.update(
            {
                "unassigned_v": self.unassigned_v,
                "prior/weights": pr.weights,
                "prior/mu": pr.mu,
                "prior/sigma": pr.sigma,
                "prior/sym": pr.sym,
                "prior/sym_mu": pr.sym_mu,
                "prior/sym_sigma": pr.sym_sigma,
            }
        )
        header = {
            "format": MODEL_FORMAT,
            "parts": list(PARTS),
            "feature_names": list(self.feature_names),
            "prior_names": list(pr.names),
            "metadata": self.metadata,
        }
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> EnergyModel:
        path = Path(path)
        if not path.is_file():
            raise HandsimError(f"energy model file not found: {path}")
        try:
            data = np.load(path, allow_pickle=False)
            header = json.loads(bytes(data["header"]).decode())
        except (OSError, ValueError, KeyError) as exc:
            raise HandsimError(f"{path} is not an energy model (.npz): {exc}") from None
        if header.get("format") != MODEL_FORMAT:
            raise HandsimError(
                f"{path}: model format must be {MODEL_FORMAT!r}, got {header.get('format')!r}"
            )
        forests: dict[str, Forest | None] = {}
        for p in PARTS:
            key = f"forest/{p}/left"
            if key in data:
                forests[p] = Forest(
                    *(
                        data[f"forest/{p}/{n}"]
                        for n in ("left", "right", "feature", "threshold", "value")
                    )
                )
            else:
                forests[p] = None
        prior = PosePrior(
            names=tuple(header["prior_names"]),
            weights=data["prior/weights"],
            mu=data["prior/mu"],
            sigma=data["prior/sigma"],
            sym=data["prior/sym"].astype(int).reshape(-1, 2),
            sym_mu=data["prior/sym_mu"],
            sym_sigma=data["prior/sym_sigma"],
        )
        return cls(
            forests=forests,
            unassigned_v=data["unassigned_v"],
            prior=prior,
            feature_names=tuple(header["feature_names"]),
            metadata=dict(header.get("metadata", {})),
        )


def default_model_path() -> Path:
    return Path(str(resources.files("planners").joinpath("data", DEFAULT_MODEL)))


@functools.lru_cache(maxsize=4)
def _load_cached(path: str, mtime: float) -> EnergyModel:
    return EnergyModel.load(path)


def resolve_model(model) -> EnergyModel:
    """An EnergyModel from None (the shipped default), a path, or a model."""
    if isinstance(model, EnergyModel):
        return model
    path = default_model_path() if model is None else Path(model)
    if not path.is_file():
        raise HandsimError(f"energy model file not found: {path}")
    return _load_cached(str(path.resolve()), path.stat().st_mtime)
