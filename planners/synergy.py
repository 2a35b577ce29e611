"""SynGrasp-style synergy planner: pre-grasp, contact, force closure.

Works in the k-dimensional postural-synergy subspace (q = q̄ + S z), as seed 001
does (its §4.4), in three recorded stages:

1. **Pre-grasp.** Candidate wrist poses are sampled around the object — palm facing a
   surface sample at a stand-off, across the smallest dimension for prolate and
   oblate objects (seed 003), wrapped around the longest axis for elongated round
   ones (a can), and rotations uniform on SO(3) that straddle objects at least 45 mm
   wide (the open hand's grasp centre on the long axis, backed off along the palm
   normal until clear) — with the hand pre-shaped open through the synergies. Each is
   scored with GraspIt!'s contact energy
       Q0 = Σ_i ( (‖d_i‖ / d_0)^α + 1 − n̂_iᵀ d_i / ‖d_i‖ )
   over the fingertip pads and the two palm keypoints (d_i from keypoint i to its
   closest object point, n̂_i the outward pad normal, d_0 = 1 cm). The best
   candidates are optimised jointly over the wrist pose and z (scipy Powell) with
   every link kept at least ``pregrasp_clearance`` from the object, so the pre-grasp
   has no contact and no collision.
2. **Contact.** The hand approaches along the palm normal until the first contact,
   then closes along the first synergy (−z1 closes the hand) with SGcloseHand's
   adaptive behaviour (planners.closing): a finger whose link touches stops those
   joints while its distal joints keep closing. Success needs ≥ 3 contacts with the
   thumb opposing another finger. Q1 = ‖q − q_ref‖ (rad), the deviation of the final
   joints from the synergy reference the motors command.
3. **Force closure.** The grasp is scored with handsim.quality (ε on the L1 wrench
   space, GWS volume = Q2, …) and refined locally: perturbed pre-grasps (wrist and z)
   are re-executed and kept when ε (then volume) improves, so the returned ε is never
   worse than the contact stage's. Grasps are ranked by ε, then volume.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import ClassVar

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from handsim.collision import batch_min_clearance, surface_offsets
from handsim.config import DEFAULT_MU
from handsim.grasp import Grasp, PlanResult, StageRecord
from planners.base import check_n_grasps
from planners.closing import ClosingPlanner, min_clearance, object_frame, size_reason
from planners.params import CONTACT_MODEL, MU, Float, Int, K, Positive, Rule

log = logging.getLogger(__name__)

#: Distance scale d_0 of the Q0 distance term (m).
Q0_DISTANCE_SCALE = 0.01


def shape_class(extents: np.ndarray) -> str:
    """prolate / oblate / round from the principal extents (largest first)."""
    a, b, c = extents
    if a > 1.6 * b:
        return "prolate"
    if b > 1.6 * c:
        return "oblate"
    return "round"


def axis_candidate_count(
    extents: np.ndarray, n_candidates: int, wrap_elongation: float = 1.2
) -> int:
    """How many of ``n_candidates`` pre-grasps are placed from the principal axes: a
    third for prolate, oblate and elongated round objects (longest extent at least
    ``wrap_elongation`` times the second), none for balls and cubes."""
    if shape_class(extents) == "round" and extents[0] < wrap_elongation * extents[1]:
        return 0
    return n_candidates // 3


def _frame(z_axis: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    z = z_axis / np.linalg.norm(z_axis)
    x = x_hint - (x_hint @ z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0, 0]) if abs(z[0]) < 0.9 else np.cross(z, [0, 1.0, 0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class SynergyPlanner(ClosingPlanner):
    """SynGrasp-style three-stage planner in the synergy subspace.

    Parameters
    ----------
    k : number of synergy inputs (1 to 15).
    basis : "santello" or a path to a saved basis.
    n_candidates : wrist poses sampled in the pre-grasp stage.
    n_optimise : best candidates optimised (scipy) and executed, at most.
    alpha : exponent of the Q0 distance term.
    standoff : palm stand-off of the sampled candidates (m).
    pregrasp_clearance : minimum link clearance of the pre-grasp (m).
    refine_iters : local refinement trials per grasp in the force-closure stage.
    mu, contact_model : friction coefficient and contact model ("hard" or "soft") the
        grasps are scored with (and simulated with, downstream).
    optimise_evals : function evaluations per pre-grasp optimisation.
    wrap_elongation : a round object gets side-wrap candidates around its longest axis
        when that axis is at least this many times its second extent (a can, a pear;
        not a ball or a cube, whose longest principal axis is arbitrary).
    straddle_min_width : objects at least this wide (second principal extent, m) get
        ``straddle_share`` of their candidates straddling them (the open hand's grasp
        centre on the long axis, random orientation, backed off until clear);
        narrower ones (a golf ball, dice, cutlery, markers) fill too little of the
        hand and get a quarter of random orientations with the palm centre on a ray
        from the object's centre instead.
    straddle_share : that share of the candidates.
    oblique_share, oblique_deg : that share of the wraps around a long axis lay the
        axis obliquely across the palm, at an angle drawn uniformly from
        ``oblique_deg`` (deg) from the knuckle line, running from the index side
        toward the hypothenar (as a human power grasp holds a can); the others lay it
        along the knuckles.
    """

    name = "synergy"
    rules: ClassVar[dict[str, Rule]] = {
        "k": K,
        "basis": Rule("str"),
        "n_candidates": Int(1),
        "n_optimise": Int(1),
        "alpha": Positive(),
        "standoff": Float(0.0, unit="m"),
        "pregrasp_clearance": Float(0.0, unit="m"),
        "refine_iters": Int(0),
        "mu": MU,
        "contact_model": CONTACT_MODEL,
        "optimise_evals": Int(1),
        "wrap_elongation": Float(1.0),
        "straddle_min_width": Float(0.0, unit="m"),
        "straddle_share": Float(0.0, 1.0),
        "oblique_share": Float(0.0, 1.0),
        "oblique_deg": Rule("range", 0.0, 90.0, unit="deg"),
    }

    def __init__(
        self,
        *,
        k: int = 4,
        basis: str = "santello",
        n_candidates: int = 96,
        n_optimise: int = 12,
        alpha: float = 1.0,
        standoff: float = 0.03,
        pregrasp_clearance: float = 0.005,
        refine_iters: int = 4,
        mu: float = DEFAULT_MU,
        contact_model: str = "hard",
        optimise_evals: int = 150,
        wrap_elongation: float = 1.2,
        straddle_min_width: float = 0.045,
        straddle_share: float = 0.375,
        oblique_share: float = 0.0,
        oblique_deg: tuple[float, float] = (30.0, 60.0),
    ):
        self.k = k
        self.basis = basis
        self.n_candidates = n_candidates
        self.n_optimise = n_optimise
        self.alpha = alpha
        self.standoff = standoff
        self.pregrasp_clearance = pregrasp_clearance
        self.refine_iters = refine_iters
        self.mu = mu
        self.contact_model = contact_model
        self.optimise_evals = optimise_evals
        self.wrap_elongation = wrap_elongation
        self.straddle_min_width = straddle_min_width
        self.straddle_share = straddle_share
        self.oblique_share = oblique_share
        self.oblique_deg = tuple(oblique_deg)

    # ------------------------------------------------------------------ stage 1
    def _candidates(self, hand, obj, rng: np.random.Generator, q_open: np.ndarray):
        """(N, 4, 4) pre-grasp wrist poses and the shape class: surface-facing, axis and
        (narrow objects) random poses with the palm centre ``standoff`` off the surface,
        then (objects at least ``straddle_min_width`` wide) straddling ones."""
        pos, _ = hand.keypoints(q_open)
        palm_centre = pos[hand.keypoint_names.index("palm_centre")]
        axes, extents = object_frame(obj)
        kind = shape_class(extents)
        n = self.n_candidates
        n_axis = axis_candidate_count(extents, n, self.wrap_elongation)
        straddle = extents[1] >= self.straddle_min_width
        n_random = int(n * self.straddle_share) if straddle else n // 4
        n_surface = n - n_axis - n_random
        poses = []
        pts, nrm = obj.sample_surface(max(n_surface, 1), seed=int(rng.integers(2**31)))
        for p, nn in zip(pts[:n_surface], nrm[:n_surface], strict=False):
            hint = rng.normal(size=3)
            poses.append((p, nn, hint))
        for _ in range(n_axis):
            theta = rng.uniform(0, 2 * np.pi)
            if kind != "oblate":  # prolate or round: wrap around the longest axis
                u = np.cos(theta) * axes[:, 1] + np.sin(theta) * axes[:, 2]
                a = axes[:, 0] * rng.choice([-1.0, 1.0])  # knuckles along the long axis
                phi = 0.0
                if rng.random() < self.oblique_share:  # the axis across the palm
                    phi = -np.radians(rng.uniform(*self.oblique_deg))
                hint = np.cos(phi) * a - np.sin(phi) * np.cross(u, a)
                centre = axes[:, 0] * rng.uniform(-0.3, 0.3) * extents[0]
            else:  # oblate: palm at the rim, fingers across the thickness
                u = np.cos(theta) * axes[:, 0] + np.sin(theta) * axes[:, 1]
                hint = np.cross(axes[:, 2] * rng.choice([-1.0, 1.0]), u)
                centre = np.zeros(3)
            surface = self._ray_surface(obj, centre, u)
            poses.append((surface, u, hint))
        if not straddle:  # random orientations, palm centre off the surface on a ray
            rots = Rotation.random(n_random, random_state=rng).as_matrix() if n_random else []
            for r in rots:
                u = r[:, 2]
                poses.append((self._ray_surface(obj, np.zeros(3), u), u, r[:, 0]))
        out = np.tile(np.eye(4), (len(poses), 1, 1))
        for i, (p, nn, hint) in enumerate(poses):
            rot = _frame(np.asarray(nn, float), np.asarray(hint, float))
            out[i, :3, :3] = rot
            # the palm centre keypoint lands at p + n * standoff
            out[i, :3, 3] = p + nn * self.standoff - rot @ palm_centre
        if straddle:
            straddling = self._straddling_candidates(
                hand, obj, rng, q_open, axes, extents, n_random
            )
            out = np.concatenate([out, straddling])
        return out, kind

    def _straddling_candidates(self, hand, obj, rng, q_open, axes, extents, n: int):
        """(n, 4, 4) wrist poses of random orientation (uniform on SO(3)) with the open
        hand's grasp centre — midway between the thumb tip and the mean finger tip — on
        the object's long axis, moved back along the palm normal until clear: the hand
        straddles the object, which gives power grasps the surface-facing poses miss
        (a can taken from its end, fingers along the side)."""
        pos, _ = hand.keypoints(q_open)
        names = hand.keypoint_names
        fingers = [names.index(f"{f}_tip") for f in ("index", "middle", "ring", "little")]
        grasp_centre = 0.5 * (pos[names.index("thumb_tip")] + pos[fingers].mean(axis=0))
        out = np.tile(np.eye(4), (n, 1, 1))
        if n == 0:
            return out
        out[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
        along = rng.uniform(-0.25, 0.25, size=n) * extents[0]
        out[:, :3, 3] = along[:, None] * axes[:, 0] - out[:, :3, :3] @ grasp_centre
        return self._retreat(hand, obj, q_open, out)

    def _retreat(self, hand, obj, q_open, poses, iters: int = 12):
        """Poses moved back along their palm normals (palm frame +z) until the open hand
        clears the object by ``pregrasp_clearance``; at most ``iters`` steps, each by the
        missing clearance plus 1 mm (a pose still too close is penalised when scored)."""
        poses = poses.copy()
        q = np.tile(q_open, (len(poses), 1))
        for _ in range(iters):
            clear = batch_min_clearance(hand, obj, hand.link_poses(q, poses))
            short = clear < self.pregrasp_clearance
            if not short.any():
                break
            step = (self.pregrasp_clearance - clear[short]) + 1e-3
            poses[short, :3, 3] += poses[short, :3, 2] * step[:, None]
        return poses

    @staticmethod
    def _ray_surface(obj, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """The outermost surface point along a ray from ``origin`` (march on the SDF)."""
        direction = direction / np.linalg.norm(direction)
        radius = float(np.linalg.norm(np.asarray(obj.mesh.vertices), axis=1).max())
        far = origin + direction * (radius + np.linalg.norm(origin) + 0.01)
        # Walk inward from far away using the signed distance as a safe step.
        p = far
        for _ in range(200):
            d = float(obj.signed_distance(p[None, :])[0])
            if d < 5e-4:
                break
            p = p - direction * d
        return p

    def _q0(self, hand, obj, q: np.ndarray, world_from_palm: np.ndarray) -> np.ndarray:
        """GraspIt!'s contact energy Q0 for a batch (N,) of wrist poses."""
        pos, normals = hand.keypoints(q, world_from_palm)
        offsets, _ = surface_offsets(obj, pos.reshape(-1, 3))
        d = offsets.reshape(pos.shape)
        dist = np.linalg.norm(d, axis=-1)
        cos = np.einsum("...i,...i->...", normals, d) / np.maximum(dist, 1e-12)
        return ((dist / Q0_DISTANCE_SCALE) ** self.alpha + 1.0 - cos).sum(axis=-1)

    def _optimise(self, hand, obj, basis, t0: np.ndarray, z0: np.ndarray):
        """Jointly optimise wrist pose (rotation vector, translation) and z for Q0."""
        k = basis.k
        lo_z = z0 - 1.0
        hi_z = z0 + 1.0
        scale = np.r_[np.full(3, 0.3), np.full(3, 0.02), np.full(k, 0.5)]

        def pose_of(x):
            t = np.eye(4)
            t[:3, :3] = Rotation.from_rotvec(x[:3] * scale[:3]).as_matrix() @ t0[:3, :3]
            t[:3, 3] = t0[:3, 3] + x[3:6] * scale[3:6]
            z = np.clip(z0 + x[6:] * scale[6:], lo_z, hi_z)
            return t, z

        def cost(x):
            t, z = pose_of(x)
            q, _ = basis.to_joints(z)
            c = min_clearance(hand, obj, q, t)
            penalty = 1e4 * max(0.0, self.pregrasp_clearance - c) / Q0_DISTANCE_SCALE
            return float(self._q0(hand, obj, q[None, :], t[None])[0]) + penalty

        res = minimize(
            cost,
            np.zeros(6 + k),
            method="Powell",
            options={"maxfev": self.optimise_evals, "xtol": 1e-3, "ftol": 1e-4},
        )
        t, z = pose_of(res.x)
        q, _ = basis.to_joints(z)
        return t, z, q, float(res.fun)

    # ------------------------------------------------------------------ stages 2+3
    # ------------------------------------------------------------------ plan
    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        """Ranked grasps (best first), with the reason when fewer than ``n_grasps``.

        Long because the three stages read top to bottom as SynGrasp runs them; split,
        they would pass a dozen locals between them."""
        n_grasps = check_n_grasps(n_grasps)
        self.check_params()
        run = self._new_run()
        rng = np.random.default_rng(seed)
        t_start = time.perf_counter()
        too = size_reason(obj)
        if too:
            return PlanResult((), too)

        basis = run.basis
        z_open = basis.to_synergy(hand.pose("open"))
        z_open = basis.to_synergy(basis.to_joints(z_open)[0])
        q_open, _ = basis.to_joints(z_open)

        # Stage 1: sample, score, optimise.
        t1 = time.perf_counter()
        poses, kind = self._candidates(hand, obj, rng, q_open)
        q_batch = np.tile(q_open, (len(poses), 1))
        q0 = self._q0(hand, obj, q_batch, poses)
        clear = batch_min_clearance(hand, obj, hand.link_poses(q_batch, poses))
        q0 = q0 + np.where(clear < self.pregrasp_clearance, 1e3, 0.0)
        order = np.argsort(q0, kind="stable")[: self.n_optimise]
        stage1_time = time.perf_counter() - t1

        grasps: list[Grasp] = []
        reasons: dict[str, int] = {}
        # Keep executing candidates until n_grasps force-closure grasps are found; grasps
        # without force closure fill the list only when candidates run out.
        for idx in order:
            if sum(bool(g.metrics.force_closure) for g in grasps) >= n_grasps:
                break
            ts = time.perf_counter()
            t_pre, z_pre, q_pre, q0_val = self._optimise(hand, obj, basis, poses[idx], z_open)
            if min_clearance(hand, obj, q_pre, t_pre) < self.pregrasp_clearance - 1e-4:
                reasons["pre-grasp optimisation left the hand in contact"] = (
                    reasons.get("pre-grasp optimisation left the hand in contact", 0) + 1
                )
                continue
            pre_time = time.perf_counter() - ts + stage1_time / max(1, len(order))
            pre_record = StageRecord(
                "pre_grasp",
                t_pre,
                q_pre,
                z_pre,
                {"Q0": q0_val, "sampled_Q0": float(q0[idx])},
                pre_time,
            )
            tc = time.perf_counter()
            executed, why = self._execute(hand, obj, run, t_pre, z_pre)
            if executed is None:
                reasons[why] = reasons.get(why, 0) + 1
                continue
            t_contact, result, contacts = executed
            q1 = float(np.linalg.norm(result.q - result.q_ref))
            report = self._score(hand, obj, run, t_contact, result, contacts)
            contact_time = time.perf_counter() - tc
            contact_record = StageRecord(
                "contact",
                t_contact,
                result.q,
                basis.to_synergy(result.q),
                {
                    "Q1": q1,
                    "n_contacts": float(contacts.n),
                    "penetration_mm": result.penetration * 1e3,
                    "epsilon_l1": self._key(report)[0],
                    "gws_volume": self._key(report)[1],
                },
                contact_time,
            )
            # Stage 3: local refinement of (wrist, z) keeping the contact model.
            tf = time.perf_counter()
            best = (t_pre, z_pre, t_contact, result, contacts, report)
            for _ in range(self.refine_iters):
                dt = np.eye(4)
                dt[:3, :3] = Rotation.from_rotvec(rng.normal(scale=0.06, size=3)).as_matrix()
                t_try = best[0].copy()
                t_try[:3, :3] = dt[:3, :3] @ t_try[:3, :3]
                t_try[:3, 3] += rng.normal(scale=0.004, size=3)
                z_try = best[1] + rng.normal(scale=0.1, size=basis.k)
                q_try, _ = basis.to_joints(z_try)
                if min_clearance(hand, obj, q_try, t_try) < self.pregrasp_clearance:
                    continue
                ex, _ = self._execute(hand, obj, run, t_try, z_try)
                if ex is None:
                    continue
                rep = self._score(hand, obj, run, *ex)
                if self._key(rep) > self._key(best[5]):
                    best = (t_try, z_try, *ex, rep)
            t_pre, z_pre, t_contact, result, contacts, report = best
            certified, pen, why = self._certify(hand, obj, run, best[2:5], z_pre)
            if certified is None:
                reasons[why] = reasons.get(why, 0) + 1
                continue
            if certified[0] is not t_contact:  # pushed out: contacts and scores change
                t_contact, result, contacts = certified
                report = self._score(hand, obj, run, t_contact, result, contacts)
            fc_record = StageRecord(
                "force_closure",
                t_contact,
                result.q,
                basis.to_synergy(result.q),
                {
                    "epsilon_l1": self._key(report)[0],
                    "gws_volume": self._key(report)[1],
                    "force_closure": float(bool(report.force_closure)),
                },
                time.perf_counter() - tf,
            )
            if best[0] is not pre_record.object_from_palm:
                pre_record = replace(
                    pre_record, object_from_palm=t_pre, z=z_pre, q=basis.to_joints(z_pre)[0]
                )
            grasps.append(
                self._grasp(
                    hand,
                    obj,
                    run,
                    object_from_palm=t_contact,
                    q=result.q,
                    z=result.z_end,
                    object_from_pregrasp=t_pre,
                    q_pregrasp=basis.to_joints(z_pre)[0],
                    contacts=contacts,
                    metrics=report,
                    penetration=pen.depth,
                    trace=(pre_record, contact_record, fc_record),
                    stage_times={
                        "pre_grasp": pre_record.time_s,
                        "contact": contact_time,
                        "force_closure": fc_record.time_s,
                    },
                )
            )
        grasps.sort(
            key=lambda g: (bool(g.metrics.force_closure), *self._key(g.metrics)), reverse=True
        )
        grasps = [self._complete(hand, obj, run, g) for g in grasps[:n_grasps]]
        reason = ""
        if not grasps:
            detail = "; ".join(f"{why} ({n}x)" for why, n in sorted(reasons.items()))
            reason = f"no grasp from {len(order)} candidates ({kind}): {detail}"
        elif len(grasps) < n_grasps:
            reason = f"found {len(grasps)} of {n_grasps} grasps"
        log.info("synergy planner: %d grasps in %.2f s", len(grasps), time.perf_counter() - t_start)
        return PlanResult(tuple(grasps), reason)
