"""Hand-written power (cylindrical) wraps: palm on the object, fingers around it, the
thumb opposing; and the wrap opening, the largest angle around the object's axis that
no contact covers.

A grasp for tests and the hand-model comparison (docs/simulation.md, "Power wraps"),
not a planner: the rules are fixed; what is searched is the placement on a small grid
and the thumb's posture (seeded, deterministic).

Rules (object frame; ``axis`` the object's long axis, ``normal`` the outward direction
of the face the palm lies on, perpendicular to the axis):

1. **Placement.** The palm faces the object along −``normal``, its palmar face
   ``gap`` from the object's support plane in that direction. In the palm plane the
   axis makes the angle φ with the palm's x axis (across the palm; φ < 0 runs from the
   index side toward the hypothenar, as an object lies in a human power grasp) and
   passes ``offset`` (m) from the palm centre keypoint, measured along the line's
   in-plane normal that points toward the fingers. The object's centre lies under
   the point of the line nearest the palm centre. Grid: :data:`ANGLES_DEG` ×
   :data:`OFFSETS`.
2. **Pre-shape.** The ``open`` pose (fingers extended and spread, thumb open).
3. **Fingers** (index to little, each alone) close by SynGrasp's SGcloseHand rule:
   MCP and PIP move together from the pre-shape toward their upper limits (DIP = 2/3
   PIP); when a link comes within ``contact_tol`` of the object the joints that move it
   stop and the distal ones go on; a finger stops when its distal link touches or its
   joints reach their limits. Abduction stays at the pre-shape's.
4. **Thumb**, last, the fingers closed: among thumb postures (its four joints; a
   seeded uniform sample of :data:`THUMB_SAMPLES` over the joint ranges, then
   :data:`THUMB_ROUNDS` rounds of local samples around the best), the one leaving the
   smallest opening such that a thumb link touches the object (within
   ``contact_tol``), none penetrates it deeper, the thumb touches no other link
   (``Hand.collision_exclusions`` aside) and the straight line in joint space from
   the pre-shape's thumb to it (the path the simulator's closing follows) stays clear
   of the object and of the other links.
5. Steps 3-4 run at every placement of the grid; the wrap with the palm and the thumb
   touching and the smallest opening wins.

The simulator executes the grasp as any other: approach along the palm normal with
the pre-shape (``q_pregrasp``), then a straight-line close to ``q`` and the squeeze.

Distances come from the hand's sphere cover against the object's signed distance
(:mod:`handsim.collision`), as in the planners; :func:`wrap_opening` then measures the
result with PyBullet's closest points on the simulated bodies.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pybullet as p

from handsim import kinematics
from handsim.collision import sphere_set
from handsim.grasp import Grasp
from handsim.hand import Hand
from handsim.sim.config import SimConfig
from handsim.sim.world import World

FINGERS = ("index", "middle", "ring", "little")

#: The placement grid: axis angles φ in the palm plane (deg) and axis offsets (m).
ANGLES_DEG = (0.0, -15.0, -30.0, -45.0, -60.0, -75.0)
OFFSETS = (-0.01, 0.0, 0.01, 0.02)

#: The thumb search: uniform samples over the thumb's joint ranges, then rounds of
#: local samples (normal, spread in rad, halved each round) around the best THUMB_KEEP.
THUMB_SAMPLES = 30_000
THUMB_ROUNDS = 3
THUMB_LOCAL = 3_000
THUMB_SPREAD = 0.1
THUMB_KEEP = 8

#: Samples along a closing path (a finger's first contact is then bisected); they
#: are taken PATH_CHUNK at a time, and a path stops being sampled once it touches.
PATH_SAMPLES = 16
PATH_CHUNK = 4
BISECTIONS = 8

#: Link names the opening counts as the palm.
PALM = "palm"


#: Water-filled cylinders (1000 kg/m³, about the YCB soup can's 1010) 100 mm long.
CYLINDER_DIAMETERS_MM = (55, 66, 75, 80)
CYLINDER_LENGTH = 0.10
CYLINDER_DENSITY = 1000.0


def cylinder_spec(diameter_mm: float) -> str:
    """``primitive:cylinder:R,H:MASS`` of a reference cylinder (see above)."""
    r = diameter_mm / 2000.0
    mass = CYLINDER_DENSITY * np.pi * r * r * CYLINDER_LENGTH
    return f"primitive:cylinder:{r:g},{CYLINDER_LENGTH:g}:{mass:.3f}"


#: The reference power wraps (tests, benchmarks/bench_wraps.py, the models' READMEs):
#: (label, object spec, axis, normal of the face the palm lies on), object frame.
REFERENCE_WRAPS = (
    *(
        (f"cylinder {d} mm", cylinder_spec(d), (0.0, 0.0, 1.0), (-1.0, 0.0, 0.0))
        for d in CYLINDER_DIAMETERS_MM
    ),
    # 38 x 89 x 175 mm: the palm on a 89 x 175 face, the hand around the 38 mm depth.
    ("sugar box", "ycb:004_sugar_box", (0.0, 0.0, 1.0), (-1.0, 0.0, 0.0)),
    # 95 x 58 mm body: the palm on the wide face, the hand around the 58 mm depth.
    ("mustard bottle", "ycb:006_mustard_bottle", (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
)


@dataclass(frozen=True)
class WrapResult:
    """A hand-written power wrap and how well it encloses the object.

    grasp : the grasp (``q_pregrasp`` the open pose; the simulator closes to ``q``).
    opening_deg : the largest angle around the axis between neighbouring contacts
        (PyBullet closest points within ``contact_tol`` at the planned pose).
    contact_angles_deg : link -> angles (deg) of its contact points around the axis,
        measured from ``normal`` (the palm side) toward ``axis × normal``.
    phi_deg, offset : the placement that won (rule 1).
    search_opening_deg : the opening the search estimated (sphere cover, SDF grid).
    """

    grasp: Grasp
    opening_deg: float
    contact_angles_deg: dict[str, tuple[float, ...]]
    phi_deg: float
    offset: float
    search_opening_deg: float

    @property
    def palm_contact(self) -> bool:
        return PALM in self.contact_angles_deg

    @property
    def thumb_contact(self) -> bool:
        return any(link.startswith("thumb") for link in self.contact_angles_deg)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if not n > 0:
        raise ValueError(f"direction must be non-zero, got {v}")
    return v / n


def wrap_pose(
    hand: Hand, obj, axis, normal, phi_deg: float, offset: float, gap: float = 5e-4
) -> np.ndarray:
    """object_from_palm of rule 1 (see the module docstring)."""
    a = _unit(axis)
    n = _unit(np.asarray(normal, float) - (np.asarray(normal, float) @ a) * a)
    b = np.cross(n, a)
    phi = np.radians(phi_deg)
    rot = np.column_stack([np.cos(phi) * a - np.sin(phi) * b, np.sin(phi) * a + np.cos(phi) * b, n])
    pos, _ = hand.keypoints(hand.pose("open"))
    centre = pos[hand.keypoint_names.index("palm_centre")]  # on the palmar face
    # The axis line in the palm plane: through centre + offset * (its in-plane normal).
    across = np.array([-np.sin(phi), np.cos(phi), 0.0])
    on_line = centre + offset * across
    support = float(np.max(np.asarray(obj.mesh.vertices) @ n))
    t = np.eye(4)
    t[:3, :3] = rot
    # The palm point on_line sits at (support + gap) along n from the object's axis.
    t[:3, 3] = (support + gap) * n - rot @ on_line
    return t


class SphereCover:
    """Sphere-cover clearances of some links (names starting with ``prefix``) for
    batches of postures, the palm at ``object_from_palm``: one pose (4, 4) for every
    posture, or one per posture (N, 4, 4), row for row (:meth:`take`, :meth:`repeat`
    keep them aligned when the postures are subset or sampled)."""

    def __init__(self, hand: Hand, obj, object_from_palm: np.ndarray, prefix: str):
        self.hand, self.obj = hand, obj
        self.t = np.asarray(object_from_palm, dtype=float)
        s = sphere_set(hand)
        names = hand.link_names
        mask = np.array([names[li].startswith(prefix) for li in s.link])
        self.link = s.link[mask]
        self.links, self._slot = np.unique(self.link, return_inverse=True)
        self.centre = s.centre[mask]
        self.radius = s.radius[mask]

    def take(self, rows: np.ndarray) -> SphereCover:
        """The cover of the postures ``rows`` (itself when all share one palm pose)."""
        if self.t.ndim == 2:
            return self
        out = copy.copy(self)
        out.t = self.t[rows]
        return out

    def repeat(self, r: int) -> SphereCover:
        """The cover of each posture's ``r`` consecutive samples (rows repeated)."""
        if self.t.ndim == 2:
            return self
        out = copy.copy(self)
        out.t = np.repeat(self.t, r, axis=0)
        return out

    def centres(self, q: np.ndarray) -> np.ndarray:
        """(N, S, 3) sphere centres (object frame) for postures q (N, 15)."""
        q = np.atleast_2d(q)
        if self.t.ndim == 3 and len(self.t) != len(q):
            raise ValueError(f"{len(q)} postures for {len(self.t)} palm poses")
        rot, pos = kinematics.forward_selected(
            self.hand.tree, self.hand.expand(q), self.t, self.links
        )
        r = rot[:, self._slot]
        return (r @ self.centre[None, :, :, None])[..., 0] + pos[:, self._slot]

    def gaps(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, S) clearances (m, negative = penetration) and (N, S, 3) centres."""
        c = self.centres(q)
        d = self.obj.signed_distance(c.reshape(-1, 3)).reshape(c.shape[:2])
        return d - self.radius, c

    def touching(self, gap: np.ndarray, tol: float) -> np.ndarray:
        """(N, links) which of ``self.links`` are within ``tol`` (gap (N, S))."""
        out = np.zeros((gap.shape[0], len(self.links)), dtype=bool)
        for k in range(len(self.links)):
            out[:, k] = gap[:, self._slot == k].min(axis=1) <= tol
        return out

    def touching_spheres(
        self, gap: np.ndarray, centres: np.ndarray, tol: float
    ) -> tuple[list[int], np.ndarray]:
        """For one posture (gap (S,), centres (S, 3)): the touching links (hand link
        indices) and the centre of each one's closest sphere (n, 3)."""
        links, pts = [], []
        for k, link in enumerate(self.links):
            m = self._slot == k
            if gap[m].min() <= tol:
                links.append(int(link))
                pts.append(centres[m][np.argmin(gap[m])])
        return links, np.asarray(pts).reshape(-1, 3)

    def contact_points(self, gap: np.ndarray, centres: np.ndarray, tol: float) -> list:
        """Per posture, the closest sphere centre of every touching link."""
        return [self.touching_spheres(g, c, tol)[1] for g, c in zip(gap, centres, strict=True)]


