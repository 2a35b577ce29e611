"""Wrench geometry: unit wrench directions, grasp matrix, hand and synergy Jacobians,
contact-force layouts and the primitive wrenches of the linearised friction cones.

Conventions (SynGrasp's, docs/quality.md): contacts ``c_i`` with inward unit normals
``n_i``, the object reference point ``o``; torques are divided by the characteristic
length ``L`` where a function takes one (all six wrench components in N).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from handsim.config import TOL
from handsim.contacts import (
    MODEL_COMPONENTS,
    SOFT,
    Contacts,
    check_number,
    contact_jacobian,
    friction_edges,
    tangent_frames,
)
from handsim.errors import HandsimError

#: Default number of edges of each linearised friction cone.
N_EDGES = 8


def wrench_directions() -> np.ndarray:
    """The fixed unit wrench directions of :func:`epsilon_soc`, (44, 6).

    The 12 signed axes ``+-e_i`` followed by the 32 vertices ``(+-1, ..., +-1)/sqrt(6)``
    of the 6-cube with an even number of minus signs (a half-cube, symmetric under
    ``w -> -w``), in lexicographic sign order. Together they cover the unit sphere of
    R^6 with no direction more than ~50 degrees from the set. Returns a new array.
    """
    return _wrench_directions().copy()


@functools.cache
def _wrench_directions() -> np.ndarray:
    axes = np.vstack([np.eye(6), -np.eye(6)])
    signs = []
    for k in range(64):
        s = np.array([-1.0 if (k >> b) & 1 else 1.0 for b in range(6)])
        if (s < 0).sum() % 2 == 0:
            signs.append(s / math.sqrt(6.0))
    return np.vstack([axes, np.array(signs)])


# ====================================================================== matrices


def default_characteristic_length(points: np.ndarray, centre: np.ndarray) -> float:
    """Largest distance of the contact points from ``centre`` (m), 1.0 if that is 0.

    Used when no object is given (the object's maximum radius is unknown).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if points.shape[0] == 0:
        return 1.0
    r = float(np.max(np.linalg.norm(points - centre, axis=1)))
    return r if r > 1e-12 else 1.0


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def grasp_matrix_complete(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Complete grasp matrix G~ (6, 6 n): blocks ``[[I, 0], [S(c_i - o), I]]``.

    ``G~ w_c`` sums contact wrenches ``w_c = (f_i, m_i)`` (N, N m) into the object
    wrench about ``o``; ``S(r)`` is the cross-product matrix.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    n = points.shape[0]
    Gt = np.zeros((6, 6 * n))
    for i in range(n):
        Gt[:, 6 * i : 6 * i + 6] = np.eye(6)
        Gt[3:6, 6 * i : 6 * i + 3] = _skew(points[i] - centre)
    return Gt


def grasp_matrix(
    contacts: Contacts, centre: np.ndarray, characteristic_length: float | None = None
) -> np.ndarray:
    """Grasp matrix G = (H G~^T)^T, (6, n_l), optionally with normalised torques.

    Columns of a hard contact: ``[I; S(c_i - o)]``; a soft contact adds ``[0; n_i]``.
    ``G lambda`` is the object wrench (N, N m); with ``characteristic_length=L`` the
    torque rows are divided by ``L`` (all rows in N).
    """
    centre = _vec3("centre", centre)
    n_l = contacts.n_l
    G = np.zeros((6, n_l))
    col = 0
    for i, m in enumerate(contacts.model):
        G[0:3, col : col + 3] = np.eye(3)
        G[3:6, col : col + 3] = _skew(contacts.points[i] - centre)
        col += 3
        if m == SOFT:
            G[3:6, col] = contacts.normals[i]
            col += 1
    if characteristic_length is not None:
        G[3:6] /= check_number("characteristic_length", characteristic_length, positive=True)
    return G


def hand_jacobian(contacts: Contacts, J6: np.ndarray) -> np.ndarray:
    """Hand Jacobian J = H J~, (n_l, n_q), from ``J6`` (n, 6, n_q) of ``Hand.jacobian``."""
    return contact_jacobian(contacts, J6)


def synergy_jacobian(J: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Synergy Jacobian J_S = J S, (n_l, k)."""
    J = np.asarray(J, dtype=float)
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[0] != J.shape[1]:
        raise HandsimError(f"S must be ({J.shape[1]}, k), got shape {S.shape}")
    return J @ S


def _layout(model: Sequence[str]) -> dict[str, np.ndarray]:
    """Row indices of the contact-local force vector (f_n, f_t1, f_t2[, m_n]) per contact."""
    comps = np.array([MODEL_COMPONENTS[m] for m in model], dtype=int)
    off = np.concatenate([[0], np.cumsum(comps)[:-1]]).astype(int) if len(comps) else comps
    soft = np.array([m == SOFT for m in model], dtype=bool)
    return {
        "n": off,
        "t1": off + 1,
        "t2": off + 2,
        "tau": off[soft] + 3,
        "n_soft": off[soft],
    }


def local_rotation(contacts: Contacts, frames: np.ndarray) -> np.ndarray:
    """Block-diagonal R (n_l, n_l): world components = R @ contact-local components.

    Local components of a contact are ``(f_n, f_t1, f_t2[, m_n])`` in the frame
    ``[n, t1, t2]`` of :func:`handsim.contacts.tangent_frames`.
    """
    R = np.zeros((contacts.n_l, contacts.n_l))
    row = 0
    for i, m in enumerate(contacts.model):
        R[row : row + 3, row : row + 3] = frames[i]
        row += 3
        if m == SOFT:
            R[row, row] = 1.0
            row += 1
    return R


def primitive_wrenches(
    contacts: Contacts, centre: np.ndarray, characteristic_length: float, n_edges: int = N_EDGES
) -> np.ndarray:
    """Normalised wrenches of the linearised cones, (m, 6), one row per generator.

    Hard contact i, edge j: ``w_ij = (e_ij, (c_i - o) x e_ij / L)`` with the cone edge
    ``e_ij`` of unit normal component (:func:`handsim.contacts.friction_edges`); a soft
    contact has the two generators ``(e_ij, ((c_i - o) x e_ij +- torsion n_i) / L)``.
    This is the seed-001 construction ``w_ij = (f_ij, (1/r) d_i x f_ij)``; its convex
    hull is the L1 grasp wrench space (sum of normal forces <= 1).
    """
    centre = _vec3("centre", centre)
    L = check_number("characteristic_length", characteristic_length, positive=True)
    if contacts.n == 0:
        return np.zeros((0, 6))
    frames = tangent_frames(contacts.points, contacts.normals, centre)
    edges = friction_edges(frames, contacts.mu, n_edges)  # (n, g, 3)
    r = contacts.points - centre
    torques = np.cross(r[:, None, :], edges)  # (n, g, 3)
    if SOFT not in contacts.model:
        return np.concatenate([edges, torques / L], axis=2).reshape(-1, 6)
    rows = []
    for i, m in enumerate(contacts.model):
        if m == SOFT:
            tn = contacts.torsion * contacts.normals[i]
            for sign in (1.0, -1.0):
                rows.append(np.hstack([edges[i], (torques[i] + sign * tn) / L]))
        else:
            rows.append(np.hstack([edges[i], torques[i] / L]))
    return np.vstack(rows)


# ====================================================================== helpers


def _vec3(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise HandsimError(f"{name} must be a finite (3,) vector, got {np.asarray(value)!r}")
    return arr


def _rank(A: np.ndarray) -> int:
    if A.size == 0:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > TOL.rank_tol * max(1.0, float(s[0]))))
