"""The palm placement search: a target posture executed at a grid of palm placements,
the best force-closure grasp kept (no simulation).

At each placement of :data:`SEARCH_GRID` the palm faces the object along its shortest
or its middle principal axis, turned about the palm normal, the object's centre
shifted across and along the palm, its surface ``gap`` from the palm face. Every
finger and then the thumb close from the pre-shape toward the target posture and on
along the same direction, up to ``reach`` times the way, by SynGrasp's SGcloseHand
rule (:func:`handsim.sim.wrap.close_chain`: a link that touches stops the joints that
move it, the distal ones go on); the links within ``tol`` of the object are the
grasp's contacts. The placement whose grasp is force closure with the largest L1 ε
(:mod:`handsim.quality`) and penetrates the object by at most ``tol`` in exact
geometry (:mod:`handsim.penetration`) wins.

Used by the grasp-type control (:mod:`handsim.graspclass.control`, the type's synergy
posture) and the ``primitives`` planner (``placement="search"``, the predicted final
posture).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import time
from collections.abc import Iterator

import numpy as np

from handsim.contacts import Contacts
from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.hand import Hand
from handsim.penetration import penetration
from handsim.quality import QualityReport, evaluate, evaluate_contacts
from handsim.quality.hull import hull_metrics
from handsim.quality.wrench import primitive_wrenches
from handsim.sim.heuristic import PALM_FACE_Z
from handsim.sim.wrap import SphereCover, close_chain


def object_from_palm(obj, r: np.ndarray, x: float, y: float, gap: float) -> np.ndarray:
    """(4, 4) object_from_palm with the palm axes ``r`` (columns, object frame), the
    object's centre at (x, y) in the palm plane and its surface ``gap`` below the palm
    face along the palm normal."""
    verts = np.asarray(obj.mesh.vertices) - np.asarray(obj.center_mass)
    half = float(np.abs(verts @ r[:, 2]).max())  # extent along the palm normal
    centre_in_palm = np.array([x, y, PALM_FACE_Z - gap - half])
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = np.asarray(obj.center_mass) - r @ centre_in_palm
    return t


def palm_axes(obj, normal_axis: int) -> np.ndarray:
    """Palm axes (columns): across the palm the longest of the two other principal
    axes, along the palm normal the principal axis ``normal_axis`` (0 longest)."""
    axes = np.asarray(obj.principal_axes, dtype=float)  # rows, longest extent first
    across, along = (k for k in range(3) if k != normal_axis)
    r = np.column_stack([axes[across], axes[along], axes[normal_axis]])
    if np.linalg.det(r) < 0:
        r[:, 2] *= -1
    return r


#: The placement search: the principal axis along the palm normal (2 shortest,
#: 1 middle), the turn about the palm normal (deg), the object's centre across (x) and
#: along (y) the palm (m; the knuckles are at 82 mm): 2 x 6 x 5 x 5 = 300 placements.
SEARCH_GRID = {
    "normal_axis": (2, 1),
    "turn_deg": (0.0, 30.0, 60.0, 90.0, 120.0, 150.0),
    "palm_x": (-0.02, -0.01, 0.0, 0.01, 0.02),
    "palm_y": (0.05, 0.06, 0.07, 0.08, 0.09),
}
#: A link this close (m) to the object touches it; the deepest exact penetration a
#: searched grasp may have.
SEARCH_TOL = 0.001
#: The object's surface this far (m) from the palm face at every placement, by default.
SEARCH_GAP = 0.002
#: Fewer contacts than this cannot be force closure with hard fingers here; skipped.
MIN_CONTACTS = 3


def search_placements(
    obj, gap: float = SEARCH_GAP, grid: dict | None = None
) -> list[tuple[np.ndarray, dict]]:
    """(object_from_palm, its grid values) of every placement of ``grid`` (the keys of
    :data:`SEARCH_GRID`; None: that grid)."""
    out = []
    grid = SEARCH_GRID if grid is None else grid
    for axis, turn, x, y in itertools.product(
        grid["normal_axis"], grid["turn_deg"], grid["palm_x"], grid["palm_y"]
    ):
        c, s = np.cos(np.radians(turn)), np.sin(np.radians(turn))
        r = palm_axes(obj, axis) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        values = {"normal_axis": axis, "turn_deg": turn, "palm_x": x, "palm_y": y, "gap": gap}
        out.append((object_from_palm(obj, r, x, y, gap), values))
    return out


def close_chains(
    hand: Hand, obj, object_from_palm: np.ndarray, q_from: np.ndarray, q_to: np.ndarray,
    tol: float = SEARCH_TOL,
) -> np.ndarray:  # fmt: skip
    """Each finger, then the thumb, closed from ``q_from`` toward ``q_to`` by the
    SGcloseHand rule (:func:`handsim.sim.wrap.close_chain`; sphere cover against the
    object's signed distance). One palm pose (4, 4) gives the closed posture (15,);
    a batch (M, 4, 4) closes at every pose at once and gives (M, 15)."""
    t = np.asarray(object_from_palm, dtype=float)
    m = 1 if t.ndim == 2 else len(t)
    q = np.array(np.broadcast_to(np.asarray(q_from, dtype=float), (m, hand.n_dof)))
    q_to = np.broadcast_to(np.asarray(q_to, dtype=float), q.shape)
    names = hand.joint_names
    for chain in ("index", "middle", "ring", "little", "thumb"):
        cols = [i for i, n in enumerate(names) if n.startswith(chain + "_")]
        target = q.copy()
        target[:, cols] = q_to[:, cols]
        cover = SphereCover(hand, obj, t, chain + "_")
        q = close_chain(cover, hand, q, target, tol)
    return q[0] if t.ndim == 2 else q


def cover_contacts(
    hand: Hand, obj, object_from_palm: np.ndarray, q: np.ndarray, tol: float = SEARCH_TOL
) -> Contacts | None:
    """One contact per link within ``tol`` of the object (the object point nearest its
    nearest cover sphere, the inward normal there); None when a sphere penetrates
    deeper than ``tol``. A batch of palm poses (M, 4, 4) and postures (M, 15) gives a
    list of M."""
    t = np.asarray(object_from_palm, dtype=float)
    qs = np.atleast_2d(np.asarray(q, dtype=float))
    cover = SphereCover(hand, obj, t, "")
    gaps, centres = cover.gaps(qs)
    out: list[Contacts | None] = []
    for gap, c in zip(gaps, centres, strict=True):
        if gap.min() < -tol:
            out.append(None)
            continue
        links, nearest = cover.touching_spheres(gap, c, tol)
        if not links:
            out.append(Contacts(np.zeros((0, 3)), np.zeros((0, 3))))
            continue
        points, _, normals = obj.closest(nearest)
        names = tuple(hand.link_names[li] for li in links)
        out.append(Contacts(points, -normals, links=names, keypoints=(None,) * len(names)))
    return out[0] if t.ndim == 2 else out


def ranked_placements(
    hand: Hand, obj, q_target: np.ndarray, reach: float = 1.5, gap: float = SEARCH_GAP,
    tol: float = SEARCH_TOL, q_from: np.ndarray | None = None, grid: dict | None = None,
    planner: str = "placement-search", fields: dict | None = None,
) -> Iterator[Grasp]:  # fmt: skip
    """Every placement of ``grid`` with at least :data:`MIN_CONTACTS` contacts, executed
    (module docstring; all placements closed as one batch) and yielded best first by
    force closure, then L1 ε, then grid order: the fingers close from ``q_from`` (None:
    the ``open`` pose) toward ``q_target`` and on along the same direction up to
    ``reach`` times the way. ``fields``: further :class:`~handsim.grasp.Grasp` fields
    (μ, contact model, basis). Each grasp carries its ranking metrics (force closure; ε
    and volume where it is force closure, :func:`search_grasps` adds them to the others
    it returns); not yet certified: :func:`search_grasps` does that.

    Lazy: a force-closure grasp's hull is built only when its ε could still come
    next (:func:`_by_epsilon`), so taking the first few costs a few hulls."""
    fields = fields or {}
    q_open = hand.pose("open") if q_from is None else np.asarray(q_from, dtype=float)
    q_to = np.clip(q_open + reach * (q_target - q_open), hand.lower, hand.upper)
    placements = search_placements(obj, gap, grid)
    poses = np.stack([t for t, _ in placements])
    closed = close_chains(hand, obj, poses, q_open, q_to, tol)
    found = cover_contacts(hand, obj, poses, closed, tol)
    closure, rest = [], []
    for k, ((t, values), q, contacts) in enumerate(zip(placements, closed, found, strict=True)):
        if contacts is None or len(contacts.links) < MIN_CONTACTS:
            continue
        grasp = Grasp(
            object_from_palm=t, q=q, contacts=contacts, q_pregrasp=q_open, hand=hand.name,
            planner=planner, params={**values, "reach": reach, "method": "search"},
            object_spec=obj.spec, metrics=_closure_metrics(obj, contacts),
            **fields,
        )  # fmt: skip
        (closure if grasp.metrics.force_closure else rest).append((k, grasp))
    yield from _by_epsilon(obj, closure)
    # without force closure the origin is not inside the hull: ε is 0 for all of these
    yield from (grasp for _, grasp in rest)


#: Unit wrench directions whose support values bound a hull's ε from above (the
#: ball of radius ε about the origin lies in the hull, so ε <= max_i u . w_i for every
#: unit u): the 12 signed axes; the nearest facets' normals of every hull built join
#: them, which tightens the bounds of similar grasps.
_BOUND_DIRECTIONS = np.vstack([np.eye(6), -np.eye(6)])
#: Added to the bound: far above qhull's round-off in ε, far below ε's scale (~0.01).
_BOUND_SLACK = 1e-9


def _by_epsilon(obj, candidates: list[tuple[int, Grasp]]) -> Iterator[Grasp]:
    """Force-closure ``candidates`` (grid index, grasp) in the order of (-ε, index),
    building a hull only when its grasp's upper bound on ε (:data:`_BOUND_DIRECTIONS`)
    could still put it next: a grasp is yielded once no unbuilt one can beat it."""
    if not candidates:
        return
    index = np.array([k for k, _ in candidates])
    W = [_wrenches(obj, g.contacts) for _, g in candidates]
    stacked = np.vstack(W)
    starts = np.r_[0, np.cumsum([len(w) for w in W])[:-1]]

    def support(directions: np.ndarray) -> np.ndarray:
        """(n,) the smallest support value over ``directions`` of each candidate."""
        return np.maximum.reduceat(stacked @ directions.T, starts, axis=0).min(axis=1)

    bound = support(_BOUND_DIRECTIONS) + _BOUND_SLACK
    unbuilt = np.ones(len(W), dtype=bool)
    built = []  # heap of (-ε, index, grasp)
    while unbuilt.any() or built:
        if unbuilt.any():
            # the unbuilt candidate that could come next: largest bound, then grid order
            rows = np.flatnonzero(unbuilt)
            u = rows[np.lexsort((index[rows], -bound[rows]))[0]]
        if built and (not unbuilt.any() or built[0][:2] <= (-bound[u], index[u])):
            yield heapq.heappop(built)[2]
            continue
        unbuilt[u] = False
        grasp = candidates[u][1]
        report, nearest = _hull_report(grasp.metrics, W[u])
        eps = report.epsilon_l1 if np.isfinite(report.epsilon_l1) else 0.0  # a failed hull
        heapq.heappush(built, (-eps, int(index[u]), dataclasses.replace(grasp, metrics=report)))
        if nearest is not None and unbuilt.any():
            bound = np.minimum(bound, support(nearest) + _BOUND_SLACK)


def _hull_report(closure: QualityReport, W: np.ndarray) -> tuple[QualityReport, np.ndarray]:
    """The closure-only report with the L1 hull's ε and volume of wrenches W added (as
    :func:`handsim.quality.evaluate_contacts` would give them), and the hull's nearest
    facet normals."""
    t0 = time.perf_counter()
    hull = hull_metrics(W)
    report = dataclasses.replace(
        closure,
        epsilon_l1=hull.epsilon,
        gws_volume=hull.volume,
        status={**closure.status, "hull": hull.reason},
        time_s={**closure.time_s, "hull": time.perf_counter() - t0},
    )
    return report, hull.nearest


def _closure_metrics(obj, contacts: Contacts) -> QualityReport:
    """The force-closure LP of a contact set (the contacts' alone: no hand Jacobian, no
    synergy basis), what every candidate gets; :func:`_hull_report` adds the L1 hull
    (~20 times the LP's time) where it is needed: without force closure ε is 0."""
    return evaluate_contacts(
        contacts,
        np.asarray(obj.center_mass, dtype=float),
        float(obj.characteristic_length),
        metrics=("force_closure",),
    )


def _wrenches(obj, contacts: Contacts) -> np.ndarray:
    """The primitive wrenches of a contact set about the object's centre of mass, as
    :func:`handsim.quality.evaluate_contacts` builds them."""
    centre = np.asarray(obj.center_mass, dtype=float)
    return primitive_wrenches(contacts, centre, float(obj.characteristic_length))


def _ranked(obj, grasp: Grasp) -> Grasp:
    """``grasp`` with its hull metrics when ranking skipped them (no force closure)."""
    if grasp.metrics.status.get("hull") != "skipped":
        return grasp
    report, _ = _hull_report(grasp.metrics, _wrenches(obj, grasp.contacts))
    return dataclasses.replace(grasp, metrics=report)


def _certified(hand, obj, grasp: Grasp) -> Grasp:
    depth = penetration(hand, obj, grasp.q, grasp.object_from_palm).depth
    return dataclasses.replace(grasp, penetration=depth)


def _complete(hand, obj, grasp: Grasp) -> Grasp:
    return dataclasses.replace(grasp, metrics=evaluate(hand, obj, grasp))


def search_grasps(
    hand: Hand, obj, q_target: np.ndarray, n: int = 1, tol: float = SEARCH_TOL,
    complete: bool = True, **search,
) -> list[Grasp]:  # fmt: skip
    """Up to ``n`` grasps of :func:`ranked_placements` (``search``: its arguments), best
    first, each penetrating the object by at most ``tol`` in exact geometry, with its
    ``penetration`` and every metric (``complete=False``: only the ranking metrics, for
    a caller that evaluates the grasp itself); empty when none passes."""
    out = []
    for grasp in ranked_placements(hand, obj, q_target, tol=tol, **search):
        if len(out) >= n:
            break
        grasp = _certified(hand, obj, grasp)
        if grasp.penetration <= tol:
            out.append(_complete(hand, obj, grasp) if complete else _ranked(obj, grasp))
    return out


def search_grasp(hand: Hand, obj, q_target: np.ndarray, tol: float = SEARCH_TOL, **search) -> Grasp:
    """The best grasp of :func:`ranked_placements` within ``tol`` of exact
    non-penetration; when none is, the best placement regardless (its ``penetration``
    says how deep)."""
    fallback = None
    for grasp in ranked_placements(hand, obj, q_target, tol=tol, **search):
        grasp = _certified(hand, obj, grasp)
        if grasp.penetration <= tol:
            return _complete(hand, obj, grasp)
        fallback = fallback or grasp
    if fallback is None:
        raise HandsimError(
            f"no placement of the search grid gives {MIN_CONTACTS} contacts on {obj.spec}"
        )
    return _complete(hand, obj, fallback)
