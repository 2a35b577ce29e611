"""The energy terms of eqs. (2)-(6) and the hand skeleton E_isect reads."""

from __future__ import annotations

import numpy as np

from planners import features as feat
from planners.energy.model import GROUP_FINGERS, GROUP_OPPOSED, PARTS, V_FLOOR

UP = feat.UP


def feature_cost(v) -> np.ndarray:
    """−log V with the lower bound V ≥ 0.1 (eq. 3)."""
    return -np.log(np.maximum(np.asarray(v, dtype=float), V_FLOOR))


def e_dist(
    keypoints: np.ndarray,
    targets: np.ndarray,
    assigned: np.ndarray,
    unit: float = 0.01,
    ground: np.ndarray | None = None,
    ground_height: float = 0.0,
) -> float:
    """Eq. (2): Σ over assigned parts of ‖T p_θ − m_p‖² in units of ``unit`` (m);
    parts on the ground (mask ``ground``) by their height above ``ground_height``."""
    a = np.asarray(keypoints, float)
    d = a - np.asarray(targets, float)
    e = float((np.einsum("ij,ij->i", d, d)[np.asarray(assigned, bool)]).sum())
    if ground is not None and np.any(ground):
        h = a[np.asarray(ground, bool)] @ UP - ground_height
        e += float((h**2).sum())
    return e / unit**2


def e_feat(v_assigned: np.ndarray, assigned: np.ndarray, unassigned_v: np.ndarray) -> float:
    """Eq. (3): −log V_p(m_p) for assigned parts, −log V_p(unassigned) otherwise."""
    assigned = np.asarray(assigned, bool)
    c = np.where(assigned, feature_cost(v_assigned), feature_cost(unassigned_v))
    return float(c.sum())


def force_directions(
    keypoints: np.ndarray, targets: np.ndarray, inward_normals: np.ndarray, blend: float = 2e-3
) -> np.ndarray:
    """Force vectors of eq. (5): a_p → b_p, plus ``blend`` (m) of the inward normal at
    b_p so that a part sitting on its contact pushes along the normal."""
    return (
        np.asarray(targets, float)
        - np.asarray(keypoints, float)
        + blend * np.asarray(inward_normals, float)
    )


def e_stab(forces: np.ndarray, assigned: np.ndarray) -> float:
    """Eq. (5) over the two groups: Σ cos(f_p, f_q), p in GROUP_FINGERS, q in GROUP_OPPOSED
    (both assigned). An antipodal pair gives −1."""
    f = np.asarray(forces, float)
    assigned = np.asarray(assigned, bool)
    a = [PARTS.index(p) for p in GROUP_FINGERS if assigned[PARTS.index(p)]]
    b = [PARTS.index(p) for p in GROUP_OPPOSED if assigned[PARTS.index(p)]]
    if not a or not b:
        return 0.0
    fa = f[a] / np.maximum(np.linalg.norm(f[a], axis=1, keepdims=True), 1e-12)
    fb = f[b] / np.maximum(np.linalg.norm(f[b], axis=1, keepdims=True), 1e-12)
    return float((fa @ fb.T).sum())


def e_isect(mesh, bones: np.ndarray, contacts: np.ndarray, ignore_radius: float = 0.01) -> float:
    """Eq. (6): Σ over bones (B, 2, 3) of the largest |normal · direction| over the
    bone's crossings of the surface, ignoring crossings within ``ignore_radius`` of an
    assigned contact (k, 3)."""
    bones = np.asarray(bones, float).reshape(-1, 2, 3)
    d = bones[:, 1] - bones[:, 0]
    length = np.linalg.norm(d, axis=1)
    ok = length > 1e-9
    if not ok.any():
        return 0.0
    u = d[ok] / length[ok, None]
    origins = bones[ok, 0]
    locs, ray, tri = mesh.ray.intersects_location(origins, u, multiple_hits=True)
    if len(ray) == 0:
        return 0.0
    t = np.einsum("ij,ij->i", locs - origins[ray], u[ray])
    keep = (t >= 0) & (t <= length[ok][ray])
    contacts = np.asarray(contacts, float).reshape(-1, 3)
    if len(contacts):
        near = np.linalg.norm(locs[:, None, :] - contacts[None], axis=2).min(axis=1)
        keep &= near > ignore_radius
    if not keep.any():
        return 0.0
    pen = np.abs(np.einsum("ij,ij->i", mesh.face_normals[tri[keep]], u[ray[keep]]))
    best = np.zeros(len(u))
    np.maximum.at(best, ray[keep], pen)
    return float(best.sum())


def bones_of(hand, link_poses: np.ndarray) -> np.ndarray:
    """(B, 2, 3) world segments of the hand's phalanx capsules (the skeleton)."""
    out = []
    for cap in hand.capsules:
        t = link_poses[hand.link_index(cap.link)]
        out.append([t[:3, :3] @ cap.p0 + t[:3, 3], t[:3, :3] @ cap.p1 + t[:3, 3]])
    return np.array(out)
