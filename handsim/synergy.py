"""Postural synergies: q = q̄ + S z over the 15 independent joint coordinates.

The built-in basis ``"santello"`` is the synergy matrix and mean posture shipped with
SynGrasp 2.2 (``utils/S_matrix.mat``, ``utils/qm.mat``), copied with its provenance
into ``urdf/hand15/santello_synergies_syngrasp.csv``. That table has 20 joint rows;
middle_abd is zero and every DIP row is exactly 2/3 of its PIP row, so it reduces to
15 rows without loss (:func:`reduce_coupled_table` checks this).

``fit`` learns a basis from any posture table with PCA (scikit-learn), keeping the
smallest number of components that explains a variance fraction (95 % by default,
the rule of seeds 000 and 001).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handsim.errors import AssetError, HandsimError
from handsim.hand import Hand, load_hand, model_dir

#: DIP = ratio * PIP in the synergy data and in the hand's coupling.
DIP_RATIO = 2.0 / 3.0


@dataclass(frozen=True)
class SynergyBasis:
    """A postural synergy basis.

    Attributes
    ----------
    mean : (15,) mean posture q̄ (rad).
    S : (15, k) synergy matrix; column i is synergy i (rad per unit z_i).
    joint_names : (15,) the independent joint coordinates the rows refer to.
    lower, upper : (15,) joint limits used by :meth:`to_joints` to clip (rad).
    explained_variance_ratio : (k,) when fitted by PCA, else empty.
    """

    mean: np.ndarray
    S: np.ndarray
    joint_names: tuple[str, ...]
    lower: np.ndarray = field(default_factory=lambda: np.full(15, -np.inf))
    upper: np.ndarray = field(default_factory=lambda: np.full(15, np.inf))
    explained_variance_ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    name: str = "custom"

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=float)
        s = np.asarray(self.S, dtype=float)
        n = len(self.joint_names)
        if mean.shape != (n,):
            raise HandsimError(f"mean must be ({n},), got {mean.shape}")
        if s.ndim != 2 or s.shape[0] != n or not 1 <= s.shape[1] <= n:
            raise HandsimError(f"S must be ({n}, k) with 1 <= k <= {n}, got {s.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(s))):
            raise HandsimError("mean and S must be finite")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "S", s)
        object.__setattr__(
            self, "lower", np.broadcast_to(np.asarray(self.lower, float), (n,)).copy()
        )
        object.__setattr__(
            self, "upper", np.broadcast_to(np.asarray(self.upper, float), (n,)).copy()
        )
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def k(self) -> int:
        """Number of synergy inputs."""
        return self.S.shape[1]

    def check_z(self, z, name: str = "z") -> np.ndarray:
        arr = np.asarray(z, dtype=float)
        if arr.shape[-1:] != (self.k,) or arr.ndim > 2:
            raise HandsimError(f"{name} must have {self.k} synergy values, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise HandsimError(f"{name} must be finite, got {arr.tolist()}")
        return arr

    def to_joints(self, z, clip: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """q = q̄ + S z, clipped to the joint limits.

        Parameters
        ----------
        z : (k,) or (N, k) synergy inputs.

        Returns
        -------
        q : (15,) or (N, 15) and ``clipped`` : bool (or (N,) bool), True where any
        joint had to be clipped.
        """
        z = self.check_z(z)
        q = self.mean + z @ self.S.T
        if not clip:
            return q, np.zeros(q.shape[:-1], dtype=bool)
        qc = np.clip(q, self.lower, self.upper)
        return qc, np.any(qc != q, axis=-1)

    def to_synergy(self, q) -> np.ndarray:
        """Least-squares projection z = argmin ||q̄ + S z - q|| for (15,) or (N, 15) q."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (len(self.joint_names),):
            raise HandsimError(
                f"q must have {len(self.joint_names)} joint values, got shape {q.shape}"
            )
        z, *_ = np.linalg.lstsq(self.S, (q - self.mean).T, rcond=None)
        return z.T

    def jacobian(self, hand_jacobian: np.ndarray) -> np.ndarray:
        """Underactuated Jacobian J_S = J S for J (..., 15) -> (..., k)."""
        j = np.asarray(hand_jacobian, dtype=float)
        if j.shape[-1] != self.S.shape[0]:
            raise HandsimError(f"hand Jacobian must have {self.S.shape[0]} columns, got {j.shape}")
        return j @ self.S

    def truncate(self, k: int) -> SynergyBasis:
        """The first ``k`` synergies."""
        n = len(self.joint_names)
        if not isinstance(k, int | np.integer) or not 1 <= k <= self.S.shape[1]:
            raise HandsimError(
                f"k must be an integer from 1 to {min(n, self.S.shape[1])}, got {k!r}"
            )
        evr = (
            self.explained_variance_ratio[:k]
            if self.explained_variance_ratio.size
            else self.explained_variance_ratio
        )
        return SynergyBasis(
            self.mean, self.S[:, :k], self.joint_names, self.lower, self.upper, evr, self.name
        )

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the basis as ``.npz`` or ``.json`` (chosen by suffix)."""
        path = Path(path)
        data = {
            "name": self.name,
            "joint_names": list(self.joint_names),
            "mean": self.mean.tolist(),
            "S": self.S.tolist(),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "explained_variance_ratio": self.explained_variance_ratio.tolist(),
        }
        if path.suffix == ".json":
            path.write_text(json.dumps(data, indent=1))
        elif path.suffix == ".npz":
            np.savez(path, **{k: np.asarray(v) for k, v in data.items()})
        else:
            raise HandsimError(f"basis file must end in .npz or .json, got {path.name!r}")
        return path

    @classmethod
    def load(cls, path: str | Path) -> SynergyBasis:
        """Read a basis written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise HandsimError(f"basis file not found: {path}")
        try:
            if path.suffix == ".json":
                d = json.loads(path.read_text())
            elif path.suffix == ".npz":
                with np.load(path, allow_pickle=False) as z:
                    d = {k: z[k] for k in z.files}
                d["name"] = str(d["name"])
            else:
                raise HandsimError(f"basis file must end in .npz or .json, got {path.name!r}")
            return cls(
                mean=np.asarray(d["mean"], float),
                S=np.asarray(d["S"], float),
                joint_names=tuple(str(n) for n in d["joint_names"]),
                lower=np.asarray(d["lower"], float),
                upper=np.asarray(d["upper"], float),
                explained_variance_ratio=np.asarray(d["explained_variance_ratio"], float),
                name=str(d["name"]),
            )
        except (KeyError, ValueError, OSError) as exc:
            if isinstance(exc, HandsimError):
                raise
            raise HandsimError(f"basis file {path} is malformed: {exc}") from exc


