"""Exact friction cones by cvxpy: the exact-cone epsilon and the minimum grip force,
and the per-process cache of compiled problems (built once per contact layout,
re-solved with new parameter values, DPP) that the synergy metric shares.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsim.config import TOL
from handsim.contacts import MODEL_COMPONENTS, SOFT, Contacts, tangent_frames
from handsim.errors import HandsimError
from handsim.quality.report import GRIP_DIRECTIONS, OK, SOLVER
from handsim.quality.wrench import _layout, grasp_matrix, local_rotation, wrench_directions

log = logging.getLogger(__name__)

#: Used if :data:`SOLVER` fails on a problem.
FALLBACK_SOLVER = "SCS"

_CACHE: dict[Any, Any] = {}
_CACHE_PID = os.getpid()
_CACHE_LOCK = threading.Lock()


def _cached(key: Any, build: Callable[[], Any]) -> Any:
    """Per-process cache of compiled cvxpy problems (rebuilt in a forked child)."""
    global _CACHE_PID, _CACHE_LOCK
    if os.getpid() != _CACHE_PID:
        _CACHE.clear()
        _CACHE_LOCK = threading.Lock()
        _CACHE_PID = os.getpid()
    with _CACHE_LOCK:
        entry = _CACHE.get(key)
        if entry is None:
            entry = build()
            entry["lock"] = threading.Lock()
            _CACHE[key] = entry
    return entry


def clear_compiled_problems() -> None:
    """Drop this process's compiled cvxpy problems (the next solve recompiles them)."""
    _CACHE.clear()


def _solve(problem: Any) -> str:
    import cvxpy as cp

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # inaccuracy shows in the status
            # No warm start: a re-solved cached problem must not depend on what it
            # solved before (same grasp, same numbers, whatever ran earlier).
            problem.solve(solver=SOLVER, warm_start=False)
    except cp.SolverError:
        log.info("%s failed; retrying with %s", SOLVER, FALLBACK_SOLVER)
        problem.solve(solver=FALLBACK_SOLVER, warm_start=False)
    return str(problem.status)


def _cone_constraints(cp: Any, F: Any, lay: Mapping[str, np.ndarray], mu: Any, gamma: Any) -> list:
    """f_n >= 0, ||f_t|| <= mu f_n and |m_n| <= gamma f_n for a (n_l, K) local force matrix."""
    fn = F[lay["n"], :]
    K = F.shape[1]
    size = len(lay["n"]) * K
    t = cp.reshape(fn, (size,), order="F")
    X = cp.vstack(
        [
            cp.reshape(F[lay["t1"], :], (size,), order="F"),
            cp.reshape(F[lay["t2"], :], (size,), order="F"),
        ]
    )
    cons = [fn >= 0, cp.SOC(mu * t, X, axis=0)]
    if len(lay["tau"]):
        tau = F[lay["tau"], :]
        fs = F[lay["n_soft"], :]
        cons += [tau <= gamma * fs, -tau <= gamma * fs]
    return cons


def _flat(cp: Any, X: Any) -> Any:
    """The entries of a (k, K) expression as a (k K,) vector, column by column."""
    return cp.reshape(X, (X.shape[0] * X.shape[1],), order="F")


