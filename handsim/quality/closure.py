"""Force closure: the max-min-weight LP on the primitive wrenches (HiGHS)."""

from __future__ import annotations

import functools
import math
import os
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsim.config import TOL
from handsim.contacts import Contacts
from handsim.quality.report import OK
from handsim.quality.wrench import N_EDGES, _rank, primitive_wrenches


@dataclass(frozen=True)
class ClosureResult:
    """Force-closure decision.

    ``margin`` is the LP optimum ``d*`` (dimensionless, at most ``1/m``): the largest
    ``d`` such that ``0 = W^T alpha`` with ``sum(alpha) = 1`` and every ``alpha_j >= d``.
    """

    force_closure: bool
    margin: float
    rank: int
    reason: str


_HIGHS = threading.local()


def _highs() -> Any:
    """This thread's HiGHS instance, or None without highspy (rebuilt after a fork).

    Creating and configuring a ``Highs`` costs about as much as solving the 7-row LP,
    so each thread keeps one. ``passModel`` replaces the model and clears the
    previous solution and basis, so a solve does not depend on what ran before.
    Presolve is off: on a dense 7-row LP it costs more than the simplex itself.
    """
    if getattr(_HIGHS, "pid", None) != os.getpid():
        try:
            from highspy import _core as highs_core
        except ImportError:  # pragma: no cover - highspy ships with cvxpy
            _HIGHS.solver, _HIGHS.core = None, None
        else:
            h = highs_core._Highs()
            h.setOptionValue("output_flag", False)
            h.setOptionValue("presolve", "off")
            h.setOptionValue("primal_feasibility_tolerance", 1e-10)
            h.setOptionValue("dual_feasibility_tolerance", 1e-10)
            _HIGHS.solver, _HIGHS.core = h, highs_core
        _HIGHS.pid = os.getpid()
    return _HIGHS.solver


@functools.cache
def _lp_data(m: int) -> dict[str, np.ndarray]:
    """The parts of the LP of :func:`_lp_max_min_weight` that depend only on ``m``.

    Columns ``(beta_1..beta_m, d)``, rows ``(W^T (beta + d 1) = 0, sum(beta) + m d = 1)``;
    the constraint matrix is stored dense column by column. Read-only arrays.
    """
    n_col = m + 1
    data = {
        "cost": np.r_[np.zeros(m), -1.0],  # minimise -d
        "col_lower": np.r_[np.zeros(m), -1.0],
        "col_upper": np.r_[np.full(m, np.inf), 1.0],
        "rhs": np.r_[np.zeros(6), 1.0],
        "start": np.arange(0, 7 * n_col, 7, dtype=np.int32),
        "index": np.tile(np.arange(7, dtype=np.int32), n_col),
        "integrality": np.zeros(n_col, dtype=np.int32),  # all continuous
    }
    for a in data.values():
        a.flags.writeable = False
    return data


def _lp_max_min_weight(W: np.ndarray) -> tuple[bool, float]:
    """max d s.t. W^T (beta + d 1) = 0, sum(beta) + m d = 1, beta >= 0 (HiGHS)."""
    m = W.shape[0]
    At = np.empty((m + 1, 7))  # the constraint matrix, transposed: one row per column
    At[:m, :6] = W
    At[m, :6] = W.sum(axis=0)
    At[:m, 6] = 1.0
    At[m, 6] = float(m)
    lp = _lp_data(m)
    h = _highs()
    if h is None:  # pragma: no cover
        from scipy.optimize import linprog

        bounds = list(zip(lp["col_lower"], lp["col_upper"], strict=True))
        res = linprog(lp["cost"], A_eq=At.T, b_eq=lp["rhs"], bounds=bounds, method="highs")
        return res.status == 0, (-float(res.fun) if res.status == 0 else math.nan)
    core = _HIGHS.core
    # the array form of passModel: no HighsLp object to fill field by field
    h.passModel(
        m + 1,  # columns
        7,  # rows
        7 * (m + 1),  # non-zeros
        int(core.MatrixFormat.kColwise),
        int(core.ObjSense.kMinimize),
        0.0,  # objective offset
        lp["cost"],
        lp["col_lower"],
        lp["col_upper"],
        lp["rhs"],  # row lower = row upper: equalities
        lp["rhs"],
        lp["start"],
        lp["index"],
        At.ravel(),
        lp["integrality"],
    )
    h.run()
    if h.getModelStatus() != core.HighsModelStatus.kOptimal:
        return False, math.nan
    return True, -float(h.getObjectiveValue())


def force_closure_wrenches(W: np.ndarray) -> ClosureResult:
    """Force closure of the primitive wrenches ``W`` (m, 6).

    The positive span of the rows is R^6 iff ``rank W = 6`` and some strictly positive
    combination is zero (then the origin is strictly inside their convex hull). The
    LP maximises the smallest weight ``d`` of a convex combination equal to zero;
    force closure iff ``rank W = 6`` and ``d* > TOL.rank_tol``.
    """
    W = np.asarray(W, dtype=float).reshape(-1, 6)
    if W.shape[0] == 0:
        return ClosureResult(False, 0.0, 0, "no contacts")
    rank = _rank(W)
    if rank < 6:
        return ClosureResult(False, 0.0, rank, f"wrench set has rank {rank} < 6")
    solved, d = _lp_max_min_weight(W)
    if not solved:
        return ClosureResult(False, 0.0, rank, "origin not in the convex hull (LP infeasible)")
    if d > TOL.rank_tol:
        return ClosureResult(True, d, rank, OK)
    return ClosureResult(False, max(d, 0.0), rank, "origin on or outside the hull boundary")


def force_closure(
    contacts: Contacts,
    centre: np.ndarray,
    characteristic_length: float,
    n_edges: int = N_EDGES,
) -> ClosureResult:
    """Force closure: rank G = 6 and the origin strictly inside the linearised GWS.

    Decided by the LP of :func:`force_closure_wrenches` on the primitive wrenches
    (linearised cones with ``n_edges`` edges); dimensionless result.
    """
    # every primitive wrench is G_L times a force, so rank W = 6 implies rank G = 6
    return force_closure_wrenches(
        primitive_wrenches(contacts, centre, characteristic_length, n_edges)
    )
