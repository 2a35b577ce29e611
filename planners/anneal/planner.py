"""The annealing planner: the run's search state, the annealing loop, the best list,
and closing the best states (see :mod:`planners.anneal`)."""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.spatial import cKDTree

from handsim.collision import sphere_centres, sphere_set
from handsim.config import DEFAULT_MU
from handsim.grasp import Grasp, PlanResult, StageRecord
from planners.anneal.search import (
    ANNEAL_DEFAULT,
    DEFAULT_STEPS,
    ENERGIES,
    INITIAL_ENERGY,
    LIST_ENERGY_LIMIT,
    StateSpace,
    contact_energy,
    cooling,
    metropolis_probability,
    neighbours,
    potential_quality_energy,
    potential_quality_factor,
    rotations_from_state,
    state_distance,
    state_from_rotation,
)
from planners.base import check_n_grasps
from planners.closing import ClosingPlanner, Run, finger_model, size_reason
from planners.params import CONTACT_MODEL, MU, Choice, Int, K, Positive, Rule

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AnnealRun:
    """What one ``plan`` call of the annealing planner searches with."""

    closing: Run
    space: StateSpace
    capsules: tuple
    kp_index: np.ndarray
    palm_centre: np.ndarray
    centre: np.ndarray
    length: float
    radius: float
    surface: np.ndarray
    tree: cKDTree

    @property
    def basis(self):
        return self.closing.basis


@dataclass
class PoolEntry:
    """A state of the best list."""

    x: np.ndarray
    energy: float
    step: int
    time_s: float
    rotation: np.ndarray
    translation: np.ndarray


