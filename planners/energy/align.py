"""Inference stage 3 (§3.3.3): voxel grids of the candidate contacts and greedy lower
bounds of w_feat E_feat + w_stab E_stab + w_pose E_pose over anchors × rotations ×
prior poses; the best alignments go on to the θ solve.

The functions read the planner's hyper-parameters from ``planner`` (an
:class:`~planners.energy.planner.EnergyPlanner`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.energy.model import GROUP_FINGERS, GROUP_OPPOSED, PARTS, rot_z
from planners.energy.terms import feature_cost


@dataclass
class _Candidate:
    bound: float
    part: int
    anchor: np.ndarray
    pose: int
    psi: float
    targets: np.ndarray  # (7, 3)
    assigned: np.ndarray  # (7,) bool
    sample: np.ndarray  # (7,) sample index or -1


def voxel_grids(planner: Any, obj, pts: np.ndarray, cost: np.ndarray, cand: list[np.ndarray]):
    """Per-part voxel grids of the best candidate cost (1-voxel dilation) and the
    signed distance at the voxel centres."""
    lo = pts.min(axis=0) - 0.15
    hi = pts.max(axis=0) + 0.15
    shape = np.ceil((hi - lo) / planner.voxel).astype(int) + 1
    n_vox = int(np.prod(shape))
    best = np.full((len(PARTS), n_vox), np.inf)
    arg = np.full((len(PARTS), n_vox), -1, dtype=np.int64)
    r = max(0, int(np.ceil(planner.reach / planner.voxel - 0.5)))
    offs = np.stack(np.meshgrid(*[np.arange(-r, r + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    offs = offs[np.linalg.norm(offs, axis=1) <= r + 0.5]
    for p, idx in enumerate(cand):
        if len(idx) == 0:
            continue
        v = np.floor((pts[idx] - lo) / planner.voxel).astype(int)
        for o in offs:
            w = np.clip(v + o, 0, shape - 1)
            flat = np.ravel_multi_index(w.T, shape)
            c = cost[p, idx]
            order = np.argsort(-c)  # write the best last
            better = c[order] < best[p, flat[order]]
            best[p, flat[order][better]] = c[order][better]
            arg[p, flat[order][better]] = idx[order][better]
    centres = lo + (np.indices(shape).reshape(3, -1).T + 0.5) * planner.voxel
    sd = obj.signed_distance(centres)
    return lo, shape, best, arg, sd


@dataclass(frozen=True)
class _Context:
    """What every anchor's alignment reads: grids, weights, rotations, sample tables."""

    planner: Any
    psis: np.ndarray  # (R,) rotations about the up axis
    c_r: np.ndarray  # (R, 1) cos ψ, float32
    s_r: np.ndarray  # (R, 1) sin ψ
    ms_r: np.ndarray  # (R, 1) −sin ψ
    lo: tuple[float, float, float]
    n: tuple[int, int, int]  # grid shape
    arg: np.ndarray  # (7, n_vox) best candidate sample per voxel, -1 if none
    sd: np.ndarray  # (n_vox,) signed distance at the voxel centres
    u_cost: np.ndarray  # (7,) w_feat E_feat of an unassigned part
    fcost: np.ndarray  # (7, n_samples) float32 feature costs
    cos_samples: np.ndarray  # (n_samples, n_samples) cosines of the inward normals
    ga: np.ndarray  # GROUP_FINGERS part indices
    gb: np.ndarray  # GROUP_OPPOSED part indices
    pen_w: float  # weight of the squared penetration depth
    keep_per: int  # alignments kept per anchor


