"""Inference stage 4: θ (wrist and joints) of an alignment by damped Gauss–Newton on
w_dist E_dist + w_pose E_pose, with a hinge residual keeping the hand out of the object.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from handsim.collision import sphere_centres, sphere_set, surface_offsets
from handsim.hand import KEYPOINT_NAMES

#: Weight of the non-penetration residual in the θ solve, relative to w_dist.
CLEARANCE_WEIGHT = 10.0


def skew(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


class _Residuals:
    """The residuals of one θ solve and their Jacobian: key parts to their targets
    (w_dist), the pose prior of cluster ``label`` and its symmetry terms (w_pose), and
    the depth of every penetrating sphere of the hand (CLEARANCE_WEIGHT w_dist)."""

    def __init__(self, planner: Any, hand, obj, prior, label, targets, assigned):
        nj = hand.n_dof
        self.hand, self.obj, self.prior, self.targets = hand, obj, prior, targets
        self.nj = nj
        self.mu, self.sig = prior.mu[label, :nj], prior.sigma[label, :nj]
        self.sym = prior.sym
        self.sw_d = np.sqrt(planner.w_dist) / planner.dist_unit
        self.sw_p = np.sqrt(planner.w_pose)
        self.sw_c = np.sqrt(CLEARANCE_WEIGHT * planner.w_dist) / planner.dist_unit
        self.sset = sphere_set(hand)
        self.keypoint_frames = np.array([hand.link_index(k) for k in KEYPOINT_NAMES])
        self.a_idx = np.flatnonzero(assigned)
        self.n_var = nj + 6
        self.eye3 = np.eye(3)
        self.sym_rows = np.arange(len(self.sym))
        # The prior rows of the Jacobian do not depend on θ: built once per solve.
        self.jp = np.zeros((nj, self.n_var))
        self.jp[:, :nj] = np.diag(self.sw_p / self.sig)

    def evaluate(self, q, t):
        """Residuals at (q, t) and what their Jacobian needs (one forward pass and
        one signed-distance query of the sphere centres)."""
        hand, prior, sym, a_idx = self.hand, self.prior, self.sym, self.a_idx
        poses = hand.link_poses(q, t)
        kp = poses[self.keypoint_frames, :3, 3]
        r_d = (self.sw_d * (kp[a_idx] - self.targets[a_idx])).reshape(-1)
        r_p = self.sw_p * (q - self.mu) / self.sig
        dsym = q[sym[:, 0]] - q[sym[:, 1]]
        r_s = self.sw_p * (np.abs(dsym) - prior.sym_mu) / prior.sym_sigma
        centres = sphere_centres(hand, poses)
        sd = self.obj.signed_distance(centres)
        gap = sd - self.sset.radius
        pen = np.flatnonzero(gap < 0)
        r_c = self.sw_c * (-gap[pen])
        r = np.concatenate([r_d, r_p, r_s, r_c])
        return r, (t, poses, kp, dsym, centres, pen)

    def jacobian(self, state):
        t, poses, kp, dsym, centres, pen = state
        hand, sym, a_idx = self.hand, self.sym, self.a_idx
        nj, n_var, eye3 = self.nj, self.n_var, self.eye3
        jd = np.zeros((len(a_idx), 3, n_var))
        if len(a_idx):
            jk = hand.jacobian_at(poses, self.keypoint_frames[a_idx], kp[a_idx])
            jd[:, :, :nj] = jk[:, :3]
            jd[:, :, nj : nj + 3] = -skew(kp[a_idx] - t[:3, 3])
            jd[:, :, nj + 3 :] = eye3
        jd = self.sw_d * jd.reshape(-1, n_var)
        js = np.zeros((len(sym), n_var))
        sgn = np.sign(dsym)
        js[self.sym_rows, sym[:, 0]] = self.sw_p * sgn / self.prior.sym_sigma
        js[self.sym_rows, sym[:, 1]] -= self.sw_p * sgn / self.prior.sym_sigma
        jc = np.zeros((len(pen), n_var))
        if len(pen):
            # Surface normals only where a sphere penetrates (the other rows of
            # surface_offsets would be discarded).
            offs, sd = surface_offsets(self.obj, centres[pen])
            nrm = -offs / np.where(np.abs(sd) > 1e-12, sd, 1e-12)[:, None]
            jl = hand.jacobian_at(poses, self.sset.link[pen], centres[pen])
            jfull = np.zeros((len(pen), 3, n_var))
            jfull[:, :, :nj] = jl[:, :3]
            jfull[:, :, nj : nj + 3] = -skew(centres[pen] - t[:3, 3])
            jfull[:, :, nj + 3 :] = eye3
            jc = -self.sw_c * np.einsum("ni,niv->nv", nrm, jfull)
        return np.vstack([jd, self.jp, js, jc])


def solve_theta(planner: Any, hand, obj, prior, q0, t0, label, targets, assigned):
    """Damped Gauss–Newton on w_dist E_dist + w_pose E_pose (cluster ``label``),
    wrist (rotation, translation) and joints, until the energy stops decreasing.
    Penetrating spheres of the hand add a hinge residual (weight w_dist).
    Returns q (15,), world_from_palm (4, 4) and the final sum of squared residuals."""
    res = _Residuals(planner, hand, obj, prior, label, targets, assigned)
    nj, n_var = res.nj, res.n_var
    lower, upper = hand.lower, hand.upper
    tiny = 1e-9 * np.eye(n_var)
    q, t = q0.copy(), t0.copy()
    r, state = res.evaluate(q, t)
    jac = res.jacobian(state)
    e = float(r @ r)
    lam = 1e-3
    for _ in range(planner.solve_iters):
        h = jac.T @ jac
        g = jac.T @ r
        damp = np.diag(np.diag(h)) + tiny
        improved = False
        for _ in range(6):
            step = -np.linalg.solve(h + lam * damp, g)
            q_new = np.clip(q + step[:nj], lower, upper)
            t_new = t.copy()
            t_new[:3, :3] = Rotation.from_rotvec(step[nj : nj + 3]).as_matrix() @ t[:3, :3]
            t_new[:3, 3] = t[:3, 3] + step[nj + 3 :]
            r_new, state_new = res.evaluate(q_new, t_new)
            e_new = float(r_new @ r_new)
            if e_new < e:
                improved = True
                break
            lam *= 10
        if not improved:
            break
        rel = (e - e_new) / max(e, 1e-12)
        q, t = q_new, t_new
        lam = max(lam / 10, 1e-7)
        # The accepted trial point was just evaluated: reuse it.
        r, e = r_new, e_new
        jac = res.jacobian(state_new)
        if rel < 1e-4:
            break
    return q, t, e
