"""The energy planner (§3.3): candidate contacts, prior poses, greedy alignment,
θ solves and ranking by the full energy of eq. (1)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from handsim.collision import sphere_centres, sphere_set
from handsim.config import DEFAULT_MU
from handsim.contacts import Contacts
from handsim.errors import HandsimError
from handsim.grasp import Grasp, PlanResult, StageRecord
from handsim.penetration import penetration
from handsim.quality import evaluate
from handsim.synergy import load_basis
from planners import features as feat
from planners.base import PlannerBase, check_n_grasps
from planners.closing import MAX_PENETRATION, SEARCH_METRICS, ranking_key, size_reason
from planners.energy import typed
from planners.energy.align import greedy_alignments, voxel_grids
from planners.energy.model import PARTS, EnergyModel, pose_vector, resolve_model, rot_z
from planners.energy.solve import solve_theta
from planners.energy.terms import (
    bones_of,
    e_dist,
    e_feat,
    e_isect,
    e_stab,
    feature_cost,
    force_directions,
)
from planners.params import CONTACT_MODEL, MU, Float, Int, K, Positive, Rule

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _PriorSamples:
    """Poses sampled from the prior (§3.3.2) and their key parts."""

    x: np.ndarray  # (N, 18) pose vectors
    e_pose: np.ndarray  # (N,) E_pose
    q: np.ndarray  # (N, 15) joint coordinates
    tilt: np.ndarray  # (N, 3, 3) wrist tilt
    kp_palm: np.ndarray  # (N, 7, 3) key parts in the palm frame
    kp_canon: np.ndarray  # (N, 7, 3) key parts after the tilt (yaw 0, palm at the origin)

    @classmethod
    def draw(cls, prior, hand, n: int, rng) -> _PriorSamples:
        x, _ = prior.sample(n, rng, hand.lower, hand.upper)
        e_pose_s = prior.energy(x)
        q_s = x[:, : hand.n_dof]
        tilt = Rotation.from_rotvec(x[:, hand.n_dof :]).as_matrix()  # (N, 3, 3)
        kp_palm, _ = hand.keypoints(q_s)  # (N, 7, 3)
        kp_canon = np.einsum("nij,npj->npi", tilt, kp_palm)
        return cls(x, e_pose_s, q_s, tilt, kp_palm, kp_canon)


def _quality_order(grasp: Grasp) -> tuple[bool, float]:
    """Sort key: force-closure grasps first, then the larger ε."""
    report = grasp.metrics
    closed = bool(report is not None and report.force_closure)
    return (not closed, -(ranking_key(report)[0] if report is not None else 0.0))


def force_closure_first(hand, obj, basis, results: list) -> list:
    """``results`` (energy order) with the force-closure ones first, order kept within
    each group; force closure from the same search metrics the closing planners use."""
    closed = []
    for res in results:
        c = res["contacts"]
        stub = Grasp(object_from_palm=res["t"], q=res["q"], contacts=c, mu=c.mu)
        report = evaluate(hand, obj, stub, basis=basis, metrics=SEARCH_METRICS)
        closed.append(bool(report.force_closure))
    return [r for r, c in zip(results, closed, strict=True) if c] + [
        r for r, c in zip(results, closed, strict=True) if not c
    ]


def certified_results(hand, obj, results, n_grasps: int) -> tuple[list, int]:
    """The first ``n_grasps`` results (best energy first) whose exact penetration
    (handsim.penetration) is at most 1 mm, each with it as ``exact_penetration``, and
    how many deeper ones were passed over. The solve keeps its own, looser limit
    (``max_penetration``, on the sphere cover); this is the certificate."""
    kept, deep = [], 0
    for res in results:
        if len(kept) >= n_grasps:
            break
        depth = penetration(hand, obj, res["q"], res["t"]).depth
        if depth > MAX_PENETRATION:
            deep += 1
            continue
        kept.append({**res, "exact_penetration": depth})
    return kept, deep


def model_label(model: Any) -> str | None:
    """How a grasp records the planner's ``model`` parameter (JSON data)."""
    if model is None:
        return None
    return "<EnergyModel>" if isinstance(model, EnergyModel) else str(model)