def _build_epsilon_soc(model: tuple[str, ...], n_dir: int) -> dict[str, Any]:
    """The conic dual of the reach problems of :func:`epsilon_soc`, one block per direction.

    With the contact-local forces scaled to unit cones, ``u_i = (f_n, f_t / mu[, m_n /
    gamma])``, the reach along ``w`` is ``max t`` s.t. ``A u = t w``, ``sum_i u_i,n <= 1``,
    ``||u_i,t|| <= u_i,n`` (and ``|u_i,m| <= u_i,n``) with ``A = G_L R diag(1, mu, mu[,
    gamma])``. Its dual is ``min lam`` s.t. ``y . w = 1``, ``lam >= 0`` and, with
    ``v = A^T y``, ``||v_i,t|| <= lam - v_i,n`` for a hard contact or ``||v_i,t|| +
    |v_i,m| <= lam - v_i,n`` for a soft one (the dual of the intersection of two cones
    is their sum: ``s_i`` splits the bound). ``y`` is a hyperplane normal and ``lam`` the
    largest support of a contact's unit-normal-force cone along it. The dual is strictly
    feasible (any large ``lam``), so its optimum equals the primal reach (no duality
    gap), and it is the smaller problem for the solver: per direction 7 variables
    ``(y, lam)`` and one equality, against ``3 n + 1`` and 6 for n hard contacts
    (about 30 % less solver time with 4-6 contacts).
    """
    import cvxpy as cp

    lay = _layout(model)
    n_l = sum(MODEL_COMPONENTS[m] for m in model)
    soft = np.array([m == SOFT for m in model], dtype=bool)
    At = cp.Parameter((n_l, 6), name="At")
    W = cp.Parameter((6, n_dir), name="W")
    Y = cp.Variable((6, n_dir), name="Y")
    lam = cp.Variable(n_dir, nonneg=True, name="lam")
    V = At @ Y
    # lam - v_n for every contact (rows) and direction (columns)
    room = np.ones((len(model), 1)) @ cp.reshape(lam, (1, n_dir), order="F") - V[lay["n"], :]
    cons = [cp.sum(cp.multiply(W, Y), axis=0) == 1]

    def tangential(rows: np.ndarray) -> Any:
        return cp.vstack([_flat(cp, V[lay["t1"][rows], :]), _flat(cp, V[lay["t2"][rows], :])])

    hard = ~soft
    if hard.any():  # ||v_t|| <= lam - v_n
        cons.append(cp.SOC(_flat(cp, room[hard, :]), tangential(hard), axis=0))
    if soft.any():  # ||v_t|| <= s,  |v_m| <= lam - v_n - s
        S = cp.Variable((int(soft.sum()), n_dir), name="s")
        tau = V[lay["tau"], :]
        cons += [
            cp.SOC(_flat(cp, S), tangential(soft), axis=0),
            tau <= room[soft, :] - S,
            -tau <= room[soft, :] - S,
        ]
    prob = cp.Problem(cp.Minimize(cp.sum(lam)), cons)
    return {"problem": prob, "At": At, "W": W, "lam": lam}


def _build_grip(model: tuple[str, ...], n_dir: int) -> dict[str, Any]:
    import cvxpy as cp

    lay = _layout(model)
    n = len(model)
    n_l = sum(MODEL_COMPONENTS[m] for m in model)
    G = cp.Parameter((6, n_l), name="G")
    Wext = cp.Parameter((6, n_dir), name="Wext")
    mu = cp.Parameter(nonneg=True, name="mu")
    gamma = cp.Parameter(nonneg=True, name="gamma")
    F = cp.Variable((n_l, n_dir), name="F")
    s = cp.Variable(n_dir, name="s")
    cons = [G @ F == Wext, F[lay["n"], :] <= np.ones((n, 1)) @ cp.reshape(s, (1, n_dir), order="F")]
    cons += _cone_constraints(cp, F, lay, mu, gamma)
    prob = cp.Problem(cp.Minimize(cp.sum(s)), cons)
    return {"problem": prob, "G": G, "Wext": Wext, "mu": mu, "gamma": gamma, "s": s, "F": F}


def _local_problem_data(
    contacts: Contacts, centre: np.ndarray, L: float
) -> tuple[np.ndarray, np.ndarray]:
    """(G_L R, R): the normalised grasp matrix acting on contact-local forces."""
    frames = tangent_frames(contacts.points, contacts.normals, centre)
    R = local_rotation(contacts, frames)
    return grasp_matrix(contacts, centre, L) @ R, R


# ====================================================================== 4. epsilon SOC


@dataclass(frozen=True)
class SocEpsilonResult:
    """Exact-cone epsilon (dimensionless) and the reach along each direction."""

    epsilon: float
    reach: np.ndarray  # (D,) largest t along each direction
    directions: np.ndarray  # (D, 6)
    reason: str


