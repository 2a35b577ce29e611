"""Contacts between the hand and an object, and the contact models of the grasp analysis.

Conventions (SynGrasp's, see docs/quality.md):

- ``points`` are contact points in the world frame (m); ``normals`` are unit normals
  pointing *into* the object (the direction in which a finger pushes).
- Each contact is a *hard finger* (point contact with friction: three force
  components) or a *soft finger* (adds the torsional moment about the normal).
  Coulomb friction bounds the tangential force, ``|f_t| <= mu * f_n``; a soft finger
  also bounds the torsional moment, ``|m_n| <= torsion * f_n`` (``torsion`` in m).
- The contact force vector of a contact, in world components, is ``(f_x, f_y, f_z)``
  for a hard finger and ``(f_x, f_y, f_z, m_n)`` for a soft finger (N, N, N[, N m]);
  stacked over the contacts it is ``lambda`` of length ``n_l``.

The functions here are small array helpers; :mod:`handsim.quality` builds the grasp
matrix and the metrics on top of them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handsim.config import DEFAULT_MU
from handsim.errors import HandsimError

HARD = "hard"
SOFT = "soft"
MODELS = (HARD, SOFT)

#: Number of force components of each contact model (force + torsional moment).
MODEL_COMPONENTS = {HARD: 3, SOFT: 4}

#: Default torsional friction coefficient of a soft finger (m): the largest torsional
#: moment per newton of normal force. 2 mm corresponds to a uniform-pressure circular
#: patch of radius 5 mm with mu = 0.6 (``(2/3) * mu * a``).
DEFAULT_TORSION: float = 2e-3

_NORMAL_MIN = 1e-12  # a normal shorter than this has no direction


def _as_points(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        arr = arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise HandsimError(f"{name} must be an (n, 3) array, got shape {arr.shape}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise HandsimError(f"{name} must be finite, got {name}[{i}] = {arr[i].tolist()}")
    return arr


def _names(name: str, value: Sequence[str | None] | None, n: int) -> tuple[str | None, ...]:
    if value is None or (isinstance(value, Sequence) and len(value) == 0 and n > 0):
        return (None,) * n
    if isinstance(value, str):
        raise HandsimError(f"{name} must be a sequence of n={n} names, got the string {value!r}")
    out = tuple(None if v is None else str(v) for v in value)
    if len(out) != n:
        raise HandsimError(f"{name} must have one entry per contact (n={n}), got {len(out)}")
    return out


def _models(value: str | Sequence[str], n: int) -> tuple[str, ...]:
    if isinstance(value, str):
        value = (value,) * n
    out = tuple(str(v).lower() for v in value)
    if len(out) != n:
        raise HandsimError(f"model must be one name or one per contact (n={n}), got {len(out)}")
    for i, m in enumerate(out):
        if m not in MODELS:
            raise HandsimError(f"model[{i}] must be one of {MODELS}, got {m!r}")
    return out


def check_number(name: str, value: Any, positive: bool = False) -> float:
    """``value`` as a finite float that is >= 0 (or > 0 with ``positive``)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise HandsimError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        rule = "> 0" if positive else ">= 0"
        raise HandsimError(f"{name} must be finite and {rule}, got {value!r}")
    return x


