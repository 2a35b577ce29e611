"""The synergy-feasible force distribution: SynGrasp's quasi-static maps and the best
friction margin of the internal forces the synergies control (cvxpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsim.config import TOL
from handsim.contacts import MODEL_COMPONENTS, SOFT, Contacts, check_number, tangent_frames
from handsim.errors import HandsimError
from handsim.quality.conic import _cached, _solve
from handsim.quality.report import OK, SynergyForces
from handsim.quality.wrench import _layout, _rank, grasp_matrix, local_rotation

#: Default stiffnesses of the quasi-static model (SynGrasp's K_c, K_q, K_z).
CONTACT_STIFFNESS = 1.0e3  #: N/m per force component (a soft fingertip pad)
JOINT_STIFFNESS = 1.0  #: N m / rad per joint
SYNERGY_STIFFNESS = 1.0  #: N m / rad per synergy coordinate
#: Default normal-force bounds of the synergy force distribution (N), SynGrasp's example.
F_MIN = 1.0
F_MAX = 30.0


@dataclass(frozen=True)
class QuasistaticMaps:
    """SynGrasp's quasi-static maps (SGquasistaticMaps, no geometric stiffness terms).

    ``P`` (n_l, k): synergy reference -> contact force; ``E`` an orthonormal basis of
    its image (the internal forces controllable through the synergies); ``V`` (6, k):
    synergy reference -> object motion; ``Q`` (n_q, k): -> joint displacement.
    """

    P: np.ndarray
    E: np.ndarray
    V: np.ndarray
    Q: np.ndarray


def quasistatic_maps(
    G: np.ndarray, J: np.ndarray, S: np.ndarray, Kc: np.ndarray, Kq: np.ndarray, Kz: np.ndarray
) -> QuasistaticMaps:
    """SynGrasp's quasi-static solution for a synergy reference change ``dz_r``.

    With contact stiffness ``Kc`` (n_l, n_l), joint stiffness ``Kq`` (n_q, n_q),
    synergy stiffness ``Kz`` (k, k), G (6, n_l) of rank 6 and J (n_l, n_q)::

        G_K^+ = Kc G^T (G Kc G^T)^-1
        P_q = (I - G_K^+ G) Kc J          V_q = (G Kc G^T)^-1 G Kc J
        U_q = J^T P_q                     X = (U_q + Kq)^-1 Kq
        Y = (S^T U_q X S + Kz)^-1 Kz
        P = P_q X S Y,  V = V_q X S Y,  Q = X S Y

    ``G P = 0``: the columns of P are internal forces. ``E = im(P)``. The maps do not
    depend on the torque normalisation of G.
    """
    GK = G @ Kc @ G.T
    GKinv = np.linalg.inv(GK)
    pinvGk = Kc @ G.T @ GKinv
    n_l = G.shape[1]
    Pq = (np.eye(n_l) - pinvGk @ G) @ Kc @ J
    Vq = GKinv @ G @ Kc @ J
    Uq = J.T @ Pq
    X = np.linalg.solve(Uq + Kq, Kq)
    Z = S.T @ Uq @ X @ S
    Y = np.linalg.solve(Z + Kz, Kz)
    P = Pq @ X @ S @ Y
    E = _image(P)
    return QuasistaticMaps(P=P, E=E, V=Vq @ X @ S @ Y, Q=X @ S @ Y)


def _image(A: np.ndarray) -> np.ndarray:
    if A.size == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    if s.size == 0 or s[0] <= 0:
        return np.zeros((A.shape[0], 0))
    keep = s > 1e-9 * s[0]
    return U[:, keep]


def _build_synergy(model: tuple[str, ...], e: int) -> dict[str, Any]:
    import cvxpy as cp

    lay = _layout(model)
    n = len(model)
    n_l = sum(MODEL_COMPONENTS[m] for m in model)
    ns = len(lay["tau"])
    p = {
        "lp": cp.Parameter(n_l, name="lp"),
        "E": cp.Parameter((n_l, e), name="E"),
        "lp_mu": cp.Parameter(n, name="lp_mu"),
        "E_mu": cp.Parameter((n, e), name="E_mu"),
        "mu": cp.Parameter(nonneg=True, name="mu"),
        "fmin": cp.Parameter(name="fmin"),
        "fmax": cp.Parameter(name="fmax"),
    }
    y = cp.Variable(e, name="y")
    s = cp.Variable(name="s")
    lam = p["lp"] + p["E"] @ y
    fn = lam[lay["n"]]
    cons = [
        fn >= p["fmin"],
        fn <= p["fmax"],
        cp.SOC(
            p["lp_mu"] + p["E_mu"] @ y - p["mu"] * s,
            cp.vstack([lam[lay["t1"]], lam[lay["t2"]]]),
            axis=0,
        ),
    ]
    if ns:
        p["lp_g"] = cp.Parameter(ns, name="lp_g")
        p["E_g"] = cp.Parameter((ns, e), name="E_g")
        p["gamma"] = cp.Parameter(nonneg=True, name="gamma")
        tau = lam[lay["tau"]]
        bound = p["lp_g"] + p["E_g"] @ y - p["gamma"] * s
        cons += [tau <= bound, -tau <= bound]
    prob = cp.Problem(cp.Maximize(s), cons)
    return {"problem": prob, "params": p, "y": y, "s": s}


def synergy_force_distribution(
    contacts: Contacts,
    centre: np.ndarray,
    characteristic_length: float,
    J: np.ndarray,
    S: np.ndarray | None = None,
    w_ext: np.ndarray | None = None,
    contact_stiffness: float = CONTACT_STIFFNESS,
    joint_stiffness: float = JOINT_STIFFNESS,
    synergy_stiffness: float = SYNERGY_STIFFNESS,
    f_min: float = F_MIN,
    f_max: float = F_MAX,
) -> SynergyForces:
    """Best friction margin of the forces reachable through the synergies.

    Contact forces ``lambda = lambda_p(w_ext) + E y`` with the particular solution
    ``lambda_p = -G_K^+ w_ext`` (balances the external wrench ``w_ext`` = (N, N m) on
    the object at its centre) and ``E`` the controllable internal forces of
    :func:`quasistatic_maps` (``S = None``: fully actuated, ``S = I``). The SOCP
    ``max s  s.t.  ||f_t,i|| <= mu (f_n,i - s), |m_n,i| <= torsion (f_n,i - s),
    f_min <= f_n,i <= f_max`` gives the margin ``s`` (N).
    Stiffness defaults: ``Kc = k_c I`` (N/m; torsional rows ``k_c L^2``, N m/rad),
    ``Kq = k_q I`` (N m/rad), ``Kz = k_z I``.
    """
    import cvxpy as cp  # noqa: F401  (fail here if cvxpy is missing)

    L = check_number("characteristic_length", characteristic_length, positive=True)
    J, S, w = _check_synergy_inputs(contacts, J, S, w_ext, f_min, f_max)
    n_l = contacts.n_l
    empty = np.zeros(n_l)
    if contacts.n == 0:
        return SynergyForces(False, -math.inf, empty, 0, "no contacts")
    G = grasp_matrix(contacts, centre, L)
    if _rank(G) < 6:
        return SynergyForces(False, -math.inf, empty, 0, "rank G < 6")
    stiffness = (contact_stiffness, joint_stiffness, synergy_stiffness)
    lam_p, E = _particular_and_internal(contacts, G, J, S, w, L, stiffness)
    e = E.shape[1]
    Epad = E if e else np.zeros((n_l, 1))
    status, s, y = _solve_margin(contacts, centre, lam_p, Epad, f_min, f_max)
    if status in ("infeasible", "infeasible_inaccurate"):
        return SynergyForces(False, -math.inf, empty, e, "normal-force bounds cannot be met")
    if status not in ("optimal", "optimal_inaccurate") or s is None or y is None:
        return SynergyForces(False, math.nan, empty, e, f"solver status {status}")
    forces = lam_p + Epad @ y
    margin = float(s)
    feasible = margin > TOL.rank_tol
    reason = OK if feasible else "no synergy-reachable force inside the friction cones"
    return SynergyForces(feasible, margin, forces, e, reason)


def _check_synergy_inputs(
    contacts: Contacts,
    J: np.ndarray,
    S: np.ndarray | None,
    w_ext: np.ndarray | None,
    f_min: float,
    f_max: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J (n_l, n_q), S (n_q, k; identity when None) and the wrench (6,) checked."""
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != contacts.n_l or not np.isfinite(J).all():
        raise HandsimError(f"J must be a finite ({contacts.n_l}, n_q) array, got {J.shape}")
    n_q = J.shape[1]
    S = np.eye(n_q) if S is None else np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[0] != n_q or not np.isfinite(S).all():
        raise HandsimError(f"S must be a finite ({n_q}, k) array, got shape {S.shape}")
    w = np.zeros(6) if w_ext is None else np.asarray(w_ext, dtype=float)
    if w.shape != (6,) or not np.isfinite(w).all():
        raise HandsimError(f"w_ext must be a finite (6,) wrench, got {w_ext!r}")
    if f_min > f_max:
        raise HandsimError(f"f_min must be <= f_max, got f_min={f_min}, f_max={f_max}")
    return J, S, w


