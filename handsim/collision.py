"""Hand-object distances, penetration and contacts for the planners.

Two representations of the hand's collision geometry:

* **Sphere sets** (fast, batched, conservative): every capsule is covered by spheres
  centred along its axis at spacing s ≤ r / 2, inflated to sqrt(r² + (s/2)²) so that
  their union contains the capsule (over-estimate ≤ 3 % of r); the palm box by
  spheres on its mid-plane grid (spacing s ≤ 6 mm) inflated to
  sqrt(h² + 2 (s/2)²), h the half thickness, which contain the box's palmar and
  dorsal faces (over-estimate ≤ 0.8 mm; the box's corners are rounded off).
  The clearance of a sphere is ``signed_distance(centre) - radius``, one batched SDF
  query per configuration. A link's clearance is the minimum over its spheres;
  negative means penetration (depth = -clearance).
* **python-fcl** (exact): capsules and the palm box against the object's BVH for the
  final distance report, and capsule-capsule self-collision between links that are
  not excluded (``Hand.collision_exclusions``). FCL's mesh distance cannot see a
  shape lying wholly inside a closed mesh, so penetration depth always comes from
  the sphere sets and the signed distance.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from handsim.hand import Hand


@dataclass(frozen=True)
class SphereSet:
    """Spheres covering the hand: link index, centre in the link frame, radius."""

    link: np.ndarray  # (S,) int, index into hand.link_names
    centre: np.ndarray  # (S, 3) m, link frame
    radius: np.ndarray  # (S,) m
    links: tuple[int, ...]  # distinct link indices, in order of appearance


@functools.lru_cache(maxsize=8)
def _sphere_set(hand: Hand, palm_spacing: float = 0.006) -> SphereSet:
    link, centre, radius = [], [], []
    for cap in hand.capsules:
        li = hand.link_index(cap.link)
        length = float(np.linalg.norm(cap.p1 - cap.p0))
        n = max(2, int(np.ceil(length / (0.5 * cap.radius))) + 1)
        step = length / (n - 1)
        inflated = float(np.hypot(cap.radius, step / 2))
        for t in np.linspace(0.0, 1.0, n):
            link.append(li)
            centre.append(cap.p0 + t * (cap.p1 - cap.p0))
            radius.append(inflated)
    for box in hand.boxes:
        li = hand.link_index(box.link)
        sx, sy, sz = box.size
        r = sz / 2
        nx = max(2, int(np.ceil((sx - 2 * r) / palm_spacing)) + 1)
        ny = max(2, int(np.ceil((sy - 2 * r) / palm_spacing)) + 1)
        xs = np.linspace(-sx / 2 + r, sx / 2 - r, nx)
        ys = np.linspace(-sy / 2 + r, sy / 2 - r, ny)
        rot, t = box.link_from_shape[:3, :3], box.link_from_shape[:3, 3]
        inflated = float(np.sqrt(r**2 + (xs[1] - xs[0]) ** 2 / 4 + (ys[1] - ys[0]) ** 2 / 4))
        for x in xs:
            for y in ys:
                link.append(li)
                centre.append(rot @ np.array([x, y, 0.0]) + t)
                radius.append(inflated)
    link_arr = np.array(link)
    _, first = np.unique(link_arr, return_index=True)
    order = tuple(int(link_arr[i]) for i in sorted(first))
    return SphereSet(link_arr, np.array(centre), np.array(radius), order)


def sphere_set(hand: Hand) -> SphereSet:
    """The cached sphere cover of ``hand``."""
    return _sphere_set(hand)


def sphere_centres(hand: Hand, link_poses: np.ndarray) -> np.ndarray:
    """World centres (..., S, 3) of the sphere set for link poses (..., L, 4, 4)."""
    s = sphere_set(hand)
    t = link_poses[..., s.link, :, :]
    return np.einsum("...ij,...j->...i", t[..., :3, :3], s.centre) + t[..., :3, 3]


@dataclass(frozen=True)
class Clearance:
    """Per-link clearance to the object (m; negative = penetration)."""

    links: tuple[int, ...]  # link indices
    clearance: np.ndarray  # (n_links,)
    witness: np.ndarray  # (n_links, 3) world centre of the closest sphere of each link
    witness_radius: np.ndarray  # (n_links,)

    @property
    def min(self) -> float:
        return float(self.clearance.min())

    @property
    def penetration(self) -> float:
        """Deepest penetration (m, ≥ 0)."""
        return float(max(0.0, -self.clearance.min()))


def clearance(hand: Hand, obj, link_poses: np.ndarray) -> Clearance:
    """Clearance of every link with geometry to ``obj`` at one configuration.

    ``obj`` needs ``signed_distance(points (n, 3)) -> (n,)`` (positive outside).
    """
    s = sphere_set(hand)
    centres = sphere_centres(hand, link_poses)
    gap = obj.signed_distance(centres) - s.radius
    clear = np.empty(len(s.links))
    witness = np.empty((len(s.links), 3))
    wr = np.empty(len(s.links))
    for k, li in enumerate(s.links):
        mask = np.flatnonzero(s.link == li)
        j = mask[np.argmin(gap[mask])]
        clear[k] = gap[j]
        witness[k] = centres[j]
        wr[k] = s.radius[j]
    return Clearance(s.links, clear, witness, wr)


def batch_min_clearance(hand: Hand, obj, link_poses: np.ndarray) -> np.ndarray:
    """Minimum clearance (N,) over all spheres for a batch of link poses (N, L, 4, 4)."""
    s = sphere_set(hand)
    centres = sphere_centres(hand, link_poses)
    n = centres.shape[0]
    gap = obj.signed_distance(centres.reshape(-1, 3)).reshape(n, -1) - s.radius
    return gap.min(axis=1)


# ---------------------------------------------------------------------- python-fcl
class FclHand:
    """python-fcl collision objects of the hand (capsules, palm box) and the object."""

    def __init__(self, hand: Hand, mesh):
        import fcl

        self._fcl = fcl
        self.hand = hand
        bvh = fcl.BVHModel()
        bvh.beginModel(len(mesh.vertices), len(mesh.faces))
        bvh.addSubModel(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=int))
        bvh.endModel()
        self.object = fcl.CollisionObject(bvh, fcl.Transform())
        self.shapes = []  # (link index, link_from_shape (4, 4), fcl object)
        for cap in hand.capsules:
            axis = cap.p1 - cap.p0
            length = float(np.linalg.norm(axis))
            t = np.eye(4)
            t[:3, :3] = _frame_with_z(axis / length if length > 0 else np.array([0, 0, 1.0]))
            t[:3, 3] = 0.5 * (cap.p0 + cap.p1)
            geom = fcl.Capsule(cap.radius, length)
            self.shapes.append((hand.link_index(cap.link), t, fcl.CollisionObject(geom)))
        for box in hand.boxes:
            geom = fcl.Box(*box.size)
            self.shapes.append(
                (hand.link_index(box.link), box.link_from_shape, fcl.CollisionObject(geom))
            )
        excluded = {
            frozenset((hand.link_index(a), hand.link_index(b)))
            for a, b in hand.collision_exclusions
        }
        self.self_pairs = [
            (i, j)
            for i in range(len(self.shapes))
            for j in range(i + 1, len(self.shapes))
            if self.shapes[i][0] != self.shapes[j][0]
            and frozenset((self.shapes[i][0], self.shapes[j][0])) not in excluded
        ]

    def _place(self, link_poses: np.ndarray) -> None:
        fcl = self._fcl
        for li, t, co in self.shapes:
            w = link_poses[li] @ t
            co.setTransform(fcl.Transform(w[:3, :3], w[:3, 3]))

    def object_distances(self, link_poses: np.ndarray) -> np.ndarray:
        """Exact distance (m) of each shape to the object mesh; 0 when they intersect."""
        fcl = self._fcl
        self._place(link_poses)
        out = np.empty(len(self.shapes))
        for k, (_, _, co) in enumerate(self.shapes):
            res = fcl.DistanceResult()
            d = fcl.distance(self.object, co, fcl.DistanceRequest(), res)
            out[k] = max(d, 0.0)
        return out

    def self_collisions(self, link_poses: np.ndarray, margin: float = 0.0) -> list[tuple[str, str]]:
        """Link pairs (not excluded) closer than ``margin`` (m)."""
        fcl = self._fcl
        self._place(link_poses)
        names = self.hand.link_names
        hits = []
        for i, j in self.self_pairs:
            res = fcl.DistanceResult()
            d = fcl.distance(self.shapes[i][2], self.shapes[j][2], fcl.DistanceRequest(), res)
            if d <= margin:
                pair = (names[self.shapes[i][0]], names[self.shapes[j][0]])
                if pair not in hits:
                    hits.append(pair)
        return hits


def _frame_with_z(z: np.ndarray) -> np.ndarray:
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def surface_offsets(obj, points: np.ndarray, h: float = 5e-4) -> tuple[np.ndarray, np.ndarray]:
    """Vectors (n, 3) from ``points`` to the nearest surface, and signed distances (n,).

    Uses the signed-distance field: offset = -sd * ∇sd / |∇sd|, with the gradient from
    ``obj.sdf_gradient`` when the object has one, else central differences (step h).
    Much cheaper than an exact closest-point query and accurate near the surface,
    which is where the planners' energies need it.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    sd = obj.signed_distance(pts)
    grad_fn = getattr(obj, "sdf_gradient", None)
    if grad_fn is not None:
        grad = np.asarray(grad_fn(pts), dtype=float)
    else:
        eye = np.eye(3) * h
        probe = (pts[:, None, :] + np.concatenate([eye, -eye])[None]).reshape(-1, 3)
        v = obj.signed_distance(probe).reshape(-1, 6)
        grad = (v[:, :3] - v[:, 3:]) / (2 * h)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    unit = np.where(norm > 1e-12, grad / np.maximum(norm, 1e-12), 0.0)
    return -sd[:, None] * unit, sd
