"""Shared grasp-execution kinematics for the planners: approach, adaptive closing, contacts.

``approach`` moves the wrist along the palm normal until the first link touches the
object; ``close_hand`` then drives the synergy inputs along the closing direction with
SynGrasp's SGcloseHand behaviour (underactuated adaptive closing): a finger whose link
touches the object stops the joints that move that link while its distal joints keep
following the synergy; a finger stops entirely when its distal phalanx touches, when
it would collide with another finger, or when its joints reach their limits. Contact
events are located by bisection so that the final penetration stays below
``max_penetration``.

Distances come from the sphere cover of :mod:`handsim.collision` against the object's
signed distance; the object is any value with ``signed_distance(points)`` and
``closest(points) -> (points, distances, outward normals)``.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace

import numpy as np

from handsim.collision import clearance, sphere_centres, sphere_set
from handsim.contacts import Contacts
from handsim.grasp import Grasp
from handsim.hand import Hand
from handsim.penetration import penetration
from handsim.quality import evaluate
from handsim.synergy import SynergyBasis, load_basis
from planners.base import PlannerBase

FINGERS = ("thumb", "index", "middle", "ring", "little")


@dataclass(frozen=True)
class CloseSettings:
    """Tolerances and step sizes of approach and closing (SI units)."""

    contact_tol: float = 1e-3  #: a link within this clearance touches (m)
    max_penetration: float = 1e-3  #: deepest penetration accepted (m)
    approach_step: float = 4e-3  #: coarse approach step (m)
    max_approach: float = 0.15  #: give up approaching after this distance (m)
    close_step: float = 0.1  #: synergy step along the closing direction
    close_span: float = 4.0  #: total synergy travel along the closing direction
    bisections: int = 6  #: bisection steps when a finger would penetrate
    self_margin: float = 0.0  #: fingers closer than this collide with each other (m)


@dataclass(frozen=True)
class FingerModel:
    """Which independent joints move which links, per finger."""

    joints: dict[str, np.ndarray]  # finger -> (j,) independent joint indices
    link_joints: dict[int, np.ndarray]  # link index -> independent joints moving it
    link_finger: dict[int, str]  # link index -> finger ("palm" for the palm)
    distal: dict[str, int]  # finger -> distal link index


@functools.lru_cache(maxsize=8)
def finger_model(hand: Hand) -> FingerModel:
    tree = hand.tree
    col_of = {}
    for j20 in range(len(hand.all_joint_names)):
        nz = np.flatnonzero(hand.coupling[j20])
        if nz.size:
            col_of[j20] = int(nz[0])
    link_joints: dict[int, np.ndarray] = {}
    link_finger: dict[int, str] = {}
    for li in sphere_set(hand).links:
        cols = sorted(
            {
                col_of[tree.joint_of_link[a]]
                for a in tree.ancestors(li)
                if tree.joint_of_link[a] >= 0 and tree.joint_of_link[a] in col_of
            }
        )
        link_joints[li] = np.array(cols, dtype=int)
        name = hand.link_names[li]
        link_finger[li] = next((f for f in FINGERS if name.startswith(f + "_")), "palm")
    joints = {
        f: np.array([i for i, n in enumerate(hand.joint_names) if n.startswith(f + "_")])
        for f in FINGERS
    }
    distal = {}
    for f in FINGERS:
        links = [li for li, g in link_finger.items() if g == f]
        distal[f] = max(links, key=lambda li: len(link_joints[li]))
    return FingerModel(joints, link_joints, link_finger, distal)


def palm_normal(world_from_palm: np.ndarray) -> np.ndarray:
    """The direction the palm faces (palm frame −z) in the world."""
    return -world_from_palm[:3, 2]


def translate(world_from_palm: np.ndarray, offset: np.ndarray) -> np.ndarray:
    t = world_from_palm.copy()
    t[:3, 3] = t[:3, 3] + offset
    return t


def min_clearance(hand: Hand, obj, q: np.ndarray, world_from_palm: np.ndarray) -> float:
    return clearance(hand, obj, hand.link_poses(q, world_from_palm)).min


def approach(
    hand: Hand, obj, q: np.ndarray, world_from_palm: np.ndarray, settings: CloseSettings
) -> tuple[np.ndarray | None, str]:
    """Move along the palm normal until the first contact (clearance ≤ contact_tol).

    Returns the wrist pose at first contact, or None and the reason.
    """
    direction = palm_normal(world_from_palm)
    c0 = min_clearance(hand, obj, q, world_from_palm)
    if c0 < -settings.max_penetration:
        return None, f"pre-grasp pose penetrates the object by {-c0 * 1e3:.1f} mm"
    if c0 <= settings.contact_tol:
        return world_from_palm, ""
    lo, hi = 0.0, None
    s = 0.0
    while s < settings.max_approach:
        # Step by the current clearance (it is a safe lower bound), at least a minimum.
        s = min(s + max(settings.approach_step, 0.8 * c0), settings.max_approach)
        c = min_clearance(hand, obj, q, translate(world_from_palm, s * direction))
        if c <= settings.contact_tol:
            hi = s
            break
        lo, c0 = s, c
    if hi is None:
        return None, f"no contact within {settings.max_approach * 1e3:.0f} mm of approach"
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        c = min_clearance(hand, obj, q, translate(world_from_palm, mid * direction))
        if c > settings.contact_tol:
            lo = mid
        elif c < 0.0:
            hi = mid
        else:
            return translate(world_from_palm, mid * direction), ""
        if hi - lo < 1e-5:
            break
    return translate(world_from_palm, lo * direction), ""


@dataclass
class CloseResult:
    q: np.ndarray  # (15,) final joints
    q_ref: np.ndarray  # (15,) the synergy reference at the end of closing
    z_end: np.ndarray  # (k,) synergy inputs at the end of the travel
    link_clearance: dict[int, float]  # link index -> clearance (m)
    witness: dict[int, np.ndarray] = field(default_factory=dict)  # closest sphere centres
    witness_radius: dict[int, float] = field(default_factory=dict)
    self_collisions: list[tuple[str, str]] = field(default_factory=list)

    @property
    def penetration(self) -> float:
        return max(0.0, -min(self.link_clearance.values()))


def _finger_spheres(hand: Hand) -> dict[str, np.ndarray]:
    s = sphere_set(hand)
    fm = finger_model(hand)
    return {
        f: np.flatnonzero([fm.link_finger[int(li)] == f for li in s.link])
        for f in (*FINGERS, "palm")
    }


def _self_collision(hand: Hand, centres: np.ndarray, finger: str, margin: float) -> bool:
    """Does ``finger`` touch another finger (sphere-sphere, excluded pairs ignored)?"""
    s = sphere_set(hand)
    groups = _finger_groups(hand)
    mine = groups[finger]
    others = np.concatenate([groups[f] for f in FINGERS if f != finger])
    d = np.linalg.norm(centres[mine][:, None, :] - centres[others][None, :, :], axis=2)
    gap = d - s.radius[mine][:, None] - s.radius[others][None, :]
    return bool(gap.min() < margin)


@functools.lru_cache(maxsize=8)
def _finger_groups_cached(hand: Hand) -> tuple[tuple[str, np.ndarray], ...]:
    return tuple(_finger_spheres(hand).items())


def _finger_groups(hand: Hand) -> dict[str, np.ndarray]:
    return dict(_finger_groups_cached(hand))


def close_hand(
    hand: Hand,
    obj,
    basis: SynergyBasis,
    z0: np.ndarray,
    world_from_palm: np.ndarray,
    direction: np.ndarray,
    settings: CloseSettings,
    q0: np.ndarray | None = None,
) -> CloseResult:
    """Adaptive closing along the synergy ``direction`` (k,) from ``z0``.

    Each step takes the change of the synergy reference posture and applies it to the
    joints that are still free; a finger that would penetrate beyond
    ``max_penetration`` (or collide with another finger) is bisected back to the
    contact and the joints that move the touching link are frozen.

    Long because SGcloseHand's loop keeps its per-finger bookkeeping in one place.
    """
    fm = finger_model(hand)
    s = sphere_set(hand)
    groups = _finger_groups(hand)
    q_ref_prev, _ = basis.to_joints(z0)
    q = q_ref_prev.copy() if q0 is None else np.asarray(q0, float).copy()
    frozen = np.zeros(hand.n_dof, dtype=bool)
    n_steps = int(np.ceil(settings.close_span / settings.close_step))
    direction = np.asarray(direction, float)
    z_end = np.asarray(z0, float)

    def finger_clearances(q_try: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = hand.link_poses(q_try, world_from_palm)
        centres = sphere_centres(hand, poses)
        gap = obj.signed_distance(centres) - s.radius
        return gap, centres

    gap, centres = finger_clearances(q)
    for step in range(1, n_steps + 1):
        z_end = np.asarray(z0, float) + step * settings.close_step * direction
        q_ref, _ = basis.to_joints(z_end)
        dq = np.where(frozen, 0.0, q_ref - q_ref_prev)
        q_ref_prev = q_ref
        if not np.any(np.abs(dq) > 1e-9):
            if frozen.all():
                break
            continue
        q_try = np.clip(q + dq, hand.lower, hand.upper)
        gap_try, centres_try = finger_clearances(q_try)
        for f in FINGERS:
            jf = fm.joints[f]
            if np.all(frozen[jf]):
                continue
            idx = groups[f]
            bad = gap_try[idx].min() < -settings.max_penetration or _self_collision(
                hand, centres_try, f, settings.self_margin
            )
            if not bad:
                continue
            # Bisect this finger's step back to the contact.
            lo, hi = 0.0, 1.0
            for _ in range(settings.bisections):
                mid = 0.5 * (lo + hi)
                q_mid = q_try.copy()
                q_mid[jf] = q[jf] + mid * (q_try[jf] - q[jf])
                g_mid, c_mid = finger_clearances(q_mid)
                if g_mid[idx].min() < -settings.max_penetration or _self_collision(
                    hand, c_mid, f, settings.self_margin
                ):
                    hi = mid
                else:
                    lo = mid
            q_try[jf] = q[jf] + lo * (q_try[jf] - q[jf])
            # Freeze the joints that move the touching link(s) of this finger.
            g_new, c_new = finger_clearances(q_try)
            touching = [int(s.link[i]) for i in idx if g_new[i] <= settings.contact_tol]
            if not touching or _self_collision(hand, c_new, f, settings.self_margin + 1e-4):
                frozen[jf] = True  # blocked by another finger: the finger stops
            for li in set(touching):
                frozen[fm.link_joints[li]] = True
                if li == fm.distal[f]:
                    frozen[jf] = True
            gap_try, centres_try = g_new, c_new
        # Joints at their limits stop too.
        at_limit = (q_try <= hand.lower + 1e-9) & (dq < 0) | (q_try >= hand.upper - 1e-9) & (dq > 0)
        frozen |= at_limit
        q, gap, centres = q_try, gap_try, centres_try
        # Fingers whose distal link touches stop entirely.
        for f in FINGERS:
            d_idx = [i for i in groups[f] if int(s.link[i]) == fm.distal[f]]
            if gap[d_idx].min() <= settings.contact_tol:
                frozen[fm.joints[f]] = True
        if frozen.all():
            break

    link_clear: dict[int, float] = {}
    witness: dict[int, np.ndarray] = {}
    wr: dict[int, float] = {}
    for li in s.links:
        m = np.flatnonzero(s.link == li)
        j = m[np.argmin(gap[m])]
        link_clear[int(li)] = float(gap[j])
        witness[int(li)] = centres[j]
        wr[int(li)] = float(s.radius[j])
    q_ref_end, _ = basis.to_joints(z_end)
    return CloseResult(q, q_ref_end, z_end, link_clear, witness, wr)


def keypoint_of_link(hand: Hand, link: str, point: np.ndarray, q, world_from_palm) -> str | None:
    """The seed-004 key part a contact on ``link`` belongs to (None for middle phalanges)."""
    fm = finger_model(hand)
    li = hand.link_index(link)
    finger = fm.link_finger[li]
    if finger == "palm":
        pos, _ = hand.keypoints(q, world_from_palm)
        names = hand.keypoint_names
        i_c, i_f = names.index("palm_centre"), names.index("palm_forward")
        d_c = np.linalg.norm(point - pos[i_c])
        d_f = np.linalg.norm(point - pos[i_f])
        return "palm_centre" if d_c <= d_f else "palm_forward"
    if li == fm.distal[finger]:
        return f"{finger}_tip"
    return None


def extract_contacts(
    hand: Hand,
    obj,
    result: CloseResult,
    world_from_palm: np.ndarray,
    settings: CloseSettings,
    mu: float,
    model: str,
) -> Contacts:
    """One contact per touching link: the object point closest to the link's closest
    sphere, with the inward normal there."""
    links = [li for li, c in result.link_clearance.items() if c <= settings.contact_tol]
    if not links:
        return Contacts(np.zeros((0, 3)), np.zeros((0, 3)), mu=mu, model=model)
    centres = np.array([result.witness[li] for li in links])
    points, _, normals = obj.closest(centres)
    names = [hand.link_names[li] for li in links]
    kps = [
        keypoint_of_link(hand, n, p, result.q, world_from_palm)
        for n, p in zip(names, points, strict=True)
    ]
    return Contacts(
        points=np.asarray(points, float),
        normals=-np.asarray(normals, float),
        links=tuple(names),
        keypoints=tuple(kps),
        mu=mu,
        model=model,
    )


def opposition(contacts: Contacts) -> bool:
    """True when the thumb touches together with at least one other finger."""
    fingers = {link.split("_")[0] for link in contacts.links if link}
    return "thumb" in fingers and bool(fingers & {"index", "middle", "ring", "little"})


# ---------------------------------------------------------------------- shared by planners
#: Objects outside this size range are rejected before planning (m): the hand cannot
#: span more than its open aperture, nor hold a bead smaller than a few millimetres.
MIN_OBJECT_EXTENT = 0.008
MAX_GRASP_WIDTH = 0.16


def object_frame(obj) -> tuple[np.ndarray, np.ndarray]:
    """Principal axes (3, 3) (columns, largest extent first) and extents (3,) (m)."""
    vertices = np.asarray(obj.mesh.vertices, dtype=float)
    centred = vertices - vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    axes = vt.T
    proj = centred @ axes
    extents = proj.max(axis=0) - proj.min(axis=0)
    order = np.argsort(-extents)
    axes = axes[:, order]
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    return axes, extents[order]


def size_reason(obj) -> str:
    """Why the hand cannot grasp ``obj`` at all (too small / too large), or ""."""
    _, extents = object_frame(obj)
    if extents[0] < MIN_OBJECT_EXTENT:
        return (
            f"object too small: largest extent {extents[0] * 1e3:.1f} mm < "
            f"{MIN_OBJECT_EXTENT * 1e3:.0f} mm"
        )
    if extents[2] > MAX_GRASP_WIDTH:
        return (
            f"object too large: smallest extent {extents[2] * 1e3:.0f} mm > "
            f"hand aperture {MAX_GRASP_WIDTH * 1e3:.0f} mm"
        )
    return ""


def execute_pregrasp(
    hand: Hand,
    obj,
    basis: SynergyBasis,
    t_pre: np.ndarray,
    z_pre: np.ndarray,
    settings: CloseSettings,
    mu: float,
    model: str,
):
    """Stage 2 from a pre-grasp: approach, close along −z1, check the contacts.

    Returns ``((t_contact, CloseResult, Contacts), "")``, or ``(None, reason)`` when
    the grasp has fewer than 3 contacts, no thumb opposition or too much penetration.
    """
    q_pre, _ = basis.to_joints(z_pre)
    t_contact, why = approach(hand, obj, q_pre, t_pre, settings)
    if t_contact is None:
        return None, why
    direction = np.zeros(basis.k)
    direction[0] = -1.0
    result = close_hand(hand, obj, basis, z_pre, t_contact, direction, settings)
    contacts = extract_contacts(hand, obj, result, t_contact, settings, mu, model)
    if contacts.n < 3:
        return None, f"closing made {contacts.n} contact(s), need >= 3"
    if not opposition(contacts):
        return None, "no thumb opposition among the contacts"
    if result.penetration > settings.max_penetration + 1e-6:
        return None, f"penetration {result.penetration * 1e3:.2f} mm after closing"
    return (t_contact, result, contacts), ""


#: Every returned grasp penetrates the object by at most this in exact geometry (m).
MAX_PENETRATION = 1e-3
#: A certified push-out backs the wrist off this much more than the excess (m).
PUSH_MARGIN = 1e-4


def _close_at(hand, obj, run_basis, z_pre, t, settings, mu, model):
    """Close from ``z_pre`` at wrist pose ``t`` (no approach); the executed grasp or
    None and the reason."""
    direction = np.zeros(run_basis.k)
    direction[0] = -1.0
    result = close_hand(hand, obj, run_basis, z_pre, t, direction, settings)
    contacts = extract_contacts(hand, obj, result, t, settings, mu, model)
    if contacts.n < 3:
        return None, f"closing made {contacts.n} contact(s), need >= 3"
    if not opposition(contacts):
        return None, "no thumb opposition among the contacts"
    return (t, result, contacts), ""


def certify(hand, obj, basis, executed, z_pre, settings, mu, model):
    """The executed grasp with its exact penetration (handsim.penetration), pushed out
    when that exceeds :data:`MAX_PENETRATION`.

    The search measures penetration on the sphere cover and the distance grid; the
    exact depth of the capsules and the palm box can exceed it (the palm box's edges
    and corners, curved surfaces). A grasp over the limit is pushed out once: the
    wrist backs off along the palm normal by the excess and the hand closes again from
    the same synergy command with the grid's tolerance lowered by the grid's
    under-estimate there. Returns ``(executed, Penetration, "")``, or ``(None,
    Penetration, reason)`` when the pushed-out grasp is still too deep or loses its
    contacts.
    """
    t, result, _ = executed
    pen = penetration(hand, obj, result.q, t)
    if pen.depth <= MAX_PENETRATION:
        return executed, pen, ""
    excess = pen.depth - MAX_PENETRATION + PUSH_MARGIN
    t_back = translate(t, -excess * palm_normal(t))
    under = max(0.0, pen.depth - result.penetration)
    tighter = replace(settings, max_penetration=max(2e-4, settings.max_penetration - under))
    pushed, why = _close_at(hand, obj, basis, z_pre, t_back, tighter, mu, model)
    if pushed is None:
        return None, pen, f"exact penetration over 1 mm ({pen.link}); pushed out: {why}"
    pen2 = penetration(hand, obj, pushed[1].q, pushed[0])
    if pen2.depth > MAX_PENETRATION:
        return None, pen2, f"exact penetration over 1 mm ({pen2.link}) after pushing out"
    return pushed, pen2, ""


#: The metrics a planner searches and ranks with: force closure, epsilon_l1 and the GWS
#: volume. The exact-cone epsilon, grip forces, synergy and kinematic metrics cost
#: several times more and rank nothing, so only the grasps a planner returns get them
#: (:meth:`ClosingPlanner._complete`).
SEARCH_METRICS = ("force_closure", "hull")


def score(
    hand: Hand,
    obj,
    basis: SynergyBasis,
    t: np.ndarray,
    result: CloseResult,
    contacts,
    metrics=SEARCH_METRICS,
):
    """The QualityReport of an executed grasp (``metrics=None``: every metric)."""
    stub = Grasp(object_from_palm=t, q=result.q, z=result.z_end, contacts=contacts, mu=contacts.mu)
    return evaluate(hand, obj, stub, basis=basis, metrics=metrics)


def synergy_feasible(report) -> bool:
    """Whether the report's synergy-feasible force distribution exists."""
    return report.synergy is not None and bool(report.synergy.feasible)


