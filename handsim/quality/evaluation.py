"""Every metric of a contact set or a planned grasp, one at a time or in a process pool."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from handsim.config import GRAVITY
from handsim.contacts import Contacts, check_number, contact_jacobian
from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.pool import default_workers, process_pool
from handsim.quality.closure import ClosureResult, force_closure_wrenches
from handsim.quality.conic import GripResult, SocEpsilonResult, epsilon_soc, min_grip_force
from handsim.quality.hull import HullResult, hull_metrics
from handsim.quality.indices import kinematic_indices
from handsim.quality.report import (
    GRIP_DIRECTIONS,
    METRICS,
    KinematicIndices,
    QualityReport,
    SynergyForces,
)
from handsim.quality.synergy_forces import (
    CONTACT_STIFFNESS,
    F_MAX,
    F_MIN,
    JOINT_STIFFNESS,
    SYNERGY_STIFFNESS,
    synergy_force_distribution,
)
from handsim.quality.wrench import (
    N_EDGES,
    _rank,
    _vec3,
    default_characteristic_length,
    grasp_matrix,
    primitive_wrenches,
)
from handsim.synergy import load_basis

log = logging.getLogger(__name__)


def _timed(status: dict[str, str], times: dict[str, float], name: str, fn: Callable[[], Any]):
    t0 = time.perf_counter()
    try:
        out = fn()
    except HandsimError:
        raise
    except Exception as exc:  # a solver failure is a status, never a crashed sweep
        log.warning("quality metric %s failed: %s", name, exc)
        status[name] = f"error: {type(exc).__name__}: {exc}"
        out = None
    times[name] = time.perf_counter() - t0
    return out


def _check_inputs(
    contacts: Contacts,
    centre: np.ndarray | None,
    characteristic_length: float | None,
    mass: float | None,
    J: np.ndarray | None,
    metrics: Iterable[str] | None,
) -> tuple[set[str], np.ndarray, float, float | None, np.ndarray | None]:
    """The metrics wanted, and centre, L, mass and J (n_l, n_q) checked and defaulted."""
    if not isinstance(contacts, Contacts):
        raise HandsimError(f"contacts must be a Contacts, got {type(contacts).__name__}")
    wanted = set(METRICS if metrics is None else metrics)
    unknown = wanted - set(METRICS)
    if unknown:
        raise HandsimError(f"metrics must be among {METRICS}, got {sorted(unknown)}")
    c = contacts.points.mean(axis=0) if contacts.n else np.zeros(3)
    centre = c if centre is None else _vec3("centre", centre)
    L = (
        default_characteristic_length(contacts.points, centre)
        if characteristic_length is None
        else check_number("characteristic_length", characteristic_length, positive=True)
    )
    if mass is not None:
        mass = check_number("mass", mass, positive=True)
    if J is not None:
        J = np.asarray(J, dtype=float)
        if J.ndim == 3:
            J = contact_jacobian(contacts, J)
        if J.ndim != 2 or J.shape[0] != contacts.n_l or not np.isfinite(J).all():
            raise HandsimError(
                f"J must be a finite ({contacts.n_l}, n_q) or ({contacts.n}, 6, n_q) array, "
                f"got shape {J.shape}"
            )
    return wanted, centre, L, mass, J


class _Runner:
    """Runs the wanted metrics one by one, recording each one's status and time."""

    def __init__(self, wanted: set[str]):
        self.wanted = wanted
        self.status = {m: "skipped" for m in METRICS}
        self.times = {m: 0.0 for m in METRICS}

    def run(self, name: str, default: Any, fn: Callable[[], Any]) -> Any:
        """``fn()`` if ``name`` is wanted and succeeds (its ``reason`` is the status),
        else ``default`` (the status says "skipped" or the error)."""
        if name not in self.wanted:
            return default
        res = _timed(self.status, self.times, name, fn)
        if res is None:
            return default
        self.status[name] = res.reason
        return res


def _wrench_space_metrics(
    runner: _Runner,
    contacts: Contacts,
    centre: np.ndarray,
    L: float,
    n_edges: int,
    directions: np.ndarray | None,
    gravity_directions: np.ndarray | None,
) -> tuple[ClosureResult, HullResult, SocEpsilonResult, GripResult]:
    """Force closure, the L1 hull, the exact-cone epsilon and the grip force, in turn."""
    nan = math.nan
    wrenches: list[np.ndarray] = []  # the primitive wrenches, built once for both

    def W() -> np.ndarray:
        if not wrenches:
            wrenches.append(primitive_wrenches(contacts, centre, L, n_edges))
        return wrenches[0]

    fc = runner.run(
        "force_closure",
        ClosureResult(False, nan, 0, "skipped"),
        lambda: force_closure_wrenches(W()),
    )
    hull = runner.run(
        "hull",
        HullResult(nan, nan, "skipped"),
        lambda: hull_metrics(W()),
    )
    soc = runner.run(
        "epsilon_soc",
        SocEpsilonResult(nan, np.zeros(0), np.zeros((0, 6)), "skipped"),
        lambda: epsilon_soc(contacts, centre, L, directions),
    )
    Dg = GRIP_DIRECTIONS if gravity_directions is None else np.asarray(gravity_directions, float)
    grip = runner.run(
        "grip_force",
        GripResult(np.full(len(Dg), nan), Dg, "skipped"),
        lambda: min_grip_force(contacts, centre, L, Dg),
    )
    return fc, hull, soc, grip