class EnergyPlanner(PlannerBase):
    """Seed 004's energy-minimisation grasp synthesiser.

    Parameters
    ----------
    model : None (the shipped default model), a path to a ``.npz`` model, or an
        :class:`EnergyModel`.
    grasp_type : None (the model above), a Feix grasp number (the paper's setting: the
        model trained on that type's reference grasps, planners.energy.typed), or
        ``"auto"`` (the types of the nearest reference object by shape; their grasps
        merged force closure first, then by ε). Not with ``model``.
    force_closure_first : rank the solved grasps that are force closure before the
        others (each group by energy); off by default (the paper ranks by energy
        alone, which has no force-closure term).
    w_dist, w_feat, w_pose, w_stab, w_isect : energy weights (the paper's defaults).
    dist_unit : length unit of E_dist (m); 1 cm keeps the paper's weights balanced.
    n_samples : surface samples (cap of the 1000·A rule).
    n_candidates : candidate contacts kept per part (lowest E_feat first).
    n_prior_samples : poses sampled from the prior (the paper's 5000).
    n_rotations : rotations about the up axis per anchor (the paper's 32).
    n_anchors : anchors (part, candidate contact) tried, at most.
    n_poses_per_anchor : prior samples aligned at each anchor (a random subset of the
        n_prior_samples, for speed).
    n_refine : best alignments solved for θ and ranked by the full energy.
    solve_iters : Gauss–Newton iterations at most per alignment.
    n_reassign : rounds of sliding each contact to the surface point nearest its part
        and solving again (0 keeps the aligned contacts fixed, as the paper).
    voxel : voxel size of the part grids (m).
    reach : a part's aligned position may be this far from its contact in the
        lower bound (the grids are dilated by it; the θ solve closes the gap) (m).
    normalise_v : divide V_p by its maximum over the query shape's samples (the most
        compatible region of the shape gets V = 1; see docs/energy.md).
    contact_tol : a key part this close to the surface makes a contact (m).
    max_penetration : alignments whose solved hand penetrates deeper are dropped (m).
    min_contacts : fewest contacts of a returned grasp.
    k, basis : synergy basis the returned q is projected on (z).
    mu, contact_model : friction and contact model of the returned contacts.
    """

    name = "energy"
    rules: ClassVar[dict[str, Rule]] = {
        "model": Rule("any"),  # None, a path or an EnergyModel: resolve_model checks it
        "grasp_type": Rule("any"),  # None, "auto" or a Feix number: check_params checks it
        **dict.fromkeys(("w_dist", "w_feat", "w_pose", "w_stab", "w_isect"), Float(0.0)),
        "dist_unit": Positive("m"),
        "n_samples": Int(16),
        **dict.fromkeys(
            (
                "n_candidates",
                "n_prior_samples",
                "n_rotations",
                "n_anchors",
                "n_poses_per_anchor",
                "n_refine",
                "solve_iters",
                "min_contacts",
            ),
            Int(1),
        ),
        "n_reassign": Int(0),
        "voxel": Positive("m"),
        "reach": Float(0.0, unit="m"),
        "normalise_v": Rule("bool"),
        "force_closure_first": Rule("bool"),
        "contact_tol": Positive("m"),
        "max_penetration": Positive("m"),
        "k": K,
        "basis": Rule("str"),
        "mu": MU,
        "contact_model": CONTACT_MODEL,
    }

    def __init__(
        self,
        *,
        model: Any = None,
        grasp_type: Any = None,
        w_dist: float = 1000.0,
        w_feat: float = 10.0,
        w_pose: float = 10.0,
        w_stab: float = 500.0,
        w_isect: float = 0.3,
        dist_unit: float = 0.01,
        n_samples: int = 400,
        n_candidates: int = 40,
        n_prior_samples: int = 5000,
        n_rotations: int = 32,
        n_anchors: int = 48,
        n_poses_per_anchor: int = 1000,
        n_refine: int = 24,
        solve_iters: int = 30,
        n_reassign: int = 2,
        voxel: float = 0.01,
        reach: float = 0.02,
        normalise_v: bool = True,
        force_closure_first: bool = False,
        contact_tol: float = 0.005,
        max_penetration: float = 0.005,
        min_contacts: int = 3,
        k: int = 4,
        basis: str = "santello",
        mu: float = DEFAULT_MU,
        contact_model: str = "hard",
    ):
        self.model = model
        self.grasp_type = grasp_type
        self.w_dist = w_dist
        self.w_feat = w_feat
        self.w_pose = w_pose
        self.w_stab = w_stab
        self.w_isect = w_isect
        self.dist_unit = dist_unit
        self.n_samples = n_samples
        self.n_candidates = n_candidates
        self.n_prior_samples = n_prior_samples
        self.n_rotations = n_rotations
        self.n_anchors = n_anchors
        self.n_poses_per_anchor = n_poses_per_anchor
        self.n_refine = n_refine
        self.solve_iters = solve_iters
        self.n_reassign = n_reassign
        self.voxel = voxel
        self.reach = reach
        self.normalise_v = normalise_v
        self.force_closure_first = force_closure_first
        self.contact_tol = contact_tol
        self.max_penetration = max_penetration
        self.min_contacts = min_contacts
        self.k = k
        self.basis = basis
        self.mu = mu
        self.contact_model = contact_model

    def check_params(self) -> None:
        super().check_params()
        if self.grasp_type is None:
            return
        if self.model is not None:
            raise HandsimError("give the energy planner a model or a grasp_type, not both")
        if self.grasp_type != "auto":
            typed.check_type(self.grasp_type)

    # ------------------------------------------------------------------ plan
    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        """Grasps ranked by energy (lowest first), the reason when fewer than asked."""
        n_grasps = check_n_grasps(n_grasps)
        self.check_params()
        t_start = time.perf_counter()
        too = size_reason(obj)
        if too:
            return PlanResult((), too)
        if self.grasp_type is not None:
            return self._plan_typed(hand, obj, n_grasps, seed)
        model = resolve_model(self.model)
        prior = model.prior
        if prior.n_joints != hand.n_dof:
            raise HandsimError(
                f"model's pose prior has {prior.n_joints} joints, the hand has {hand.n_dof}"
            )
        basis = load_basis(self.basis, self.k)
        rng = np.random.default_rng(seed)
        times: dict[str, float] = {}

        # Candidate contacts (§3.3.1).
        ts = time.perf_counter()
        samples, cost, unassigned, cand = self._candidate_contacts(model, obj, rng)
        times["features"] = time.perf_counter() - ts
        if not any(len(c) for c in cand):
            return PlanResult(
                (),
                "no surface sample is more compatible with any key part than leaving it unassigned",
            )

        # Poses from the prior (§3.3.2).
        ts = time.perf_counter()
        poses = _PriorSamples.draw(prior, hand, self.n_prior_samples, rng)
        times["prior"] = time.perf_counter() - ts

        # Alignment and greedy lower bounds (§3.3.3).
        ts = time.perf_counter()
        pts = samples.points
        grids = voxel_grids(self, obj, pts, cost, cand)
        cands, n_anchor = greedy_alignments(
            self,
            rng,
            poses.kp_canon,
            poses.e_pose,
            grids,
            pts,
            samples.normals,
            cost,
            cand,
            unassigned,
        )
        times["align"] = time.perf_counter() - ts

        # Solve θ for the best alignments; full energy.
        ts = time.perf_counter()
        results, n_seen, n_pen, n_few = self._refine(hand, obj, model, cands, poses, pts, cost)
        times["solve"] = time.perf_counter() - ts
        if not results:
            return PlanResult(
                (),
                f"no grasp from {n_seen} aligned candidates ({n_anchor} anchors): "
                f"{n_pen} penetrate > {self.max_penetration * 1e3:.0f} mm, "
                f"{n_few} with < {self.min_contacts} contacts",
            )
        results.sort(key=lambda r: r["energy"])
        if self.force_closure_first:
            results = force_closure_first(hand, obj, basis, results)
        kept, deep = certified_results(hand, obj, results, n_grasps)
        grasps = self._grasps(hand, obj, basis, kept, times, len(results))
        reason = ""
        if not grasps:
            reason = f"all {deep} solved grasps penetrate more than 1 mm in exact geometry"
        elif len(grasps) < n_grasps:
            reason = f"found {len(grasps)} of {n_grasps} grasps ({deep} penetrate > 1 mm)"
        log.info("energy planner: %d grasps in %.2f s", len(grasps), time.perf_counter() - t_start)
        return PlanResult(tuple(grasps), reason)

    def _plan_typed(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        """Plan with the model of each type (one, or those :func:`typed.guess_types`
        gives). One type keeps its energy order. Energies of different type models
        are on different scales (each has its own prior and V_p), so several types
        are merged by the closing planners' quality order instead: force closure,
        then ε. Each grasp's rank record holds the type it came from."""
        if self.grasp_type == "auto":
            types = typed.guess_types(obj)
        else:
            types = (typed.check_type(self.grasp_type),)
        found, reasons = [], []
        params = self.get_params()
        for g in types:
            sub = type(self)(**(params | {"grasp_type": None}))
            sub.model = typed.type_model(g)
            result = sub.plan(hand, obj, n_grasps, seed)
            for grasp in result.grasps:
                rank = grasp.trace[-1]
                rank = replace(rank, scores=rank.scores | {"grasp_type": float(g)})
                found.append(replace(grasp, params=params, trace=(*grasp.trace[:-1], rank)))
            if result.reason:
                reasons.append(f"type {g}: {result.reason}")
        if len(types) > 1:
            found.sort(key=_quality_order)
        kept = tuple(found[:n_grasps])
        if len(kept) == n_grasps:
            return PlanResult(kept)
        return PlanResult(kept, "; ".join(reasons) or f"found {len(kept)} of {n_grasps} grasps")

    def _candidate_contacts(self, model: EnergyModel, obj, rng):
        """Surface samples, their feature costs −log V (7, n), the unassigned V (7,) and
        per part the samples cheaper than leaving the part unassigned (lowest first)."""
        n = min(self.n_samples, feat.n_samples_for(obj.mesh))
        samples = feat.surface_samples(obj.mesh, seed=int(rng.integers(2**31)), n=n)
        v = model.predict(samples.features)
        if self.normalise_v:
            v = (
                v
                / np.maximum(v.max(axis=1, keepdims=True), 1e-9)
                * (v.max(axis=1, keepdims=True) > 0)
            )
        cost = feature_cost(v)
        unassigned = np.asarray(model.unassigned_v, float)
        u_cost = feature_cost(unassigned)
        cand = []
        for p in range(len(PARTS)):
            ok = np.flatnonzero(cost[p] < u_cost[p])
            ok = ok[np.argsort(cost[p, ok], kind="stable")][: self.n_candidates]
            cand.append(ok)
        return samples, cost, unassigned, cand

    def _refine(self, hand, obj, model, cands, poses: _PriorSamples, pts, cost):
        """Solve θ for the best alignments in order of bound, up to ``n_refine`` of them
        (duplicates skipped); the full energy of each. Returns the kept results and the
        numbers of alignments tried, dropped for penetration and for too few contacts."""
        results = []
        seen = set()
        sample_tree = cKDTree(pts)
        n_pen = n_few = 0
        for c in cands:
            if len(results) + n_pen + n_few >= self.n_refine:
                break
            key = (c.pose, round(c.psi, 6), tuple(c.sample))
            if key in seen:
                continue
            seen.add(key)
            res, e_solve, q, t = self._refine_one(hand, obj, model, c, poses, sample_tree, cost)
            if res["penetration"] > self.max_penetration:
                n_pen += 1
                continue
            if res["contacts"].n < self.min_contacts:
                n_few += 1
                continue
            res.update(bound=c.bound, e_solve=e_solve, q=q, t=t)
            results.append(res)
        return results, len(seen), n_pen, n_few

    def _refine_one(self, hand, obj, model, c, poses: _PriorSamples, sample_tree, cost):
        """θ of one alignment (with ``n_reassign`` rounds of sliding contacts) and its
        energy terms; returns the terms, the solve's residual, q and world_from_palm."""
        prior = model.prior
        rw = rot_z(c.psi) @ poses.tilt[c.pose]
        t0 = np.eye(4)
        t0[:3, :3] = rw
        t0[:3, 3] = c.anchor - rw @ poses.kp_palm[c.pose, c.part]
        label = int(np.argmin(prior.cluster_terms(poses.x[c.pose])[0]))
        targets, assigned, samp = c.targets.copy(), c.assigned.copy(), c.sample.copy()
        q0 = poses.q[c.pose]
        q, t, e_solve = solve_theta(self, hand, obj, prior, q0, t0, label, targets, assigned)
        for _ in range(self.n_reassign):
            # Contacts slide: each assigned part takes the surface point nearest to
            # where the solve brought it (within reach), then θ is solved again.
            kp, _ = hand.keypoints(q, t)
            near, dist, _ = obj.closest(kp)
            assigned = assigned & (np.asarray(dist) <= self.reach)
            targets = np.where(assigned[:, None], near, targets)
            samp = np.where(assigned, sample_tree.query(targets)[1], -1)
            q, t, e_solve = solve_theta(self, hand, obj, prior, q, t, label, targets, assigned)
        res = self._evaluate_energy(hand, obj, model, q, t, targets, assigned, samp, cost)
        res.update(t0=t0, q0=q0)
        return res, e_solve, q, t

    def _grasps(self, hand, obj, basis, results, times, n_results: int) -> list[Grasp]:
        """The Grasp of each result: synergy command, every metric, the stage trace."""
        grasps = []
        per = {k: v / max(1, n_results) for k, v in times.items()}
        for res in results:
            tq = time.perf_counter()
            z = basis.to_synergy(res["q"])
            stub = Grasp(
                object_from_palm=res["t"], q=res["q"], z=z, contacts=res["contacts"], mu=self.mu
            )
            report = evaluate(hand, obj, stub, basis=basis)
            terms = {
                k: float(res[k])
                for k in ("E_dist", "E_feat", "E_pose", "E_stab", "E_isect", "energy")
            }
            trace = (
                StageRecord(
                    "alignment",
                    res["t0"],
                    res["q0"],
                    basis.to_synergy(res["q0"]),
                    {"lower_bound": res["bound"]},
                    per["align"] + per["prior"],
                ),
                StageRecord(
                    "solve", res["t"], res["q"], z, {"E_dist_pose": res["e_solve"]}, per["solve"]
                ),
                StageRecord(
                    "rank",
                    res["t"],
                    res["q"],
                    z,
                    {
                        **terms,
                        "epsilon_l1": float(report.epsilon_l1 or 0.0),
                        "n_contacts": float(res["contacts"].n),
                    },
                    time.perf_counter() - tq,
                ),
            )
            grasps.append(
                Grasp(
                    object_from_palm=res["t"],
                    q=res["q"],
                    z=z,
                    hand=hand.name,
                    mu=self.mu,
                    contact_model=self.contact_model,
                    basis=str(self.basis),
                    k=basis.k,
                    contacts=res["contacts"],
                    metrics=report,
                    penetration=res["exact_penetration"],
                    trace=trace,
                    planner=self.name,
                    params=self.get_params() | {"model": model_label(self.model)},
                    stage_times={
                        "features": times["features"],
                        "prior": times["prior"],
                        "align": times["align"],
                        "solve": times["solve"],
                    },
                    object_spec=str(getattr(obj, "spec", "")),
                )
            )
        return grasps

    def _evaluate_energy(
        self, hand, obj, model, q, t, targets, assigned, sample, cost
    ) -> dict[str, Any]:
        kp, _ = hand.keypoints(q, t)
        _, _, nrm = obj.closest(targets)
        forces = force_directions(kp, targets, -np.asarray(nrm))
        v_ass = np.array([np.exp(-cost[p, s]) if s >= 0 else 0.0 for p, s in enumerate(sample)])
        terms = {
            "E_dist": e_dist(kp, targets, assigned, self.dist_unit),
            "E_feat": e_feat(v_ass, assigned, model.unassigned_v),
            "E_pose": float(model.prior.energy(pose_vector(q, t))[0]),
            "E_stab": e_stab(forces, assigned),
        }
        poses = hand.link_poses(q, t)
        terms["E_isect"] = e_isect(obj.mesh, bones_of(hand, poses), targets[assigned])
        terms["energy"] = (
            self.w_dist * terms["E_dist"]
            + self.w_feat * terms["E_feat"]
            + self.w_pose * terms["E_pose"]
            + self.w_stab * terms["E_stab"]
            + self.w_isect * terms["E_isect"]
        )
        s = sphere_set(hand)
        gap = obj.signed_distance(sphere_centres(hand, poses)) - s.radius
        terms["penetration"] = float(max(0.0, -gap.min()))
        terms["contacts"] = self._contacts(hand, obj, kp)
        return terms

    def _contacts(self, hand, obj, kp: np.ndarray) -> Contacts:
        sd = obj.signed_distance(kp)
        near = np.flatnonzero(np.abs(sd) <= self.contact_tol)
        if len(near) == 0:
            return Contacts(
                np.zeros((0, 3)), np.zeros((0, 3)), mu=self.mu, model=self.contact_model
            )
        pts, _, nrm = obj.closest(kp[near])
        return Contacts(
            points=np.asarray(pts, float),
            normals=-np.asarray(nrm, float),
            links=tuple(hand.keypoint_links[i] for i in near),
            keypoints=tuple(PARTS[i] for i in near),
            mu=self.mu,
            model=self.contact_model,
        )