def _first_contact(cover: SphereCover, q0: np.ndarray, q1: np.ndarray, tol: float) -> np.ndarray:
    """Path parameters (M,) in [0, 1] where q0 + s (q1 - q0) first touches (within
    ``tol``, not penetrating deeper than ``tol``); 1 where it never touches.

    q0, q1 : (M, 15) path ends (q0 may be (15,) for all)."""
    q1 = np.atleast_2d(q1)
    q0 = np.broadcast_to(q0, q1.shape)
    s = np.linspace(0.0, 1.0, PATH_SAMPLES)
    hit = np.zeros(len(q1), dtype=bool)
    first = np.zeros(len(q1), dtype=np.int64)
    step = q1 - q0
    for a in range(0, PATH_SAMPLES, PATH_CHUNK):
        rows = np.flatnonzero(~hit)
        if rows.size == 0:
            break
        sc = s[a : a + PATH_CHUNK]
        d0, d1 = q0[rows], step[rows]
        qs = d0[:, None, :] + sc[None, :, None] * d1[:, None, :]
        gap, _ = cover.take(rows).repeat(len(sc)).gaps(qs.reshape(-1, q1.shape[1]))
        touched = gap.min(axis=1).reshape(len(rows), len(sc)) <= tol
        now = touched.any(axis=1)
        hit[rows[now]] = True
        first[rows[now]] = a + touched[now].argmax(axis=1)
    out = np.ones(len(q1))
    if hit.any():
        lo = s[np.maximum(first[hit] - 1, 0)]
        hi = s[first[hit]]
        d0, d1 = q0[hit], q1[hit] - q0[hit]
        hit_cover = cover.take(np.flatnonzero(hit))
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            deep = hit_cover.gaps(d0 + mid[:, None] * d1)[0].min(axis=1) < -tol
            hi = np.where(deep, mid, hi)
            lo = np.where(deep, lo, mid)
        out[hit] = lo
    return out