def epsilon_soc(
    contacts: Contacts,
    centre: np.ndarray,
    characteristic_length: float,
    directions: np.ndarray | None = None,
) -> SocEpsilonResult:
    """Exact-cone epsilon: ``min_d max { t : G_L f = t w_d, f in FC, sum f_n <= 1 }``.

    ``FC`` are the exact Coulomb cones ``||f_t|| <= mu f_n`` (plus ``|m_n| <= torsion f_n``
    for soft fingers), ``w_d`` the unit directions of :func:`wrench_directions`
    (or ``directions``, (D, 6), normalised). Same normalisation as the L1 epsilon
    (unit total normal force, torques / L), so ``epsilon_soc >= epsilon_l1`` (the
    pyramid is inscribed in the cone and a finite direction set over-estimates the
    inscribed radius). Dimensionless. The reaches are the optima of the conic dual
    (see ``_build_epsilon_soc``: fewer variables, same value), solved with
    :data:`SOLVER`. One cvxpy problem per contact layout holds all directions
    (separable, so minimising ``sum lam_d`` minimises every ``lam_d``); it is compiled
    once and re-solved with parameters ``A^T`` (``G_L``, ``mu`` and ``torsion``) and ``W``.
    """
    D = wrench_directions() if directions is None else np.asarray(directions, dtype=float)
    if D.ndim != 2 or D.shape[1] != 6 or not np.isfinite(D).all():
        raise HandsimError(f"directions must be a finite (D, 6) array, got shape {D.shape}")
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    if contacts.n == 0:
        return SocEpsilonResult(0.0, np.zeros(len(D)), D, "no contacts")
    Gl, _ = _local_problem_data(contacts, centre, characteristic_length)
    lay = _layout(contacts.model)
    scale = np.ones(contacts.n_l)  # local force components -> unit-cone coordinates
    scale[lay["t1"]] = scale[lay["t2"]] = contacts.mu
    # m_n (N m) is bounded by torsion f_n; G_L already divides its column by L
    scale[lay["tau"]] = contacts.torsion
    entry = _cached(
        ("epsilon_soc", contacts.model, len(D)), lambda: _build_epsilon_soc(contacts.model, len(D))
    )
    with entry["lock"]:
        entry["At"].value = (Gl * scale).T
        entry["W"].value = D.T
        status = _solve(entry["problem"])
        lam = entry["lam"].value
        t = None if lam is None else np.array(lam)
    if status not in ("optimal", "optimal_inaccurate") or t is None:
        return SocEpsilonResult(math.nan, np.full(len(D), math.nan), D, f"solver status {status}")
    t = np.maximum(t, 0.0)
    eps = float(t.min())
    if eps <= TOL.rank_tol:
        return SocEpsilonResult(0.0, t, D, "some direction cannot be resisted")
    reason = OK if status == "optimal" else status
    return SocEpsilonResult(eps, t, D, reason)


# ====================================================================== 5. grip force


@dataclass(frozen=True)
class GripResult:
    """Minimum grip force per unit weight along each gravity direction."""

    per_weight: np.ndarray  # (K,) smallest max normal force / (m g); inf if impossible
    directions: np.ndarray  # (K, 3)
    reason: str

    @property
    def worst_per_weight(self) -> float:
        return float(np.max(self.per_weight)) if self.per_weight.size else math.inf


def min_grip_force(
    contacts: Contacts,
    centre: np.ndarray,
    characteristic_length: float,
    gravity_directions: np.ndarray | None = None,
) -> GripResult:
    """Smallest maximum normal force that holds the object against gravity.

    For each unit gravity direction ``d`` (default ``+-x, +-y, +-z``), solve the SOCP
    ``min s  s.t.  G_L lambda = -(d, 0),  f_n,i <= s,  lambda_i in exact cones``,
    i.e. with unit weight acting at the centre of mass ``o``; the problem is
    homogeneous, so the grip force of an object of mass m is ``m g s`` (N).
    Returns ``s`` per direction (dimensionless, N per N of weight; inf when no
    contact forces can hold it). One cvxpy problem holds all directions; if it is
    infeasible (some direction cannot be held) each direction is solved alone.
    """
    Dg = GRIP_DIRECTIONS if gravity_directions is None else np.asarray(gravity_directions, float)
    if Dg.ndim != 2 or Dg.shape[1] != 3 or not np.isfinite(Dg).all():
        raise HandsimError(f"gravity_directions must be a finite (K, 3) array, got {Dg.shape}")
    Dg = Dg / np.linalg.norm(Dg, axis=1, keepdims=True)
    K = len(Dg)
    if contacts.n == 0:
        return GripResult(np.full(K, math.inf), Dg, "no contacts")
    Gl, _ = _local_problem_data(contacts, centre, characteristic_length)
    Wext = np.zeros((6, K))
    Wext[:3] = -Dg.T
    gamma = contacts.torsion  # |m_n| <= torsion f_n; G_L divides the moment by L

    def run(cols: np.ndarray) -> tuple[str, np.ndarray | None]:
        k = len(cols)
        entry = _cached(("grip", contacts.model, k), lambda: _build_grip(contacts.model, k))
        with entry["lock"]:
            entry["G"].value = Gl
            entry["Wext"].value = Wext[:, cols]
            entry["mu"].value = contacts.mu
            entry["gamma"].value = gamma
            status = _solve(entry["problem"])
            s = None if entry["s"].value is None else np.array(entry["s"].value)
        return status, s

    status, s = run(np.arange(K))
    good = ("optimal", "optimal_inaccurate")
    if status in good and s is not None:
        return GripResult(np.maximum(s, 0.0), Dg, OK if status == "optimal" else status)
    out = np.full(K, math.inf)
    for k in range(K):
        st, sk = run(np.array([k]))
        if st in good and sk is not None:
            out[k] = max(float(sk[0]), 0.0)
    return GripResult(out, Dg, "some directions cannot be held")