@dataclass(frozen=True, eq=False)
class Contacts:
    """Contacts of a grasp (world frame, SI units).

    Parameters
    ----------
    points : (n, 3) float
        Contact points (m).
    normals : (n, 3) float
        Inward normals (pointing into the object); normalised on construction.
        Zero, NaN or infinite normals are rejected.
    links, keypoints : tuple of (str or None), length n
        The hand link and the keypoint that make each contact (None if unknown or
        not a hand contact); ``links`` is what :meth:`handsim.Hand.jacobian` needs.
    mu : float
        Coulomb friction coefficient (>= 0), default :data:`handsim.config.DEFAULT_MU`.
    model : str or tuple of str
        ``"hard"`` or ``"soft"``, one for all contacts or one per contact.
    torsion : float
        Torsional friction coefficient of soft fingers (m): ``|m_n| <= torsion * f_n``.

    Zero or one contact is valid input (such a grasp is simply not force closure).
    """

    points: np.ndarray
    normals: np.ndarray
    links: tuple[str | None, ...] = ()
    keypoints: tuple[str | None, ...] = ()
    mu: float = DEFAULT_MU
    model: tuple[str, ...] = field(default=HARD)  # type: ignore[assignment]
    torsion: float = DEFAULT_TORSION

    def __post_init__(self) -> None:
        points = _as_points("points", self.points)
        normals = _as_points("normals", self.normals)
        if normals.shape != points.shape:
            raise HandsimError(
                f"normals must have the shape of points {points.shape}, got {normals.shape}"
            )
        n = points.shape[0]
        norms = np.linalg.norm(normals, axis=1)
        short = norms < _NORMAL_MIN
        if short.any():
            i = int(np.flatnonzero(short)[0])
            raise HandsimError(
                f"normals must be non-zero, got normals[{i}] = {normals[i].tolist()}"
            )
        normals = normals / norms[:, None]
        points = points.copy()
        points.setflags(write=False)
        normals.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "points", points)
        set_(self, "normals", normals)
        set_(self, "links", _names("links", self.links, n))
        set_(self, "keypoints", _names("keypoints", self.keypoints, n))
        set_(self, "mu", check_number("mu", self.mu))
        set_(self, "model", _models(self.model, n))
        set_(self, "torsion", check_number("torsion", self.torsion))

    # ------------------------------------------------------------------ properties
    @property
    def n(self) -> int:
        """Number of contacts."""
        return int(self.points.shape[0])

    @property
    def components(self) -> np.ndarray:
        """(n,) int: force components of each contact (3 hard, 4 soft)."""
        return np.array([MODEL_COMPONENTS[m] for m in self.model], dtype=int)

    @property
    def n_l(self) -> int:
        """Length of the stacked contact-force vector (3 per hard, 4 per soft contact)."""
        return int(self.components.sum())

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        return f"Contacts(n={self.n}, mu={self.mu}, model={self.model}, torsion={self.torsion})"

    # ------------------------------------------------------------------ edits
    def replace(self, **changes: Any) -> Contacts:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def transformed(self, a_from_b: np.ndarray) -> Contacts:
        """The contacts moved by the rigid transform ``a_from_b`` (4, 4)."""
        T = np.asarray(a_from_b, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise HandsimError(f"a_from_b must be a finite (4, 4) transform, got {T.shape}")
        R, t = T[:3, :3], T[:3, 3]
        return self.replace(points=self.points @ R.T + t, normals=self.normals @ R.T)

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the input format of ``handsim quality``)."""
        return {
            "points": self.points.tolist(),
            "normals": self.normals.tolist(),
            "links": list(self.links),
            "keypoints": list(self.keypoints),
            "mu": self.mu,
            "model": list(self.model),
            "torsion": self.torsion,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Contacts:
        """Contacts from a dict with ``points``, ``normals`` and optional fields."""
        if not isinstance(data, Mapping):
            raise HandsimError(f"contacts must be a JSON object, got {type(data).__name__}")
        for key in ("points", "normals"):
            if key not in data:
                raise HandsimError(f"contacts: missing required key {key!r}")
        kwargs: dict[str, Any] = {"points": data["points"], "normals": data["normals"]}
        for key in ("links", "keypoints", "mu", "model", "torsion"):
            if data.get(key) is not None:
                kwargs[key] = data[key]
        return cls(**kwargs)


# ---------------------------------------------------------------------- helpers


def selection_matrix(model: Sequence[str], normals: np.ndarray) -> np.ndarray:
    """SynGrasp's selection matrix H (n_l, 6 n), world components.

    It keeps, from each contact's block of the complete twist/wrench ``(v, omega)``,

    the rows ``[I_3 0]`` (hard finger) and, for a soft finger, also ``[0 n_i^T]`` (the
    rotation about the normal).
    """
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    n = normals.shape[0]
    model = _models(model, n)
    n_l = sum(MODEL_COMPONENTS[m] for m in model)
    H = np.zeros((n_l, 6 * n))
    row = 0
    for i, m in enumerate(model):
        H[row : row + 3, 6 * i : 6 * i + 3] = np.eye(3)
        row += 3
        if m == SOFT:
            H[row, 6 * i + 3 : 6 * i + 6] = normals[i]
            row += 1
    return H


def contact_jacobian(contacts: Contacts, J6: np.ndarray) -> np.ndarray:
    """Hand Jacobian J = H J~ (n_l, n_q) from the per-contact twist Jacobians.

    ``J6`` is (n, 6, n_q): rows 0:3 the linear velocity of the hand point at each
    contact, rows 3:6 the angular velocity of its link (world frame), as returned by
    :meth:`handsim.Hand.jacobian`.
    """
    J6 = np.asarray(J6, dtype=float)
    if J6.ndim != 3 or J6.shape[:2] != (contacts.n, 6):
        raise HandsimError(f"J6 must be ({contacts.n}, 6, n_q), got shape {J6.shape}")
    if not np.isfinite(J6).all():
        raise HandsimError("J6 must be finite, got NaN or infinite entries")
    rows = []
    for i, m in enumerate(contacts.model):
        rows.append(J6[i, 0:3])
        if m == SOFT:
            rows.append(contacts.normals[i] @ J6[i, 3:6])
    if not rows:
        return np.zeros((0, J6.shape[2]))
    return np.vstack([np.atleast_2d(r) for r in rows])


def tangent_frames(
    points: np.ndarray, normals: np.ndarray, centre: np.ndarray | None = None
) -> np.ndarray:
    """Contact frames (n, 3, 3) with columns ``[n, t1, t2]`` (right-handed).

    The first tangent is chosen from the geometry so that frames move with the grasp
    (a rigid motion of contacts and centre rotates the frames with it, which keeps the
    linearised cones, hence epsilon and the GWS volume, invariant): the tangential
    part of the first usable vector among ``c_i - centre``, ``c_i - mean(c)``,
    ``c_j - c_i`` and ``n_j`` (j = i+1, i+2, ... cyclically); only when all of them
    are parallel to ``n_i`` (e.g. a single contact on its own normal line) does it fall
    back to the world axis least aligned with ``n_i``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    n = points.shape[0]
    centre = points.mean(axis=0) if centre is None or n == 0 else np.asarray(centre, float)
    mean = points.mean(axis=0) if n else np.zeros(3)
    frames = np.empty((n, 3, 3))
    # fast path (vectorised): the first candidate, c_i - centre, where it is usable
    u = points - centre
    p = u - np.einsum("ij,ij->i", u, normals)[:, None] * normals
    size = np.linalg.norm(u, axis=1)
    pn = np.linalg.norm(p, axis=1)
    ok = (size >= 1e-12) & (pn > 1e-6 * size)
    t1_all = np.zeros((n, 3))
    t1_all[ok] = p[ok] / pn[ok, None]
    frames[:, :, 0] = normals
    frames[:, :, 1] = t1_all
    frames[:, :, 2] = np.cross(normals, t1_all)
    for i in np.flatnonzero(~ok):
        nv = normals[i]
        candidates = [points[i] - centre, points[i] - mean]
        for k in range(1, n):
            j = (i + k) % n
            candidates.append(points[j] - points[i])
            candidates.append(normals[j])
        t1 = None
        for u in candidates:
            size = np.linalg.norm(u)
            if size < 1e-12:
                continue
            p = u - (u @ nv) * nv
            if np.linalg.norm(p) > 1e-6 * size:
                t1 = p / np.linalg.norm(p)
                break
        if t1 is None:
            axis = np.eye(3)[int(np.argmin(np.abs(nv)))]
            p = axis - (axis @ nv) * nv
            t1 = p / np.linalg.norm(p)
        frames[i, :, 0] = nv
        frames[i, :, 1] = t1
        frames[i, :, 2] = np.cross(nv, t1)
    return frames


def friction_edges(frames: np.ndarray, mu: float, n_edges: int = 8) -> np.ndarray:
    """Edges of the linearised friction cones, (n, n_edges, 3), unit normal component.

    ``e_ij = n_i + mu (cos th_j t1_i + sin th_j t2_i)``, ``th_j = 2 pi j / n_edges``: the
    pyramid is inscribed in the Coulomb cone (its edges lie on the cone surface).
    """
    if int(n_edges) != n_edges or n_edges < 3:
        raise HandsimError(f"n_edges must be an integer >= 3, got {n_edges!r}")
    mu = check_number("mu", mu)
    th = 2.0 * np.pi * np.arange(int(n_edges)) / int(n_edges)
    nv = frames[:, None, :, 0]
    t1 = frames[:, None, :, 1]
    t2 = frames[:, None, :, 2]
    c = np.cos(th)[None, :, None]
    s = np.sin(th)[None, :, None]
    return nv + mu * (c * t1 + s * t2)