def read_posture_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    """Read a CSV with a header of joint names and one posture (rad) per row."""
    path = Path(path)
    if not path.is_file():
        raise HandsimError(f"posture table not found: {path}")
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise HandsimError(f"posture table {path} is empty") from None
        rows = []
        for lineno, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                rows.append([float(v) for v in row])
            except ValueError:
                raise HandsimError(
                    f"posture table {path} line {lineno}: non-numeric value in {row}"
                ) from None
            if len(rows[-1]) != len(header):
                raise HandsimError(
                    f"posture table {path} line {lineno}: {len(rows[-1])} values, "
                    f"header has {len(header)}"
                )
    return header, np.array(rows, dtype=float).reshape(-1, len(header))


def reduce_coupled_table(
    header: Sequence[str], values: np.ndarray, hand: Hand, atol: float = 1e-9, check: bool = True
) -> np.ndarray:
    """Map a table over joint names to the hand's 15 independent coordinates.

    A 20-column table (all revolute joints) is reduced through the coupling; with
    ``check`` it must satisfy DIP = 2/3 PIP and middle_abd = 0 to ``atol``.
    Raises naming the missing columns.
    """
    missing = [j for j in hand.joint_names if j not in header]
    if missing:
        raise HandsimError(
            f"posture table must have columns for joints {missing}; got {list(header)}"
        )
    col = {h: i for i, h in enumerate(header)}
    out = values[:, [col[j] for j in hand.joint_names]]
    if check:
        for name in hand.all_joint_names:
            if name in hand.joint_names or name not in col:
                continue
            expected = hand.expand(out)[:, hand.all_joint_names.index(name)]
            err = np.abs(values[:, col[name]] - expected).max(initial=0.0)
            if err > atol:
                raise HandsimError(
                    f"column {name} must follow the coupling (DIP = 2/3 PIP, middle_abd = 0); "
                    f"max deviation {err:.3g} rad"
                )
    return out


