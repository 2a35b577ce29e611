"""Exact hand–object penetration: how deep the hand's true collision shapes reach into
the object.

The planners search with the sphere cover and the object's distance grid (fast,
approximate); every grasp they return is certified here, on the shapes themselves —
each phalanx capsule and the palm box with its edges and corners — against the
object's exact signed distance (:meth:`GraspObject.signed_distance` with
``exact=True``).

Depth of a shape = max over its points x of ``-d(x)``, d the object's signed distance
(positive outside), or 0. It is found by branch and bound over cells of the shape's
bounding box in its own frame: d is 1-Lipschitz, so every point of a cell of centre c
and half-diagonal ρ has ``-d(x) <= -d(c) + ρ``; cells that cannot hold a shape point
(the shape's own signed distance at c exceeds ρ) or cannot beat the deepest point
found are dropped, the others split in eight, until ρ < ``tol``. The result is an
upper bound within ``tol`` of the true depth (and a point that attains its lower end).

The coarse levels (cells larger than :data:`EXACT_BELOW`) bound d with the object's
distance grid minus :data:`GRID_MARGIN`, which exceeds the grid's error within 20 mm
of the surface (at most 0.35 mm measured on the catalogue; ``tests/test_penetration``
checks the margin); only the fine cells near the deepest region query the exact
distance, which costs about 0.1 ms a point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handsim.hand import Hand

#: Certification tolerance (m): reported depths exceed the true ones by at most this.
TOLERANCE = 2e-5
#: The grid screens cells while their half-diagonal exceeds this (m) ...
EXACT_BELOW = 5e-4
#: ... trusting it to within this (m): larger than its error near the surface.
GRID_MARGIN = 5e-4


@dataclass(frozen=True)
class Penetration:
    """The deepest penetration of a hand posture into an object.

    depth : metres (0 when nothing is inside); an upper bound within ``tol``.
    link : the link whose shape reaches deepest ("" when none).
    point : (3,) the deepest point found, object frame (None when none).
    """

    depth: float
    link: str = ""
    point: np.ndarray | None = None

    @property
    def depth_mm(self) -> float:
        return 1000.0 * self.depth


def _capsule_sd(local: np.ndarray, p0: np.ndarray, p1: np.ndarray, r: float) -> np.ndarray:
    axis = p1 - p0
    t = np.clip(((local - p0) @ axis) / max(float(axis @ axis), 1e-18), 0.0, 1.0)
    return np.linalg.norm(local - (p0 + t[:, None] * axis), axis=1) - r


def _box_sd(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def _shapes(hand: Hand, link_poses: np.ndarray):
    """(link name, world_from_shape (4, 4), lo (3,), hi (3,), local signed distance)."""
    for cap in hand.capsules:
        t = link_poses[hand.link_index(cap.link)]
        p0, p1, r = np.asarray(cap.p0, float), np.asarray(cap.p1, float), float(cap.radius)
        lo, hi = np.minimum(p0, p1) - r, np.maximum(p0, p1) + r
        yield cap.link, t, lo, hi, (lambda x, p0=p0, p1=p1, r=r: _capsule_sd(x, p0, p1, r))
    for box in hand.boxes:
        t = link_poses[hand.link_index(box.link)] @ box.link_from_shape
        half = 0.5 * np.asarray(box.size, float)
        yield box.link, t, -half, half, (lambda x, half=half: _box_sd(x, half))


def shape_depth(obj, world_from_shape, lo, hi, local_sd, tol: float = TOLERANCE):
    """(depth, deepest point) of one shape, by branch and bound (module docstring)."""
    rot, trans = world_from_shape[:3, :3], world_from_shape[:3, 3]
    centres = ((lo + hi) / 2)[None, :]
    half = (hi - lo) / 2
    best, where = 0.0, None
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    while len(centres):
        rho = float(np.linalg.norm(half))
        inside_shape = local_sd(centres)
        keep = inside_shape <= rho
        centres, inside_shape = centres[keep], inside_shape[keep]
        if not len(centres):
            break
        world = centres @ rot.T + trans
        if rho > EXACT_BELOW:  # screen with the grid, widened by its error bound
            depth = -np.asarray(obj.signed_distance(world), dtype=float) + GRID_MARGIN
        else:
            depth = -np.asarray(obj.signed_distance(world, exact=True), dtype=float)
            attained = inside_shape <= 0.0
            if attained.any():
                i = int(np.argmax(np.where(attained, depth, -np.inf)))
                if depth[i] > best:
                    best, where = float(depth[i]), world[i]
        promising = depth + rho > best + tol
        if rho < tol or not promising.any():
            break
        centres = centres[promising]
        half = half / 2
        centres = (centres[:, None, :] + signs[None, :, :] * half).reshape(-1, 3)
    if where is None:
        return 0.0, None
    return best + tol, where


def penetration(
    hand: Hand, obj, q: np.ndarray, object_from_palm: np.ndarray, tol: float = TOLERANCE
) -> Penetration:
    """The deepest penetration of ``hand`` at posture ``q`` (15,) and palm pose
    ``object_from_palm`` (4, 4) into ``obj`` (exact signed distance; module docstring)."""
    poses = hand.link_poses(q, object_from_palm)
    worst = Penetration(0.0)
    for link, t, lo, hi, local_sd in _shapes(hand, poses):
        # skip shapes whose bounding sphere is clear of the object (most of them)
        centre = t[:3, :3] @ ((lo + hi) / 2) + t[:3, 3]
        radius = float(np.linalg.norm(hi - lo)) / 2
        if float(obj.signed_distance(centre[None])[0]) > radius + GRID_MARGIN:
            continue
        depth, point = shape_depth(obj, t, lo, hi, local_sd, tol)
        if depth > worst.depth:
            worst = Penetration(depth, link, point)
    return worst
