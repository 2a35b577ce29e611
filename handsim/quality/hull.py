"""The L1 grasp wrench space by qhull: Ferrari-Canny epsilon and GWS volume."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from handsim.config import TOL
from handsim.quality.report import OK
from handsim.quality.wrench import _rank

#: How many of the facets nearest the origin a HullResult keeps the normals of.
NEAREST_FACETS = 32


@dataclass(frozen=True)
class HullResult:
    """Ferrari-Canny epsilon (N per N of total normal force) and GWS volume (N^6);
    ``nearest``: the unit outward normals (k, 6) of the :data:`NEAREST_FACETS` facets
    nearest the origin, nearest first (None without a hull about the origin)."""

    epsilon: float
    volume: float
    reason: str
    nearest: np.ndarray | None = field(default=None, compare=False, repr=False)


def hull_metrics(W: np.ndarray, qhull_options: str = "Q0") -> HullResult:
    """Epsilon and volume of the L1 grasp wrench space ``conv(W)``, W (m, 6).

    ``epsilon = min_k (-b_k)`` over the hull facets ``a_k . w + b_k <= 0`` (``|a_k| = 1``):
    the radius of the largest ball about the origin inside the hull (0 when the origin
    is outside or on the boundary). With normalised wrenches and unit normal force per
    cone edge, epsilon is dimensionless (N of wrench per N of summed normal force) and
    invariant under a uniform scaling of the grasp together with ``L``.
    ``volume`` is the hull's 6-volume (Q2 of seed 001), in N^6 for normalised
    wrenches; with the geometry fixed it scales as ``L^-3``.

    A wrench set of rank < 6 (flat, e.g. mu = 0 or too few contacts) gives 0 and 0
    with a reason, never an exception. qhull runs with ``Q0`` (no pre-merging: the
    fastest option in 6-D, about 25 % faster than joggling with ``QJ`` and 2-3 times
    faster than merging with ``Qt``, and it agrees with ``Qt`` to ~1e-14 on grasp
    wrenches). Without merging, qhull raises on the precision problems it detects
    (nearly coplanar facets); then the joggled (``QJ``, perturbation ~1e-11) and the
    merged (``Qt``) hulls are tried in turn.
    """
    W = np.asarray(W, dtype=float).reshape(-1, 6)
    if W.shape[0] < 7:
        return HullResult(0.0, 0.0, f"{W.shape[0]} wrenches cannot span a 6-D hull")
    rank = _rank(W - W.mean(axis=0))
    if rank < 6:
        return HullResult(0.0, 0.0, f"flat wrench set (affine rank {rank} < 6)")
    hull = None
    reason = OK
    for opts in dict.fromkeys((qhull_options, "QJ", "Qt")):
        try:
            hull = ConvexHull(np.array(W, copy=True), qhull_options=opts)
            break
        except (QhullError, ValueError) as exc:
            reason = f"qhull failed: {str(exc).splitlines()[0] if str(exc) else exc}"
    if hull is None:
        return HullResult(0.0, 0.0, reason)
    offsets = -hull.equations[:, -1]
    eps = float(np.min(offsets))
    volume = float(hull.volume)
    if eps <= TOL.rank_tol:
        return HullResult(0.0, volume, "origin outside or on the hull boundary")
    nearest = np.argsort(offsets, kind="stable")[:NEAREST_FACETS]
    return HullResult(eps, volume, OK, hull.equations[nearest, :6])