def close_chain(
    cover: SphereCover, hand: Hand, q0: np.ndarray, target: np.ndarray, tol: float
) -> np.ndarray:
    """SGcloseHand's rule for one chain, batched: every posture (M, 15) moves toward its
    target; a link that touches stops the joints that move it, the joints beyond go on;
    the chain stops when its last link touches or every joint has arrived.

    The chain's joints are those where ``target`` differs from ``q0``; the joints
    that move a link are found from the kinematic tree."""
    target = np.array(np.atleast_2d(target), dtype=float)
    q = np.broadcast_to(np.asarray(q0, dtype=float), target.shape).copy()
    tree = hand.tree
    moves = np.zeros((len(cover.links), len(hand.joint_names)), dtype=bool)  # link k's joints
    for k, li in enumerate(cover.links):
        joints20 = [tree.joint_of_link[a] for a in tree.ancestors(int(li))]
        moving = {hand.all_joint_names[j] for j in joints20 if j >= 0}
        moves[k] = [n in moving for n in hand.joint_names]
    last = len(cover.links) - 1
    active = np.ones(len(q), dtype=bool)
    for _ in range(len(cover.links)):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        sub = cover.take(idx)
        s = _first_contact(sub, q[idx], target[idx], tol)
        q[idx] = q[idx] + s[:, None] * (target[idx] - q[idx])
        gap, _ = sub.gaps(q[idx])
        touch = cover.touching(gap, tol)
        done = (s >= 1.0) | touch[:, last] | ~touch.any(axis=1)
        go = idx[~done]
        stop = (touch[~done, :, None] & moves[None]).any(axis=1)  # joints of touching links
        target[go] = np.where(stop, q[go], target[go])  # these joints stop here
        arrived = np.isclose(target[go], q[go]).all(axis=1)
        active[idx[done]] = False
        active[go[arrived]] = False
    return q