def _synergy_metric(
    runner: _Runner,
    contacts: Contacts,
    centre: np.ndarray,
    L: float,
    mass: float | None,
    J: np.ndarray | None,
    S: np.ndarray | None,
    w_ext: np.ndarray | None,
    stiffness: tuple[float, float, float],
    f_min: float,
    f_max: float,
) -> SynergyForces | None:
    """The synergy force distribution (None when skipped or failed); the external
    wrench defaults to the object's weight along -z (zero without a mass)."""
    if "synergy" not in runner.wanted:
        return None
    if J is None:
        runner.status["synergy"] = "skipped: no hand Jacobian"
        return None
    w = w_ext
    if w is None:
        w = np.zeros(6)
        if mass is not None:
            w[2] = -mass * GRAVITY
    return runner.run(
        "synergy",
        None,
        lambda: synergy_force_distribution(contacts, centre, L, J, S, w, *stiffness, f_min, f_max),
    )


def evaluate_contacts(
    contacts: Contacts,
    centre: np.ndarray | None = None,
    characteristic_length: float | None = None,
    mass: float | None = None,
    J: np.ndarray | None = None,
    S: np.ndarray | None = None,
    *,
    n_edges: int = N_EDGES,
    directions: np.ndarray | None = None,
    gravity_directions: np.ndarray | None = None,
    w_ext: np.ndarray | None = None,
    contact_stiffness: float = CONTACT_STIFFNESS,
    joint_stiffness: float = JOINT_STIFFNESS,
    synergy_stiffness: float = SYNERGY_STIFFNESS,
    f_min: float = F_MIN,
    f_max: float = F_MAX,
    metrics: Iterable[str] | None = None,
) -> QualityReport:
    """All metrics of a contact set, without a hand.

    Parameters
    ----------
    contacts : Contacts
        Points, inward normals, mu, contact models, torsion (world frame).
    centre : (3,) float, optional
        Object reference point (its centre of mass, m); default the contacts' mean.
    characteristic_length : float, optional
        Torque normalisation L (m); default the largest contact distance from
        ``centre`` (pass the object's maximum radius when you know it).
    mass : float, optional
        Object mass (kg): grip forces in N and the synergy problem's default
        external wrench (gravity along -z). Without it the grip force is per weight.
    J : (n_l, n_q) or (n, 6, n_q) float, optional
        Hand Jacobian (``H J~``) or the per-contact twist Jacobians of
        ``Hand.jacobian``; needed for the synergy and kinematic metrics.
    S : (n_q, k) float, optional
        Synergy matrix; default fully actuated (identity).
    metrics : iterable of str, optional
        Subset of :data:`METRICS` to compute (default all); others are "skipped".
    """
    wanted, centre, L, mass, J = _check_inputs(
        contacts, centre, characteristic_length, mass, J, metrics
    )
    runner = _Runner(wanted)
    G = grasp_matrix(contacts, centre, L)
    rank_g = _rank(G)
    fc, hull, soc, grip = _wrench_space_metrics(
        runner, contacts, centre, L, n_edges, directions, gravity_directions
    )
    stiffness = (contact_stiffness, joint_stiffness, synergy_stiffness)
    syn = _synergy_metric(runner, contacts, centre, L, mass, J, S, w_ext, stiffness, f_min, f_max)
    nan = math.nan
    kin = runner.run(
        "kinematic",
        KinematicIndices(nan, nan, nan, nan, nan, "skipped"),
        lambda: kinematic_indices(G, J),
    )
    return QualityReport(
        n_contacts=contacts.n,
        mu=contacts.mu,
        model=contacts.model,
        torsion=contacts.torsion,
        characteristic_length=L,
        centre=centre,
        n_edges=int(n_edges),
        rank_g=rank_g,
        force_closure=bool(fc.force_closure),
        closure_margin=fc.margin,
        epsilon_l1=hull.epsilon,
        gws_volume=hull.volume,
        epsilon_soc=soc.epsilon,
        soc_reach=soc.reach,
        mass=mass,
        grip_directions=grip.directions,
        grip_force_per_weight=grip.per_weight,
        synergy=syn,
        kinematics=kin,
        status=runner.status,
        time_s=runner.times,
    )