def santello(k: int = 15, hand: Hand | None = None) -> SynergyBasis:
    """SynGrasp 2.2's synergy basis ("Santello's synergies") with the first ``k`` columns."""
    hand = hand or load_hand("hand15")
    path = model_dir("hand15") / "santello_synergies_syngrasp.csv"
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        joints = [r["joint"] for r in rows]
        qm = np.array([float(r["qm_rad"]) for r in rows])
        s_all = np.array([[float(r[f"z{i}"]) for i in range(1, 16)] for r in rows])
    except (OSError, KeyError, ValueError) as exc:
        raise AssetError(f"synergy data {path} is malformed: {exc}") from exc
    table = np.vstack([qm, s_all.T])  # row 0 the mean, rows 1.. the synergies
    reduced = reduce_coupled_table(joints, table, hand)
    basis = SynergyBasis(
        mean=reduced[0],
        S=reduced[1:].T,
        joint_names=hand.joint_names,
        lower=hand.lower,
        upper=hand.upper,
        name="santello",
    )
    return basis.truncate(k)


def fit(
    postures,
    k: int | None = None,
    variance: float = 0.95,
    hand: Hand | None = None,
    joint_names: Sequence[str] | None = None,
) -> SynergyBasis:
    """Fit a synergy basis by PCA.

    Parameters
    ----------
    postures : (N, 15) array in the hand's joint order, (N, 20) with ``joint_names``,
        or a path to a CSV posture table (header of joint names).
    k : number of synergies; by default the smallest count whose cumulative explained
        variance reaches ``variance``.
    """
    from sklearn.decomposition import PCA

    hand = hand or load_hand("hand15")
    if isinstance(postures, str | Path):
        header, values = read_posture_table(postures)
        q = reduce_coupled_table(header, values, hand, check=False)
    else:
        values = np.asarray(postures, dtype=float)
        if joint_names is not None:
            q = reduce_coupled_table(list(joint_names), values, hand, check=False)
        else:
            q = hand.check_q(values, "postures")
    if not 0.0 < variance <= 1.0:
        raise HandsimError(f"variance must be in (0, 1], got {variance}")
    n_max = min(q.shape[0] - 1, q.shape[1])
    if n_max < 1:
        raise HandsimError(f"postures must have at least 2 rows, got {q.shape[0]}")
    if not np.all(np.isfinite(q)):
        raise HandsimError("postures must be finite")
    if k is not None and not (isinstance(k, int) and 1 <= k <= n_max):
        raise HandsimError(f"k must be an integer from 1 to {n_max}, got {k!r}")
    pca = PCA(n_components=n_max, svd_solver="full").fit(q)
    ratio = pca.explained_variance_ratio_
    if k is None:
        k = int(np.searchsorted(np.cumsum(ratio), variance - 1e-12) + 1)
        k = min(k, n_max)
    # Unit-norm columns, like SynGrasp's S: z is in radians along each synergy.
    s = pca.components_[:k].T
    return SynergyBasis(pca.mean_, s, hand.joint_names, hand.lower, hand.upper, ratio[:k], "fitted")


def load_basis(name_or_path: str | Path = "santello", k: int | None = None) -> SynergyBasis:
    """A built-in basis by name (``"santello"``) or a saved basis file, first ``k`` columns."""
    if str(name_or_path) == "santello":
        return santello(15 if k is None else k)
    basis = SynergyBasis.load(name_or_path)
    return basis if k is None else basis.truncate(k)