def close_fingers(
    hand: Hand, obj, object_from_palm: np.ndarray, q_pre: np.ndarray, tol: float
) -> np.ndarray:
    """Rule 3: the four fingers closed by the SGcloseHand rule (thumb unchanged)."""
    names = hand.joint_names
    q = np.asarray(q_pre, float).copy()
    for f in FINGERS:
        cover = SphereCover(hand, obj, object_from_palm, f + "_")
        target = q.copy()
        for j in (names.index(f"{f}_mcp"), names.index(f"{f}_pip")):
            target[j] = hand.upper[j]
        q = close_chain(cover, hand, q, target, tol)[0]
    return q


def _angles(points: np.ndarray, axis: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Angles (rad) of points around the axis through the origin, from ``normal``."""
    b = np.cross(axis, normal)
    return np.arctan2(points @ b, points @ normal)


def opening_deg(angles_rad) -> float:
    """The largest angle (deg) between circularly neighbouring angles (360 for < 2)."""
    a = np.sort(np.mod(np.asarray(angles_rad, float), 2 * np.pi))
    if a.size < 2:
        return 360.0
    gaps = np.diff(np.r_[a, a[0] + 2 * np.pi])
    return float(np.degrees(gaps.max()))


def _self_contact(hand: Hand, thumb_centres: np.ndarray, q: np.ndarray, t) -> np.ndarray:
    """(N,) does the thumb touch another link (exclusions aside) at postures q (N, 15)?"""
    s = sphere_set(hand)
    names = hand.link_names
    excluded = {frozenset(pair) for pair in hand.collision_exclusions}
    thumb_links = sorted({int(li) for li in s.link if names[li].startswith("thumb")})
    other = np.array(
        [
            not names[li].startswith("thumb")
            and not all(frozenset((names[tl], names[li])) in excluded for tl in thumb_links)
            for li in s.link
        ]
    )
    cover_all = SphereCover(hand, None, t, "")
    others = cover_all.centres(q)[:, other]
    r_other = s.radius[other]
    r_thumb = s.radius[np.array([names[li].startswith("thumb") for li in s.link])]
    thumb_link = s.link[np.array([names[li].startswith("thumb") for li in s.link])]
    other_link = s.link[other]
    allowed = np.array(
        [[frozenset((names[a], names[b])) not in excluded for b in other_link] for a in thumb_link]
    )
    d = np.linalg.norm(thumb_centres[:, :, None, :] - others[:, None, :, :], axis=-1)
    gap = d - r_thumb[None, :, None] - r_other[None, None, :]
    gap = np.where(allowed[None], gap, np.inf)
    return gap.reshape(len(q), -1).min(axis=1) < 0.0


def _base_angles(hand, obj, t, q_fingers, axis, normal, tol) -> np.ndarray:
    """Contact angles (rad) of the palm and the closed fingers (the thumb left out)."""
    rest = SphereCover(hand, obj, t, "")
    gap, centres = rest.gaps(q_fingers[None, :])
    thumb = np.array([hand.link_names[li].startswith("thumb") for li in rest.link])
    gap = np.where(thumb[None], np.inf, gap)
    return _angles(rest.contact_points(gap, centres, tol)[0], axis, normal)


def _thumb_openings(hand, obj, t, q_pre, q_fingers, thumbs, base, axis, normal, tol):
    """Openings (M,) of thumb postures (M, 4) with the fingers at ``q_fingers``; 360
    where the thumb does not touch the object, penetrates it, touches another link, or
    cannot get there along the straight line from the pre-shape (checked best first,
    until THUMB_KEEP postures pass)."""
    cover = SphereCover(hand, obj, t, "thumb")
    q = np.tile(q_fingers, (len(thumbs), 1))
    q[:, :4] = thumbs
    gap, centres = cover.gaps(q)
    ok = cover.touching(gap, tol).any(axis=1) & (gap.min(axis=1) >= -tol)
    openings = np.full(len(q), 360.0)
    idx = np.flatnonzero(ok)
    for k, pts in zip(idx, cover.contact_points(gap[idx], centres[idx], tol), strict=True):
        openings[k] = opening_deg(np.r_[base, _angles(pts, axis, normal)])
    s = np.linspace(0.0, 1.0, PATH_SAMPLES)[1:-1]
    kept = 0
    for k in np.argsort(openings, kind="stable"):
        if openings[k] >= 360.0 or kept >= THUMB_KEEP:
            openings[k] = 360.0
            continue
        path = np.tile(q_fingers, (len(s), 1))
        path[:, :4] = q_pre[:4] + s[:, None] * (q[k, :4] - q_pre[:4])
        path = np.vstack([path, q[k]])
        g_path, c_path = cover.gaps(path)
        if g_path.min() < -tol or _self_contact(hand, c_path, path, t).any():
            openings[k] = 360.0
        else:
            kept += 1
    return openings


def _best_thumb(hand, obj, t, q_pre, q_fingers, axis, normal, tol):
    """Rule 4: the thumb posture with the smallest opening among a seeded random
    sample over the thumb's joint ranges, refined by rounds of local samples around
    the best (spread halved each round); None when no sample qualifies."""
    rng = np.random.default_rng(0)
    lo, hi = hand.lower[:4], hand.upper[:4]
    base = _base_angles(hand, obj, t, q_fingers, axis, normal, tol)
    thumbs = rng.uniform(lo, hi, size=(THUMB_SAMPLES, 4))
    args = (hand, obj, t, q_pre, q_fingers)
    openings = _thumb_openings(*args, thumbs, base, axis, normal, tol)
    spread = THUMB_SPREAD
    for _ in range(THUMB_ROUNDS):
        best = np.argsort(openings, kind="stable")[:THUMB_KEEP]
        best = best[openings[best] < 360.0]
        if best.size == 0:
            return None, 360.0
        local = thumbs[rng.choice(best, THUMB_LOCAL)] + rng.normal(0.0, spread, (THUMB_LOCAL, 4))
        local = np.clip(local, lo, hi)
        thumbs = np.vstack([thumbs[best], local])
        openings = np.r_[openings[best], _thumb_openings(*args, local, base, axis, normal, tol)]
        spread /= 2
    k = int(np.argmin(openings))
    if openings[k] >= 360.0:
        return None, 360.0
    q = q_fingers.copy()
    q[:4] = thumbs[k]
    return q, float(openings[k])


def wrap_opening(
    hand: Hand, obj, grasp: Grasp, axis, normal, contact_tol: float = 1e-3
) -> tuple[float, dict[str, tuple[float, ...]]]:
    """The opening (deg) of a grasp at its planned pose, from PyBullet's closest points
    (every hand link within ``contact_tol`` of the object's collision shape), and the
    contact angles per link (deg, from ``normal`` toward ``axis × normal``)."""
    a = _unit(axis)
    n = _unit(np.asarray(normal, float) - (np.asarray(normal, float) @ a) * a)
    with World(SimConfig(self_collision=False)) as world:
        sim_obj = world.add_object(obj, np.eye(4))
        sim_hand = world.add_hand(hand, grasp.object_from_palm, grasp.q)
        sim_hand.teleport(grasp.object_from_palm, grasp.q)
        pts = p.getClosestPoints(
            sim_hand.body, sim_obj.body, contact_tol, physicsClientId=world.client
        )
        names = sim_hand._link_names
        per_link: dict[str, list[float]] = {}
        for pt in pts:
            link = names.get(pt[3], str(pt[3]))
            ang = float(np.degrees(_angles(np.asarray(pt[6])[None, :], a, n)[0]))
            per_link.setdefault(link, []).append(round(ang, 2))
    angles = [np.radians(x) for v in per_link.values() for x in v]
    return opening_deg(angles), {k: tuple(sorted(v)) for k, v in sorted(per_link.items())}


def power_wrap(
    hand: Hand,
    obj,
    axis=(0.0, 0.0, 1.0),
    normal=(-1.0, 0.0, 0.0),
    angles_deg=ANGLES_DEG,
    offsets=OFFSETS,
    contact_tol: float = 1e-3,
    gap: float = 5e-4,
) -> WrapResult:
    """The best hand-written power wrap of ``obj`` (rules in the module docstring).

    Parameters
    ----------
    axis : (3,) the object's long axis (object frame).
    normal : (3,) outward normal of the side the palm lies on (made perpendicular to
        ``axis``).
    angles_deg, offsets : the placement grid (rule 1).
    contact_tol : a link this close (m) touches; a path stops before penetrating deeper.
    gap : palm face to the object's support plane (m) at the planned pose.

    Returns the :class:`WrapResult` with the smallest search opening among the
    placements where the palm and the thumb touch; its opening is then measured in
    PyBullet (:func:`wrap_opening`).
    """
    a = _unit(axis)
    n = _unit(np.asarray(normal, float) - (np.asarray(normal, float) @ a) * a)
    q_pre = hand.pose("open")
    best = None
    for phi in angles_deg:
        for off in offsets:
            t = wrap_pose(hand, obj, a, n, phi, off, gap)
            q_f = close_fingers(hand, obj, t, q_pre, contact_tol)
            q, est = _best_thumb(hand, obj, t, q_pre, q_f, a, n, contact_tol)
            if q is None:
                continue
            if best is None or est < best[0] - 1e-9:
                best = (est, phi, off, t, q)
    if best is None:
        raise ValueError("no placement of the grid lets the thumb touch the object")
    est, phi, off, t, q = best
    grasp = Grasp(
        object_from_palm=t,
        q=q,
        z=np.zeros(0),
        q_pregrasp=q_pre,
        hand=hand.name,
        planner="hand-written-wrap",
        params={"phi_deg": phi, "offset": off, "gap": gap, "contact_tol": contact_tol},
        object_spec=obj.spec,
    )
    opening, per_link = wrap_opening(hand, obj, grasp, a, n, contact_tol)
    return WrapResult(grasp, opening, per_link, phi, off, est)


def simulated_wrap(
    hand: Hand,
    obj,
    result: WrapResult,
    axis,
    normal,
    protocol: str = "disturb",
    config: SimConfig | None = None,
):
    """Validate a wrap (:func:`handsim.sim.validate.validate`) and measure its opening
    once more in the simulation, from the contact points at the end of closing (the
    last step of the settle stage, before any disturbance).

    Returns ``(SimResult, opening_deg, contact links at that step)``."""
    from handsim.sim.validate import validate

    a = _unit(axis)
    n = _unit(np.asarray(normal, float) - (np.asarray(normal, float) @ a) * a)
    seen: dict[str, list] = {}

    def observe(event) -> None:
        if event.stage == "settle" and event.index == event.n - 1:
            seen["contacts"] = event.world.contacts(event.hand, event.obj)
            seen["world_from_object"] = event.obj.pose()

    sim = validate(hand, obj, result.grasp, protocol=protocol, config=config, observer=observe)
    contacts = seen.get("contacts", [])
    points = np.array([c.position for c in contacts]).reshape(-1, 3)
    if contacts:  # into the object frame as it lies after closing
        t = seen["world_from_object"]
        points = (points - t[:3, 3]) @ t[:3, :3]
    return sim, opening_deg(_angles(points, a, n)), tuple(sorted({c.link for c in contacts}))