def _context(planner: Any, grids, nrm, cost, unassigned, n_anchors: int) -> _Context:
    lo, shape, _, arg, sd = grids
    psis = 2 * np.pi * np.arange(planner.n_rotations) / planner.n_rotations
    rz = rot_z(psis).astype(np.float32)  # (R, 3, 3)
    nrm32 = np.asarray(nrm, np.float32)
    return _Context(
        planner=planner,
        psis=psis,
        # Rotations about the up axis act on x and y only: cos ψ, sin ψ, −sin ψ (R,).
        c_r=rz[:, 0, 0, None],
        s_r=rz[:, 1, 0, None],
        ms_r=rz[:, 0, 1, None],
        lo=tuple(float(c) for c in lo),
        n=tuple(int(c) for c in shape),
        arg=arg,
        sd=sd,
        u_cost=planner.w_feat * feature_cost(unassigned),
        fcost=cost.astype(np.float32),
        # Cosines between the inward normals of every pair of samples ((−a)·(−b) = a·b),
        # read per alignment instead of gathering normals and contracting each time.
        cos_samples=np.einsum("ai,bi->ab", nrm32, nrm32),
        ga=np.array([PARTS.index(p) for p in GROUP_FINGERS]),
        gb=np.array([PARTS.index(p) for p in GROUP_OPPOSED]),
        pen_w=planner.w_dist / planner.dist_unit**2,
        keep_per=max(2, int(np.ceil(2 * planner.n_refine / max(1, n_anchors)))),
    )


def greedy_alignments(planner: Any, rng, kp_canon, e_pose, grids, pts, nrm, cost, cand, unassigned):
    """Greedy lower bounds for anchors × rotations × poses; the best candidates.

    For every alignment, parts are assigned one at a time, each time the part and
    contact (the best candidate in the part's aligned voxel) that least increase
    w_feat E_feat + w_stab E_stab (E_stab estimated from the candidates' inward
    normals); assignment stops when every remaining choice increases the energy.
    ``cost`` (7, n) are the samples' feature costs −log V, ``cand`` each part's
    candidate samples. Returns the candidates sorted by bound and the number of
    anchors tried.
    """
    anchors = [(p, int(i)) for p, idx in enumerate(cand) for i in idx]
    if len(anchors) > planner.n_anchors:
        pick = rng.choice(len(anchors), size=planner.n_anchors, replace=False)
        anchors = [anchors[i] for i in sorted(pick)]
    ctx = _context(planner, grids, nrm, cost, unassigned, len(anchors))
    out: list[_Candidate] = []
    n_sub = min(planner.n_poses_per_anchor, len(kp_canon))
    for p, s in anchors:
        sub = np.sort(rng.choice(len(kp_canon), size=n_sub, replace=False))
        x, flat, samp = _aligned_samples(ctx, kp_canon, sub, p, pts[s])
        samp[..., p] = s
        assigned, c_ass, cos_ab = _greedy_assign(ctx, samp, p)
        stab = (cos_ab * assigned[..., ctx.ga, None] * assigned[..., None, ctx.gb]).sum((-1, -2))
        depth = np.maximum(0.0, -ctx.sd[flat] - planner.contact_tol)
        bound = (
            np.where(assigned, c_ass, ctx.u_cost).sum(-1)
            + planner.w_stab * stab
            + planner.w_pose * e_pose[sub, None]
            + ctx.pen_w * (depth**2).sum(-1)
        )
        out.extend(_best_of_anchor(ctx, bound, assigned, samp, x, pts, p, s, sub))
    out.sort(key=lambda c: c.bound)
    return out, len(anchors)


def _aligned_samples(ctx: _Context, kp_canon, sub, p: int, anchor_point):
    """The parts of the poses ``sub`` with part ``p`` on ``anchor_point``, turned by
    every ψ: positions x (n, R, 7, 3) float32, flat voxel indices (n, R, 7) and the
    best candidate sample in each part's voxel (-1 outside the grid or none)."""
    rel = (kp_canon[sub] - kp_canon[sub, p : p + 1, :]).astype(np.float32)  # (n, 7, 3)
    anchor = anchor_point.astype(np.float32)
    n_sub, n_rot = len(sub), len(ctx.psis)
    x = np.empty((n_sub, n_rot, len(PARTS), 3), np.float32)  # (n, R, 7, 3)
    rx, ry = rel[:, None, :, 0], rel[:, None, :, 1]
    x[..., 0] = ctx.c_r * rx + ctx.ms_r * ry
    x[..., 1] = ctx.s_r * rx + ctx.c_r * ry
    x[..., 2] = rel[:, None, :, 2]
    x += anchor
    # Voxel of every aligned part; the up component does not depend on ψ.
    voxel = ctx.planner.voxel
    lo_x, lo_y, lo_z = ctx.lo
    nx, ny, nz = ctx.n
    vx = np.floor((x[..., 0].astype(float) - lo_x) / voxel).astype(np.int64)
    vy = np.floor((x[..., 1].astype(float) - lo_y) / voxel).astype(np.int64)
    vz = np.floor((x[:, 0, :, 2].astype(float) - lo_z) / voxel).astype(np.int64)
    inside = ((vx >= 0) & (vx < nx)) & ((vy >= 0) & (vy < ny))
    inside &= ((vz >= 0) & (vz < nz))[:, None, :]
    flat = (
        np.clip(vx, 0, nx - 1) * (ny * nz)
        + np.clip(vy, 0, ny - 1) * nz
        + np.clip(vz, 0, nz - 1)[:, None, :]
    )  # (n, R, 7)
    samp = np.where(inside, ctx.arg[np.arange(len(PARTS)), flat], -1)
    return x, flat, samp