def _particular_and_internal(
    contacts: Contacts,
    G: np.ndarray,
    J: np.ndarray,
    S: np.ndarray,
    w: np.ndarray,
    L: float,
    stiffness: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """(lambda_p (n_l,), E (n_l, e)): the contact forces balancing ``w`` (N, N m) and
    the internal forces the synergies control, for G (6, n_l) normalised by L."""
    contact_stiffness, joint_stiffness, synergy_stiffness = stiffness
    n_q = J.shape[1]
    kc = np.array(
        [
            v
            for m in contacts.model
            for v in ([contact_stiffness] * 3 + ([contact_stiffness * L**2] if m == SOFT else []))
        ]
    )
    maps = quasistatic_maps(
        G,
        J,
        S,
        np.diag(kc),
        joint_stiffness * np.eye(n_q),
        synergy_stiffness * np.eye(S.shape[1]),
    )
    wL = w.copy()
    wL[3:] /= L
    Kc = np.diag(kc)
    lam_p = -Kc @ G.T @ np.linalg.solve(G @ Kc @ G.T, wL)
    return lam_p, maps.E


def _solve_margin(
    contacts: Contacts,
    centre: np.ndarray,
    lam_p: np.ndarray,
    Epad: np.ndarray,
    f_min: float,
    f_max: float,
) -> tuple[str, Any, np.ndarray | None]:
    """Solver status, the margin s and the internal-force coordinates y of the SOCP of
    :func:`synergy_force_distribution`, in contact-local components (cached problem)."""
    frames = tangent_frames(contacts.points, contacts.normals, centre)
    R = local_rotation(contacts, frames)
    lp_loc = R.T @ lam_p
    E_loc = R.T @ Epad
    lay = _layout(contacts.model)
    mu = contacts.mu
    gamma = contacts.torsion
    entry = _cached(
        ("synergy", contacts.model, Epad.shape[1]),
        lambda: _build_synergy(contacts.model, Epad.shape[1]),
    )
    with entry["lock"]:
        p = entry["params"]
        p["lp"].value = lp_loc
        p["E"].value = E_loc
        p["lp_mu"].value = mu * lp_loc[lay["n"]]
        p["E_mu"].value = mu * E_loc[lay["n"]]
        p["mu"].value = mu
        p["fmin"].value = float(f_min)
        p["fmax"].value = float(f_max)
        if len(lay["tau"]):
            p["lp_g"].value = gamma * lp_loc[lay["n_soft"]]
            p["E_g"].value = gamma * E_loc[lay["n_soft"]]
            p["gamma"].value = gamma
        status = _solve(entry["problem"])
        s = entry["s"].value
        y = None if entry["y"].value is None else np.array(entry["y"].value)
    return status, s, y