def ranking_key(report) -> tuple[float, float]:
    """(epsilon_l1, gws_volume), with missing or non-finite values as 0."""
    out = []
    for value in (report.epsilon_l1, report.gws_volume):
        v = 0.0 if value is None else float(value)
        out.append(v if np.isfinite(v) else 0.0)
    return out[0], out[1]


@dataclass(frozen=True)
class Run:
    """What one ``plan`` call of a closing planner works with (kept off the planner)."""

    basis: SynergyBasis
    settings: CloseSettings
    mu: float
    contact_model: str


class ClosingPlanner(PlannerBase):
    """A planner whose stage 2 is :func:`execute_pregrasp` in the synergy basis.

    Subclasses have ``k``, ``basis``, ``mu`` and ``contact_model`` hyper-parameters;
    ``plan`` builds a :class:`Run` with :meth:`_new_run` and passes it along.
    """

    def _new_run(self) -> Run:
        return Run(load_basis(self.basis, self.k), CloseSettings(), self.mu, self.contact_model)

    @staticmethod
    def _execute(hand, obj, run: Run, t_pre: np.ndarray, z_pre: np.ndarray):
        """Approach + adaptive closing from a pre-grasp."""
        return execute_pregrasp(
            hand, obj, run.basis, t_pre, z_pre, run.settings, run.mu, run.contact_model
        )

    @staticmethod
    def _certify(hand, obj, run: Run, executed, z_pre):
        """:func:`certify` with this run's basis, settings, μ and contact model."""
        return certify(
            hand, obj, run.basis, executed, z_pre, run.settings, run.mu, run.contact_model
        )

    @staticmethod
    def _score(hand, obj, run: Run, t, result, contacts):
        """The search metrics (:data:`SEARCH_METRICS`) of an executed grasp."""
        return score(hand, obj, run.basis, t, result, contacts)

    @staticmethod
    def _complete(hand, obj, run: Run, grasp: Grasp) -> Grasp:
        """``grasp`` with every quality metric; the time is added to its force-closure
        stage, whose trace record also gets ``synergy_feasible``."""
        t0 = time.perf_counter()
        report = evaluate(hand, obj, grasp, basis=run.basis)
        dt = time.perf_counter() - t0
        *head, fc = grasp.trace
        scores = {**fc.scores, "synergy_feasible": float(synergy_feasible(report))}
        times = {**grasp.stage_times}
        times["force_closure"] = times.get("force_closure", 0.0) + dt
        return replace(
            grasp,
            metrics=report,
            trace=(*head, replace(fc, scores=scores, time_s=fc.time_s + dt)),
            stage_times=times,
        )

    def _grasp(self, hand, obj, run: Run, **fields) -> Grasp:
        """A Grasp carrying this planner's context (hand, μ, contact model, basis, params)."""
        return Grasp(
            hand=hand.name,
            mu=run.mu,
            contact_model=run.contact_model,
            basis=str(self.basis),
            k=run.basis.k,
            planner=self.name,
            params=self.get_params(),
            object_spec=str(getattr(obj, "spec", "")),
            **fields,
        )

    _key = staticmethod(ranking_key)