@functools.lru_cache(maxsize=8)
def _capsule_pairs(hand) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Phalanx capsules: link index (C,), end points (C, 3) x 2 in the link frame, and the
    index pairs (P,) x 2 of capsules on different fingers."""
    fm = finger_model(hand)
    caps = [c for c in hand.capsules if fm.link_finger[hand.link_index(c.link)] != "palm"]
    link = np.array([hand.link_index(c.link) for c in caps])
    p0 = np.array([c.p0 for c in caps])
    p1 = np.array([c.p1 for c in caps])
    radius = np.array([c.radius for c in caps])
    finger = [fm.link_finger[int(li)] for li in link]
    pairs = [
        (a, b) for a in range(len(caps)) for b in range(a + 1, len(caps)) if finger[a] != finger[b]
    ]
    i = np.array([a for a, _ in pairs], dtype=int)
    j = np.array([b for _, b in pairs], dtype=int)
    return link, p0, p1, radius, np.stack([i, j])


def segment_distances(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Distances (...) between segments a0-a1 and b0-b1 (..., 3) (Ericson, 5.1.9)."""
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-18, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / np.maximum(e, 1e-18)
        s = np.where(t < 0.0, np.clip(-c / np.maximum(a, 1e-18), 0.0, 1.0), s)
        s = np.where(t > 1.0, np.clip((b - c) / np.maximum(a, 1e-18), 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    diff = a0 + s[..., None] * d1 - b0 - t[..., None] * d2
    return np.sqrt(np.einsum("...i,...i->...", diff, diff))


# ---------------------------------------------------------------------- planner
class AnnealPlanner(ClosingPlanner):
    """GraspIt!'s eigengrasp simulated annealing, then stage-2 closing and scoring.

    Parameters
    ----------
    k : number of synergy (eigengrasp) amplitudes searched (1 to 15).
    basis : "santello" or a path to a saved basis.
    steps : annealing steps (legal neighbours); GraspIt!'s default 70,000.
    energy : "contact" or "potential_quality".
    t0, k0, yc, hc, ydims, hdims, nbr_adj, err_adj : the annealing schedule
        (GraspIt!'s ANNEAL_DEFAULT).
    max_attempts : extra neighbour draws per step when one is illegal (GraspIt!: 10).
    best_list_size, unique_distance : GraspIt!'s best list (20 states, 0.2 apart).
    n_close : best-list states executed and scored at the end, at most.
    translation_limit : |Tx|, |Ty|, |Tz| bound of the approach frame (m); GraspIt!
        uses 250 mm.
    translation_jump : max jump of Tx, Ty, Tz (m); GraspIt!: 150 mm.
    start_distance : gap between the object's bounding sphere and the palm centre of
        the starting state (m); the start pose faces the object from a seeded direction.
    z_limit : synergy amplitudes range over [-z_limit, z_limit] with max jump
        z_limit / 2 (GraspIt!'s eigengrasp range without predefined limits, [-4, 4];
        the santello columns are unit vectors, like GraspIt!'s eigengrasps).
    pq_dims : wrench dimensions of the potential-quality energy (3 as GraspIt!, or 6).
    surface_samples : surface points of the k-d tree used for the energies' closest
        points.
    batch : most neighbours evaluated together by pre-fetching.
    mu, contact_model : friction coefficient and contact model ("hard"/"soft") used
        for scoring (and mu for the potential-quality energy).
    """

    name = "anneal"
    rules: ClassVar[dict[str, Rule]] = {
        "k": K,
        "basis": Rule("str"),
        "steps": Int(1),
        "energy": Choice(*ENERGIES),
        "t0": Positive(),
        "k0": Int(0),
        "yc": Positive(),
        "hc": Positive(),
        "ydims": Positive(),
        "hdims": Positive(),
        "nbr_adj": Positive(),
        "err_adj": Positive(),
        "max_attempts": Int(0),
        "best_list_size": Int(1),
        "unique_distance": Positive(),
        "n_close": Int(1),
        "translation_limit": Positive("m"),
        "translation_jump": Positive("m"),
        "start_distance": Positive("m"),
        "z_limit": Positive(),
        "pq_dims": Choice(3, 6),
        "surface_samples": Int(1),
        "batch": Int(1),
        "mu": MU,
        "contact_model": CONTACT_MODEL,
    }

    def __init__(
        self,
        *,
        k: int = 4,
        basis: str = "santello",
        steps: int = DEFAULT_STEPS,
        energy: str = "contact",
        t0: float = ANNEAL_DEFAULT.t0,
        k0: int = ANNEAL_DEFAULT.k0,
        yc: float = ANNEAL_DEFAULT.yc,
        hc: float = ANNEAL_DEFAULT.hc,
        ydims: float = ANNEAL_DEFAULT.ydims,
        hdims: float = ANNEAL_DEFAULT.hdims,
        nbr_adj: float = ANNEAL_DEFAULT.nbr_adj,
        err_adj: float = ANNEAL_DEFAULT.err_adj,
        max_attempts: int = 10,
        best_list_size: int = 20,
        unique_distance: float = 0.2,
        n_close: int = 20,
        translation_limit: float = 0.25,
        translation_jump: float = 0.15,
        start_distance: float = 0.08,
        z_limit: float = 4.0,
        pq_dims: int = 3,
        surface_samples: int = 20000,
        batch: int = 32,
        mu: float = DEFAULT_MU,
        contact_model: str = "hard",
    ):
        self.k = k
        self.basis = basis
        self.steps = steps
        self.energy = energy
        self.t0 = t0
        self.k0 = k0
        self.yc = yc
        self.hc = hc
        self.ydims = ydims
        self.hdims = hdims
        self.nbr_adj = nbr_adj
        self.err_adj = err_adj
        self.max_attempts = max_attempts
        self.best_list_size = best_list_size
        self.unique_distance = unique_distance
        self.n_close = n_close
        self.translation_limit = translation_limit
        self.translation_jump = translation_jump
        self.start_distance = start_distance
        self.z_limit = z_limit
        self.pq_dims = pq_dims
        self.surface_samples = surface_samples
        self.batch = batch
        self.mu = mu
        self.contact_model = contact_model

    # ------------------------------------------------------------------ set-up
    def _space(self, basis) -> StateSpace:
        lim, jump = float(self.translation_limit), float(self.translation_jump)
        z_hi = np.full(basis.k, float(self.z_limit))
        z_lo = -z_hi
        lower = np.r_[np.full(3, -lim), 0.0, -np.pi, 0.0, z_lo]
        upper = np.r_[np.full(3, lim), np.pi, np.pi, np.pi, z_hi]
        # GraspIt!: theta pi/5, phi pi/2 (circular), alpha pi/2; eigengrasps range / 4
        jumps = np.r_[np.full(3, jump), np.pi / 5, np.pi / 2, np.pi / 2, (z_hi - z_lo) / 4]
        circular = np.zeros(lower.size, dtype=bool)
        circular[4] = True
        names = ("Tx", "Ty", "Tz", "theta", "phi", "alpha", *(f"z{i + 1}" for i in range(basis.k)))
        return StateSpace(lower, upper, jumps, circular, names)

    def _start_state(self, rng, space, z_open, radius) -> np.ndarray:
        """A seeded start: palm centre ``start_distance`` off the bounding sphere, facing
        the centre, hand open."""
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        hint = rng.normal(size=3)
        zc = u  # palm frame +z points away from the object: the palm (-z) faces it
        xc = hint - (hint @ zc) * zc
        xc /= np.linalg.norm(xc)
        rot = np.column_stack([xc, np.cross(zc, xc), zc])
        t = np.clip(u * (radius + self.start_distance), space.lower[:3], space.upper[:3])
        theta, phi, alpha = state_from_rotation(rot)
        x = np.r_[t, theta, phi, alpha, np.clip(z_open, space.lower[6:], space.upper[6:])]
        return x

    @staticmethod
    def _poses(run: AnnealRun, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """world_from_palm (N, 4, 4) and rotations (N, 3, 3) of states (N, n)."""
        rot = rotations_from_state(x)
        poses = np.tile(np.eye(4), (len(x), 1, 1))
        poses[:, :3, :3] = rot
        poses[:, :3, 3] = x[:, :3] - np.einsum("nij,j->ni", rot, run.palm_centre)
        return poses, rot

    def _evaluate(self, hand, obj, run: AnnealRun, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Legality (N,) and energy (N,) of states (N, n), one batched FK pass."""
        basis = run.basis
        poses, _ = self._poses(run, x)
        q, _ = basis.to_joints(x[:, 6:])
        lp = hand.link_poses(q, poses)  # (N, L, 4, 4)
        s = sphere_set(hand)
        centres = sphere_centres(hand, lp)  # (N, S, 3)
        n = len(x)
        gap = obj.signed_distance(centres.reshape(-1, 3)).reshape(n, -1) - s.radius
        legal = gap.min(axis=1) >= 0.0
        link, p0, p1, radius, (i, j) = run.capsules
        t = lp[:, link]  # (N, C, 4, 4)
        e0 = np.einsum("ncij,cj->nci", t[..., :3, :3], p0) + t[..., :3, 3]
        e1 = np.einsum("ncij,cj->nci", t[..., :3, :3], p1) + t[..., :3, 3]
        self_gap = segment_distances(e0[:, i], e1[:, i], e0[:, j], e1[:, j]) - radius[i] - radius[j]
        legal &= self_gap.min(axis=1) >= 0.0
        energy = np.full(n, np.inf)
        if not legal.any():
            return legal, energy
        kp = lp[legal][:, run.kp_index]  # (m, 7, 4, 4)
        pos = kp[..., :3, 3]
        nrm = kp[..., :3, 2]
        _, idx = run.tree.query(pos.reshape(-1, 3))
        d = (run.surface[idx].reshape(pos.shape) - pos) * 1e3  # mm
        dist = np.linalg.norm(d, axis=-1)
        cos = np.einsum("mki,mki->mk", nrm, d) / np.maximum(dist, 1e-9)
        if self.energy == "contact":
            energy[legal] = contact_energy(dist, cos)
        else:
            factors = potential_quality_factor(dist, cos)
            vals = [
                potential_quality_energy(
                    pos[m], nrm[m], factors[m], run.centre, run.length, self.mu, self.pq_dims
                )
                for m in range(len(pos))
            ]
            energy[legal] = vals
        return legal, energy

    # ------------------------------------------------------------------ annealing
    def _anneal(self, hand, obj, run: AnnealRun, rng, x0: np.ndarray, t_start: float):
        space = run.space
        radius = run.radius
        x = x0.copy()
        e = INITIAL_ENERGY
        k = int(self.k0)
        steps_done = proposals = accepted = illegal = failed = 0
        run_illegal = 0
        max_proposals = int(self.steps) * (int(self.max_attempts) + 1)
        pool: list[PoolEntry] = []
        best_e, best_t, best_step = math.inf, 0.0, 0
        rate = 0.5  # running acceptance rate: sets the pre-fetch batch size
        start_legal, start_energy = self._evaluate(hand, obj, run, x[None])
        while steps_done < self.steps and proposals < max_proposals:
            left = min(int(self.steps) - steps_done, max_proposals - proposals)
            b = int(min(self.batch, left, max(1, math.ceil(1.5 / max(rate, 1e-3)))))
            temps = np.array(
                [cooling(self.t0, self.yc, k + i, self.ydims) * self.nbr_adj for i in range(b)]
            )
            cand = neighbours(x, space, temps, rng)
            legal, energy = self._evaluate(hand, obj, run, cand)
            jumped = False
            used = 0
            for i in range(b):
                used += 1
                proposals += 1
                if not legal[i]:
                    illegal += 1
                    run_illegal += 1
                    if run_illegal > self.max_attempts:  # SimAnn::iterate returns FAIL
                        failed += 1
                        run_illegal = 0
                    continue
                run_illegal = 0
                temp = cooling(self.t0, self.hc, k, self.hdims)
                p = metropolis_probability(self.err_adj * e, self.err_adj * energy[i], temp)
                u = rng.random()
                k += 1
                steps_done += 1
                if p > u:
                    accepted += 1
                    x = cand[i].copy()
                    e = float(energy[i])
                    now = time.perf_counter() - t_start
                    if e < best_e:
                        best_e, best_t, best_step = e, now, steps_done
                    self._insert(run, pool, x, e, steps_done, now, radius)
                    jumped = True
                    break
                if steps_done >= self.steps:
                    break
            rate = 0.9 * rate + 0.1 * (1.0 / used if jumped else 0.0)
        stats = {
            "start_legal": float(start_legal[0]),
            "start_energy": float(start_energy[0]),
            "steps": steps_done,
            "proposals": proposals,
            "accepted": accepted,
            "illegal": illegal,
            "failed_iterations": failed,
            "final_k": k,
            "final_temperature": cooling(self.t0, self.hc, k, self.hdims),
            "best_energy": best_e,
            "time_to_best_energy_s": best_t,
            "best_energy_step": best_step,
        }
        return pool, stats

    def _insert(self, run: AnnealRun, pool: list[PoolEntry], x, e, step, now, radius) -> None:
        """GraspIt!'s best list: keep ``best_list_size`` distinct low-energy states."""
        worst = LIST_ENERGY_LIMIT if len(pool) < self.best_list_size else pool[-1].energy
        if not e < worst:
            return
        _, rot = self._poses(run, x[None])
        entry = PoolEntry(x.copy(), e, step, now, rot[0], x[:3].copy())
        keep = []
        for other in pool:
            d = state_distance(
                entry.translation, entry.rotation, other.translation, other.rotation, radius
            )
            if d < self.unique_distance:
                if e < other.energy:
                    continue  # the new state replaces the old one
                return  # a better state is already there
            keep.append(other)
        keep.append(entry)
        keep.sort(key=lambda s: s.energy)
        pool[:] = keep[: self.best_list_size]

    # ------------------------------------------------------------------ plan
    def _new_anneal_run(self, hand, obj, rng) -> AnnealRun:
        """Everything one ``plan`` call searches with: the closing run, the state
        space, the hand's capsule pairs and keypoint links, and the object's surface
        samples in a k-d tree."""
        closing = self._new_run()
        basis = closing.basis
        centre = np.asarray(getattr(obj, "center_mass", np.zeros(3)), dtype=float)
        vertices = np.asarray(obj.mesh.vertices, dtype=float)
        surface, _ = obj.sample_surface(int(self.surface_samples), seed=int(rng.integers(2**31)))
        surface = np.asarray(surface, dtype=float)
        return AnnealRun(
            closing=closing,
            space=self._space(basis),
            capsules=_capsule_pairs(hand),
            kp_index=np.array([hand.link_index(n) for n in hand.keypoint_names]),
            palm_centre=hand.keypoints(basis.mean)[0][hand.keypoint_names.index("palm_centre")],
            centre=centre,
            length=float(obj.characteristic_length),
            radius=float(np.linalg.norm(vertices - centre, axis=1).max()),
            surface=surface,
            tree=cKDTree(surface),
        )

    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        """Ranked grasps (best first), the reason when fewer than ``n_grasps``, and the
        annealing statistics (``PlanResult.stats``)."""
        n_grasps = check_n_grasps(n_grasps)
        self.check_params()
        t_start = time.perf_counter()
        rng = np.random.default_rng(seed)
        too = size_reason(obj)
        if too:
            return PlanResult((), too)

        run = self._new_anneal_run(hand, obj, rng)
        basis = run.basis
        z_open = basis.to_synergy(hand.pose("open"))
        x0 = self._start_state(rng, run.space, z_open, run.radius)
        setup_time = time.perf_counter() - t_start

        # Stage "anneal".
        ta = time.perf_counter()
        pool, stats = self._anneal(hand, obj, run, rng, x0, t_start)
        anneal_time = time.perf_counter() - ta
        stats["anneal_time_s"] = anneal_time
        stats["setup_time_s"] = setup_time
        if not pool:
            reason = (
                f"annealing found no legal state in {stats['proposals']} "
                f"proposals ({stats['illegal']} illegal)"
            )
            return PlanResult((), reason, stats)
        closed, reasons = self._close_states(hand, obj, run, pool, stats, anneal_time)
        closed.sort(key=lambda c: self._key(c[0].metrics), reverse=True)
        grasps = self._certified(hand, obj, run.closing, closed, n_grasps, reasons)
        grasps = [self._complete(hand, obj, run.closing, g) for g in grasps]
        reason = ""
        if not grasps:
            detail = "; ".join(f"{why} ({n}x)" for why, n in sorted(reasons.items()))
            reason = (
                f"no grasp from {min(len(pool), self.n_close)} annealed states "
                f"(best energy {stats['best_energy']:.3g}): {detail}"
            )
        elif len(grasps) < n_grasps:
            reason = f"found {len(grasps)} of {n_grasps} grasps"
        log.info(
            "anneal planner: %d grasps, %d steps in %.2f s",
            len(grasps),
            stats["steps"],
            time.perf_counter() - t_start,
        )
        return PlanResult(tuple(grasps), reason, stats)

    def _certified(self, hand, obj, run, closed, n_grasps: int, reasons) -> list[Grasp]:
        """The first ``n_grasps`` of the ranked closed states that pass the exact
        penetration check (pushed out where needed and scored again)."""
        out = []
        for grasp, executed, z_pre in closed:
            if len(out) >= n_grasps:
                break
            certified, pen, why = self._certify(hand, obj, run, executed, z_pre)
            if certified is None:
                reasons[why] = reasons.get(why, 0) + 1
                continue
            if certified[0] is not executed[0]:  # pushed out
                t, result, contacts = certified
                report = self._score(hand, obj, run, t, result, contacts)
                grasp = grasp.replace(
                    object_from_palm=t,
                    q=result.q,
                    z=run.basis.to_synergy(result.q),
                    contacts=contacts,
                    metrics=report,
                )
            out.append(grasp.replace(penetration=pen.depth))
        return out

    def _close_states(self, hand, obj, run: AnnealRun, pool, stats, anneal_time):
        """Stages "contact" and "force_closure": close the best distinct states; each
        as (grasp, executed grasp, synergy command)."""
        basis = run.basis
        grasps: list[Grasp] = []
        reasons: dict[str, int] = {}
        for entry in pool[: self.n_close]:
            poses, _ = self._poses(run, entry.x[None])
            t_pre, z_pre = poses[0], entry.x[6:].copy()
            q_pre, _ = basis.to_joints(z_pre)
            anneal_record = _anneal_record(entry, stats, t_pre, q_pre, z_pre, anneal_time)
            tc = time.perf_counter()
            executed, why = self._execute(hand, obj, run.closing, t_pre, z_pre)
            if executed is None:
                reasons[why] = reasons.get(why, 0) + 1
                continue
            t_contact, result, contacts = executed
            contact_time = time.perf_counter() - tc
            tf = time.perf_counter()
            report = self._score(hand, obj, run.closing, t_contact, result, contacts)
            fc_time = time.perf_counter() - tf
            eps, vol = self._key(report)
            z_final = basis.to_synergy(result.q)
            contact_record = StageRecord(
                "contact",
                t_contact,
                result.q,
                z_final,
                {
                    "Q1": float(np.linalg.norm(result.q - result.q_ref)),
                    "n_contacts": float(contacts.n),
                    "penetration_mm": result.penetration * 1e3,
                },
                contact_time,
            )
            fc_record = StageRecord(
                "force_closure",
                t_contact,
                result.q,
                z_final,
                {
                    "epsilon_l1": eps,
                    "gws_volume": vol,
                    "force_closure": float(bool(report.force_closure)),
                },
                fc_time,
            )
            grasps.append(
                (
                    self._grasp(
                        hand,
                        obj,
                        run.closing,
                        object_from_palm=t_contact,
                        q=result.q,
                        z=z_final,
                        object_from_pregrasp=t_pre,
                        contacts=contacts,
                        metrics=report,
                        trace=(anneal_record, contact_record, fc_record),
                        stage_times={
                            "anneal": anneal_time,
                            "contact": contact_time,
                            "force_closure": fc_time,
                        },
                    ),
                    executed,
                    z_pre,
                )
            )
        return grasps, reasons


def _anneal_record(entry, stats, t_pre, q_pre, z_pre, anneal_time) -> StageRecord:
    """The trace record of an annealed state (its energy, when and where it was found)."""
    return StageRecord(
        "anneal",
        t_pre,
        q_pre,
        z_pre,
        {
            "energy": entry.energy,
            "steps": float(stats["steps"]),
            "found_step": float(entry.step),
            "found_time_s": entry.time_s,
            "best_energy": float(stats["best_energy"]),
            "time_to_best_energy_s": float(stats["time_to_best_energy_s"]),
        },
        anneal_time,
    )
