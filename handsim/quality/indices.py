"""SynGrasp's kinematic indices of a grasp: sigma_min(G), isotropy, dtsc, mev, uot."""

from __future__ import annotations

import math

import numpy as np

from handsim.config import TOL
from handsim.errors import HandsimError
from handsim.quality.report import OK, KinematicIndices


def kinematic_indices(G: np.ndarray, J: np.ndarray | None = None) -> KinematicIndices:
    """Kinematic indices of the grasp matrix G (6, n_l) and hand Jacobian J (n_l, n_q)."""
    G = np.asarray(G, dtype=float)
    nan = math.nan
    if G.size == 0:
        return KinematicIndices(0.0, 0.0, nan, nan, nan, "no contacts")
    sg = np.linalg.svd(G, compute_uv=False)
    sg = np.concatenate([sg, np.zeros(6 - sg.size)]) if sg.size < 6 else sg
    smin = float(sg[5])
    iso = smin / float(sg[0]) if sg[0] > 0 else 0.0
    if J is None:
        return KinematicIndices(smin, iso, nan, nan, nan, "no hand Jacobian")
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != G.shape[1]:
        raise HandsimError(f"J must be ({G.shape[1]}, n_q), got shape {J.shape}")
    if smin <= TOL.rank_tol * max(1.0, float(sg[0])):
        return KinematicIndices(smin, iso, nan, nan, nan, "rank G < 6")
    HO = np.linalg.solve(G @ G.T, G @ J)
    sh = np.linalg.svd(HO, compute_uv=False)
    if sh.size < 6:
        sh = np.concatenate([sh, np.zeros(6 - sh.size)])
    dtsc = float(sh[5])
    mev = float(np.prod(sh[:6]))
    uot = float(sh[0] / sh[5]) if sh[5] > 0 else math.inf
    return KinematicIndices(smin, iso, dtsc, mev, uot, OK)