def grasp_inputs(
    hand: Any,
    obj: Any,
    grasp: Grasp,
    mu: float | None = None,
    model: Any = None,
    basis: Any = None,
) -> dict[str, Any]:
    """The :func:`evaluate_contacts` arguments of a planned grasp (see :func:`evaluate`).

    Returns a dict with ``contacts``, ``centre``, ``characteristic_length``, ``mass``,
    ``J`` (n_l, 15) = H J~ from ``hand.jacobian`` and ``S`` (or None).
    """
    contacts = grasp.contacts
    if not isinstance(contacts, Contacts):
        raise HandsimError(f"grasp.contacts must be a Contacts, got {type(contacts).__name__}")
    changes: dict[str, Any] = {}
    if mu is not None:
        changes["mu"] = mu
    if model is not None:
        changes["model"] = model
    if changes:
        contacts = contacts.replace(**changes)
    J = None
    if hand is not None and contacts.n:
        linked = [i for i, link in enumerate(contacts.links) if link is not None]
        if linked:
            J6_part = np.asarray(
                hand.jacobian(
                    np.asarray(grasp.q, dtype=float),
                    [contacts.links[i] for i in linked],
                    contacts.points[linked],
                    grasp.object_from_palm,
                ),
                dtype=float,
            )
            J6 = np.zeros((contacts.n, 6, J6_part.shape[2]))
            J6[linked] = J6_part
            if len(linked) < contacts.n:
                log.info(
                    "%d contacts have no hand link: zero Jacobian rows", contacts.n - len(linked)
                )
            J = contact_jacobian(contacts, J6)
    S = None
    if basis is None and grasp.k is not None:
        basis = load_basis(grasp.basis, grasp.k)
    if basis is not None:
        S = np.asarray(basis.S, dtype=float)
    centre = np.asarray(obj.center_mass, dtype=float)
    return {
        "contacts": contacts,
        "centre": centre,
        "characteristic_length": float(obj.characteristic_length),
        "mass": float(obj.mass),
        "J": J,
        "S": S,
    }


def evaluate(
    hand: Any,
    obj: Any,
    grasp: Grasp,
    mu: float | None = None,
    model: str | Sequence[str] | None = None,
    basis: Any = None,
    **options: Any,
) -> QualityReport:
    """Every metric of a planned grasp.

    ``grasp`` is a :class:`handsim.grasp.Grasp` in the object frame: its ``contacts``,
    ``q``, ``object_from_palm`` and synergy basis (``basis``, ``k``; none when ``k``
    is None). The hand Jacobian comes from ``hand.jacobian(grasp.q, links, points,
    object_from_palm)`` (contacts without a link get zero rows); centre, L and mass
    from ``obj`` (``center_mass``, ``characteristic_length``, ``mass``).
    ``mu``/``model`` override the contacts'; ``basis`` (a SynergyBasis) overrides the
    grasp's. Other options go to :func:`evaluate_contacts`.
    """
    return evaluate_contacts(**grasp_inputs(hand, obj, grasp, mu, model, basis), **options)


def _run_job(job: Mapping[str, Any]) -> QualityReport:
    return evaluate_contacts(**job)


def evaluate_batch(
    jobs: Iterable[Mapping[str, Any]], workers: int | None = None, chunksize: int = 4
) -> list[QualityReport]:
    """Evaluate many contact sets in a process pool; reports in input order.

    Each job is a dict of :func:`evaluate_contacts` keyword arguments. ``workers``
    defaults to the cores this process may run on (:func:`handsim.pool.default_workers`);
    ``workers=1`` runs in this process. Each worker
    compiles its cvxpy problems once and re-uses them for its share of the jobs.
    """
    jobs = list(jobs)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise HandsimError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(jobs) <= 1:
        return [_run_job(j) for j in jobs]
    with process_pool(workers) as workers_pool:
        return list(workers_pool.map(_run_job, jobs, chunksize=max(1, int(chunksize))))


def evaluate_many(
    hand: Any,
    obj: Any,
    grasps: Iterable[Any],
    mu: float | None = None,
    model: str | Sequence[str] | None = None,
    basis: Any = None,
    workers: int | None = None,
    **options: Any,
) -> list[QualityReport]:
    """:func:`evaluate` for many grasps: Jacobians here, metrics in a process pool."""
    jobs = [{**grasp_inputs(hand, obj, g, mu, model, basis), **options} for g in grasps]
    return evaluate_batch(jobs, workers=workers)
