"""The result records of grasp analysis: :class:`QualityReport` and the records of the
synergy and kinematic metrics it holds, and the vocabulary they share (metric names,
status, gravity directions, solver name).

Plain data on numpy only (no solver import), so any layer can read a report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handsim.config import GRAVITY

#: Solver of the cvxpy problems (conic interior point, handles SOCs exactly).
SOLVER = "CLARABEL"
#: Gravity directions of the grip-force test, and their names.
GRIP_DIRECTIONS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)
GRIP_DIRECTION_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")

#: Metric names (keys of ``QualityReport.status`` and ``QualityReport.time_s``).
METRICS = ("force_closure", "hull", "epsilon_soc", "grip_force", "synergy", "kinematic")

OK = "ok"


@dataclass(frozen=True)
class SynergyForces:
    """Synergy-feasible force distribution.

    ``margin`` (N): the largest ``s`` with every contact force satisfying
    ``||f_t|| <= mu (f_n - s)`` (and ``|m_n| <= torsion (f_n - s)``), i.e. how much
    each normal force exceeds what friction needs; ``feasible`` iff margin > 0 and
    the normal-force bounds hold. ``forces`` (n_l,) world components (N[, N m]).
    """

    feasible: bool
    margin: float
    forces: np.ndarray
    n_internal: int
    reason: str


@dataclass(frozen=True)
class KinematicIndices:
    """SynGrasp's kinematic indices (G normalised by L).

    ``sigma_min_g`` (N per N), ``isotropy = sigma_min/sigma_max`` of G (1);
    with ``H_O = (G G^T)^-1 G J`` (joint rates -> object twist ``(v, L omega)``, m/rad):
    ``dtsc = sigma_min(H_O)`` (distance to singular configurations, m/rad),
    ``mev = sqrt(det(H_O H_O^T))`` (manipulability ellipsoid volume, (m/rad)^6),
    ``uot = sigma_max/sigma_min(H_O)`` (uniformity of transformation, 1).
    """

    sigma_min_g: float
    isotropy: float
    dtsc: float
    mev: float
    uot: float
    reason: str


@dataclass(frozen=True)
class QualityReport:
    """Every metric of a grasp, its status (``"ok"`` or a reason) and time (s).

    Units: ``epsilon_*`` dimensionless (N per N of total normal force, torques / L);
    ``gws_volume`` N^6; grip force N (``*_per_weight`` N per N of weight);
    ``synergy_margin_n`` N; kinematic indices see :class:`KinematicIndices`.
    """

    n_contacts: int
    mu: float
    model: tuple[str, ...]
    torsion: float
    characteristic_length: float
    centre: np.ndarray
    n_edges: int
    rank_g: int
    force_closure: bool
    closure_margin: float
    epsilon_l1: float
    gws_volume: float
    epsilon_soc: float
    soc_reach: np.ndarray
    mass: float | None
    grip_directions: np.ndarray
    grip_force_per_weight: np.ndarray
    synergy: SynergyForces | None
    kinematics: KinematicIndices
    status: dict[str, str] = field(default_factory=dict)
    time_s: dict[str, float] = field(default_factory=dict)
    solver: str = SOLVER

    @property
    def grip_force_n(self) -> np.ndarray:
        """(K,) minimum grip force per gravity direction (N); NaN without a mass."""
        if self.mass is None:
            return np.full(len(self.grip_force_per_weight), math.nan)
        return self.mass * GRAVITY * self.grip_force_per_weight

    @property
    def min_grip_force_per_weight(self) -> float:
        g = self.grip_force_per_weight
        return float(np.max(g)) if g.size else math.inf

    @property
    def min_grip_force_n(self) -> float:
        """The worst direction's minimum grip force (N); NaN without a mass."""
        if self.mass is None:
            return math.nan
        return self.mass * GRAVITY * self.min_grip_force_per_weight

    def to_dict(self) -> dict[str, Any]:
        """Flat JSON-safe dict (non-finite numbers become None), trials.csv names."""

        def num(x: Any) -> Any:
            if x is None:
                return None
            x = float(x)
            return x if math.isfinite(x) else None

        model = sorted(set(self.model))
        names = (
            GRIP_DIRECTION_NAMES
            if len(self.grip_directions) == len(GRIP_DIRECTION_NAMES)
            and np.allclose(self.grip_directions, GRIP_DIRECTIONS)
            else tuple(f"d{k}" for k in range(len(self.grip_directions)))
        )
        syn = self.synergy
        kin = self.kinematics
        return {
            "n_contacts": self.n_contacts,
            "mu": self.mu,
            "model": model[0] if len(model) == 1 else ("mixed" if model else None),
            "torsion_m": self.torsion,
            "characteristic_length_m": self.characteristic_length,
            "n_edges": self.n_edges,
            "rank_g": self.rank_g,
            "force_closure": bool(self.force_closure),
            "closure_margin": num(self.closure_margin),
            "epsilon_l1": num(self.epsilon_l1),
            "gws_volume": num(self.gws_volume),
            "epsilon_soc": num(self.epsilon_soc),
            "mass_kg": num(self.mass),
            "min_grip_force_n": num(self.min_grip_force_n),
            "min_grip_force_per_weight": num(self.min_grip_force_per_weight),
            "grip_force_n": {k: num(v) for k, v in zip(names, self.grip_force_n, strict=True)},
            "grip_force_per_weight": {
                k: num(v) for k, v in zip(names, self.grip_force_per_weight, strict=True)
            },
            "synergy_feasible": None if syn is None else bool(syn.feasible),
            "synergy_margin_n": None if syn is None else num(syn.margin),
            "synergy_n_internal": None if syn is None else syn.n_internal,
            "sigma_min_g": num(kin.sigma_min_g),
            "isotropy": num(kin.isotropy),
            "dtsc": num(kin.dtsc),
            "mev": num(kin.mev),
            "uot": num(kin.uot),
            "solver": self.solver,
            "status": dict(self.status),
            "time_ms": {k: 1e3 * v for k, v in self.time_s.items()},
        }