def _greedy_assign(ctx: _Context, samp: np.ndarray, p: int):
    """Greedy assignment of every alignment (anchor part ``p`` assigned): the assigned
    mask (n, R, 7), the assigned parts' w_feat E_feat (inf where no candidate) and the
    normal cosines (n, R, 4, 3) between the two groups' candidates."""
    w_feat, w_stab = ctx.planner.w_feat, ctx.planner.w_stab
    ga, gb = ctx.ga, ctx.gb
    parts = np.arange(len(PARTS))
    has = samp >= 0
    samp0 = np.maximum(samp, 0)
    c_ass = np.where(has, w_feat * ctx.fcost[parts, samp0], np.inf)
    cos_ab = ctx.cos_samples[samp0[..., ga, None], samp0[..., None, gb]]  # (n, R, 4, 3)
    assigned = np.zeros(samp.shape, dtype=bool)
    assigned[..., p] = True
    delta = c_ass - ctx.u_cost
    # Greedy assignment over the alignments still assigning: an alignment
    # whose best addition does not lower the energy keeps its assignment in
    # every later round, so it leaves the working set.
    n_all = samp.shape[0] * samp.shape[1]
    asg_all = assigned.reshape(n_all, len(PARTS))
    act = np.arange(n_all)
    d_act = delta.reshape(n_all, len(PARTS))
    c_act = cos_ab.reshape(n_all, len(ga), len(gb))
    blocked = ~has.reshape(n_all, len(PARTS))
    asg = asg_all
    for _ in range(len(PARTS) - 1):
        m = d_act.copy()
        # E_stab increments: Σ_b cos(a, b) over the assigned b of the other
        # group, and Σ_a cos(a, b) over the assigned a; the sums written out
        # in order (numpy's reduction over these 3- and 4-long axes costs
        # several times the arithmetic, for the same result).
        af = asg.astype(np.float32)
        to_a = c_act[:, :, 0] * af[:, None, gb[0]]
        for k in range(1, len(gb)):
            to_a = to_a + c_act[:, :, k] * af[:, None, gb[k]]
        to_b = c_act[:, 0, :] * af[:, ga[0], None]
        for k in range(1, len(ga)):
            to_b = to_b + c_act[:, k, :] * af[:, ga[k], None]
        m[:, ga] += w_stab * to_a
        m[:, gb] += w_stab * to_b
        m = np.where(asg | blocked, np.inf, m)
        j = np.argmin(m, axis=-1)
        do = m[np.arange(len(m)), j] < 0
        if not do.any():
            break
        act, j = act[do], j[do]
        asg_all[act, j] = True
        d_act, c_act, blocked = d_act[do], c_act[do], blocked[do]
        asg = asg_all[act]
    return assigned, c_ass, cos_ab


def _best_of_anchor(ctx: _Context, bound, assigned, samp, x, pts, p: int, s: int, sub):
    """The ``keep_per`` alignments of one anchor with the lowest bounds, as candidates."""
    n_rot = len(ctx.psis)
    flat_b = bound.reshape(-1)
    k = min(ctx.keep_per, len(flat_b))
    top = np.argpartition(flat_b, k - 1)[:k]
    out = []
    for t in top[np.argsort(flat_b[top], kind="stable")]:
        i, r = divmod(int(t), n_rot)
        a = assigned[i, r]
        sm = np.where(a, samp[i, r], -1)
        targets = np.where(a[:, None], pts[np.maximum(sm, 0)], x[i, r])
        out.append(
            _Candidate(float(flat_b[t]), p, pts[s], int(sub[i]), float(ctx.psis[r]), targets, a, sm)
        )
    return out
