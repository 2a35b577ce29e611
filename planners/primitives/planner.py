"""The ``primitives`` planner: seed 003's learnt grasp movement, executed by the hand.

For an object (any mesh):

1. **Descriptor → trajectory.** The shape descriptor (:mod:`handsim.objects.curvature`:
   A ≥ B ≥ H, ratios, curvature) and its seed category go through the category's GPs
   (:class:`planners.primitives.model.PrimitivesModel`): the synergy-input trajectory
   w(φ) of the movement and its predictive standard deviation. The hand's joint path
   is q(φ) = q̄ + S w(φ) in the model's primitives.
2. **Placement.** By default (``placement="search"``) the palm placement is searched
   (:mod:`handsim.sim.placement`, shared with the grasp-type control): the GP mean's
   movement, from its pre-grasp posture (the most open one before φ = 0.7) toward its
   final posture and on up to ``reach`` times that travel, is executed at each of
   300 palm placements (the palm facing the object along its shortest or middle
   principal axis, six turns about the palm normal, the object's centre shifted
   ±20 mm across and 50–90 mm along the palm, 2 mm from the palm face; every finger
   and then the thumb close by SynGrasp's SGcloseHand rule along the straight line in
   joint space, where the rule placement follows the predicted path itself; the
   synthetic movements are that line up to per-joint lags and the reach-to-grasp
   opening); the links
   within 1 mm are the contacts, and the force-closure grasps of largest L1 ε whose
   exact penetration is ≤ 1 mm are returned with every metric. All 300 close as one
   batch. Where this pass finds too few force-closure grasps, further passes
   (:data:`FALLBACK_PASSES`, ``fallback``) close the fingers further, then hold the
   object off the palm. The rule placement predicted the thumb's place badly (the
   chips can's thumb 23 mm up its axis from the fingers' span, no balance of
   moments): with it the top grasp held 27 of the catalogue's 132 (object, seed) runs,
   with one pass of the search 51, with the fallback passes 60 (docs/primitives.md).

   ``placement="rule"``, the seed's approach by category
   (:data:`planners.primitives.tasks.APPROACH`): the object's principal axes along the
   rule's palm axes (side for prolate objects, from the top for disks and oblate ones,
   lateral for small thin ones), its centre at the rule's grasp point of the predicted
   final posture, then the hand backed off along its palm normal until its pre-grasp
   posture clears the object by ``clearance``; then steps 3 and 4.
3. **Approach and closing along the trajectory** (rule placement). The wrist moves
   along the palm normal to the first contact (:func:`planners.closing.approach`); the
   fingers then follow the predicted path from the pre-grasp posture to the final one
   and on by ``squeeze`` of that travel, with SynGrasp's adaptive closing
   (:func:`planners.closing.close_hand`: a finger stops where it touches). The path is
   a one-input "basis" (:class:`PathBasis`) whose input runs along the trajectory.
4. **Force closure and certification** as every closing planner (rule placement): ≥ 3
   contacts with the thumb opposed, the search metrics, ranking by force closure then
   ε and volume, the exact-penetration certificate (pushed out along the same path
   when over 1 mm), every metric for the grasps returned.

Candidates of the rule placement: the GP mean placed four ways (the four proper
half-turn flips of the object's frame), then draws of the trajectory (each input
shifted by a standard normal times ``sample_sd`` times its predictive standard
deviation, the same shift at every phase) in the same four placements; planning stops
when ``n_grasps`` grasps have force closure. The searched placement executes the GP
mean alone and does not depend on the seed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import ClassVar

import numpy as np

from handsim.config import DEFAULT_MU
from handsim.grasp import Grasp, PlanResult, StageRecord
from handsim.motion.primitives import N_FRAMES
from handsim.objects.curvature import shape_features
from handsim.objects.descriptor import describe
from handsim.sim.placement import MIN_CONTACTS, SEARCH_GAP, SEARCH_TOL, search_grasps
from planners.base import check_n_grasps
from planners.closing import (
    CloseSettings,
    ClosingPlanner,
    approach,
    certify,
    close_hand,
    extract_contacts,
    min_clearance,
    object_frame,
    opposition,
    size_reason,
)
from planners.params import CONTACT_MODEL, MU, Choice, Float, Int, K, Positive, Rule
from planners.primitives.model import resolve_model
from planners.primitives.tasks import APPROACH, Approach

log = logging.getLogger(__name__)

#: The four proper half-turn flips of the palm frame (diagonal signs, det +1).
FLIPS = np.array([[1, 1, 1], [-1, -1, 1], [-1, 1, -1], [1, -1, -1]], dtype=float)
#: The pre-grasp is the most open posture of the predicted movement before this phase.
PRE_PHASE_MAX = 0.7
#: A finger "closes" in the movement when its MCP or PIP travels more than this (rad).
MOVING = np.radians(10.0)
#: Retreat step and the most steps when backing the hand off the object (m).
RETREAT_STEP = 4e-3
RETREAT_STEPS = 60
#: How the predicted movement is placed on the object (module docstring).
PLACEMENTS = ("rule", "search")
#: The searched placement's further passes, (reach, palm gap in m) in turn, while the
#: passes so far found fewer than ``n_grasps`` force-closure grasps (``fallback``): the
#: fingers close twice the predicted travel, then the object sits 15 mm off the palm
#: face so that the fingers reach round it instead of pressing it to the palm.
FALLBACK_PASSES = ((2.0, SEARCH_GAP), (1.5, 0.015))


class PathBasis:
    """A joint path as a one-input basis: what :func:`planners.closing.close_hand` and
    :func:`planners.closing.certify` read of a synergy basis (``k`` and ``to_joints``).

    path : (M, 15) postures (rad) from the pre-grasp (s = 0) to the predicted final
    posture (s = 1), piecewise linear in s; past s = 1 the posture moves on along the
    whole travel (final − pre-grasp). The input is z = −s, so that −z1 closes the
    hand as with every basis of the project.
    """

    k = 1

    def __init__(self, path: np.ndarray, lower: np.ndarray, upper: np.ndarray):
        self.path = np.asarray(path, float)
        self.lower = lower
        self.upper = upper
        self.travel = self.path[-1] - self.path[0]

    def to_joints(self, z) -> tuple[np.ndarray, np.ndarray]:
        s = -float(np.asarray(z, float).reshape(-1)[0])
        m = self.path.shape[0] - 1
        if s >= 1.0:
            q = self.path[-1] + (s - 1.0) * self.travel
        else:
            x = max(s, 0.0) * m
            i = min(int(x), m - 1)
            q = self.path[i] + (x - i) * (self.path[i + 1] - self.path[i])
        qc = np.clip(q, self.lower, self.upper)
        return qc, np.asarray(np.any(qc != q))


def palm_rotation(axes: np.ndarray, orient: str, flip: np.ndarray) -> np.ndarray:
    """object_from_palm rotation: principal axes (columns, longest first) along the
    palm axes ``orient``, then a half-turn flip (3,) of the palm frame."""
    r = np.zeros((3, 3))
    for i, ax in enumerate(orient):
        r[:, "xyz".index(ax)] = axes[:, i]
    if np.linalg.det(r) < 0:
        r[:, "xyz".index(orient[2])] *= -1
    return r * flip[None, :]


def grasp_point(hand, rule: Approach, q_pre: np.ndarray, q_final: np.ndarray) -> np.ndarray:
    """(3,) the rule's grasp point in the palm frame at the final posture."""
    kp, _ = hand.keypoints(q_final)
    names = hand.keypoint_names
    thumb = kp[names.index("thumb_tip")]
    if rule.place == "side":
        pip = hand.link_poses(q_final)[hand.link_names.index("index_pip_link"), :3, 3]
        return 0.5 * (thumb + pip)
    joints = hand.joint_names
    moving = [
        kp[names.index(f"{f}_tip")]
        for f in ("index", "middle", "ring", "little")
        if max(
            abs(q_final[joints.index(f"{f}_{j}")] - q_pre[joints.index(f"{f}_{j}")])
            for j in ("mcp", "pip")
        )
        > MOVING
    ]
    if not moving:
        moving = [kp[names.index("middle_tip")]]
    return 0.5 * (thumb + np.mean(moving, axis=0))


def pre_index(hand, path: np.ndarray, phase: np.ndarray) -> int:
    """The frame of the most open posture (least finger MCP + PIP flexion) before
    :data:`PRE_PHASE_MAX`."""
    cols = [
        i
        for i, n in enumerate(hand.joint_names)
        if n.endswith(("_mcp", "_pip")) and not n.startswith("thumb")
    ]
    flex = path[:, cols].sum(axis=1)
    early = np.flatnonzero(phase <= PRE_PHASE_MAX)
    return int(early[np.argmin(flex[early])])


class PrimitivesPlanner(ClosingPlanner):
    """Seed 003's hand primitives as a planner (module docstring).

    Parameters
    ----------
    model : a primitives model file (``handsim primitives fit``); None: the shipped one.
    k, basis : the synergy basis the grasps are scored and simulated in (its first
        synergy is the simulator's squeeze); the movement itself lives in the model's
        primitives.
    n_candidates : executions at most (placements × trajectory draws).
    clearance : the pre-grasp posture's clearance before the approach (m).
    squeeze : how far past the predicted final posture the closing reference goes,
        as a share of the pre-grasp → final travel (fingers stop at contact).
    sample_sd : scale of the trajectory draws, in predictive standard deviations.
    close_step : path-parameter step of the closing (the path runs over 1 + squeeze).
    mu, contact_model : friction coefficient and contact model of the grasps.
    placement : ``"search"`` (the GP mean's movement at every palm placement of
        :data:`handsim.sim.placement.SEARCH_GRID`) or ``"rule"`` (the category's
        approach rule and the candidates of the module docstring; ``n_candidates``,
        ``clearance``, ``squeeze``, ``sample_sd`` and ``close_step`` apply to it only).
    reach : with ``placement="search"``, how far the fingers may close toward and past
        the predicted final posture, as a multiple of the pre-grasp → final travel.
    fallback : with ``placement="search"``, search again by :data:`FALLBACK_PASSES`
        while fewer than ``n_grasps`` grasps are force closure (a single pass where the
        first finds them).
    """

    name = "primitives"
    rules: ClassVar[dict[str, Rule]] = {
        "model": Rule("str", optional=True),
        "k": K,
        "basis": Rule("str"),
        "n_candidates": Int(1),
        "clearance": Float(0.0, unit="m"),
        "squeeze": Float(0.0),
        "sample_sd": Float(0.0),
        "close_step": Positive(),
        "mu": MU,
        "contact_model": CONTACT_MODEL,
        "placement": Choice(*PLACEMENTS),
        "reach": Float(1.0),
        "fallback": Rule("bool"),
    }

    def __init__(
        self,
        *,
        model: str | None = None,
        k: int = 4,
        basis: str = "santello",
        n_candidates: int = 8,
        clearance: float = 0.003,
        squeeze: float = 1.0,
        sample_sd: float = 1.0,
        close_step: float = 0.04,
        mu: float = DEFAULT_MU,
        contact_model: str = "hard",
        placement: str = "search",
        reach: float = 1.5,
        fallback: bool = True,
    ):
        self.model = model
        self.k = k
        self.basis = basis
        self.n_candidates = n_candidates
        self.clearance = clearance
        self.squeeze = squeeze
        self.sample_sd = sample_sd
        self.close_step = close_step
        self.mu = mu
        self.contact_model = contact_model
        self.placement = placement
        self.reach = reach
        self.fallback = fallback

    def _settings(self) -> CloseSettings:
        return replace(CloseSettings(), close_step=self.close_step, close_span=1.0 + self.squeeze)

    def _place(self, hand, obj, rule: Approach, axes, flip, q_pre, q_final) -> np.ndarray:
        """object_from_palm of the pre-grasp: rule orientation, grasp point on the
        object's centre, backed off until the pre-grasp posture clears the object."""
        t = np.eye(4)
        t[:3, :3] = palm_rotation(axes, rule.orient, flip)
        t[:3, 3] = -t[:3, :3] @ grasp_point(hand, rule, q_pre, q_final)
        back = t[:3, 2] * RETREAT_STEP  # palm +z: away from the object
        for _ in range(RETREAT_STEPS):
            if min_clearance(hand, obj, q_pre, t) > self.clearance:
                break
            t[:3, 3] += back
        return t

    def _execute_path(self, hand, obj, run, path_basis: PathBasis, t_pre: np.ndarray):
        """Approach and closing along the path; ``((t, CloseResult, Contacts), "")`` or
        ``(None, reason)``."""
        q_pre, _ = path_basis.to_joints(np.zeros(1))
        t_contact, why = approach(hand, obj, q_pre, t_pre, run.settings)
        if t_contact is None:
            return None, why
        result = close_hand(
            hand, obj, path_basis, np.zeros(1), t_contact, -np.ones(1), run.settings
        )
        contacts = extract_contacts(
            hand, obj, result, t_contact, run.settings, run.mu, run.contact_model
        )
        if contacts.n < 3:
            return None, f"closing made {contacts.n} contact(s), need >= 3"
        if not opposition(contacts):
            return None, "no thumb opposition among the contacts"
        if result.penetration > run.settings.max_penetration + 1e-6:
            return None, f"penetration {result.penetration * 1e3:.2f} mm after closing"
        return (t_contact, result, contacts), ""

    def _candidate(self, hand, obj, pred, prim, axes, i, rng):
        """The i-th candidate's path and pre-grasp pose, and its record's scores."""
        phase = np.linspace(0.0, 1.0, N_FRAMES)
        offset = None
        if i >= len(FLIPS):
            offset = rng.normal(scale=self.sample_sd, size=pred.mean.shape[1])[None, :] * pred.sd
        path = prim.to_joints(pred.dense(phase, offset))
        j = pre_index(hand, path, phase)
        basis = PathBasis(path[j:], hand.lower, hand.upper)
        t_pre = self._place(
            hand, obj, APPROACH[pred.category], axes, FLIPS[i % len(FLIPS)], path[j], path[-1]
        )
        return basis, t_pre, {"candidate": float(i), "pre_phase": float(phase[j])}

    def plan(self, hand, obj, n_grasps: int, seed: int) -> PlanResult:
        """Ranked grasps (best first), with the reason when fewer than ``n_grasps``.

        Long because the four steps of the module docstring read top to bottom; split,
        they would pass a dozen locals between them."""
        n_grasps = check_n_grasps(n_grasps)
        self.check_params()
        t_start = time.perf_counter()
        too = size_reason(obj)
        if too:
            return PlanResult((), too)
        run = replace(self._new_run(), settings=self._settings())
        model = resolve_model(self.model)
        prim = model.primitives
        descriptor = getattr(obj, "descriptor", None) or describe(obj.mesh.convex_hull)
        features = shape_features(obj.mesh, descriptor)
        pred = model.predict(features)
        if self.placement == "search":
            return self._plan_search(hand, obj, run, pred, prim, n_grasps, t_start)
        axes, _ = object_frame(obj)
        rng = np.random.default_rng(seed)
        predict_time = time.perf_counter() - t_start
        found: list[tuple] = []
        reasons: dict[str, int] = {}
        for i in range(self.n_candidates):
            if sum(bool(f[4].force_closure) for f in found) >= n_grasps:
                break
            t0 = time.perf_counter()
            path_basis, t_pre, scores = self._candidate(hand, obj, pred, prim, axes, i, rng)
            executed, why = self._execute_path(hand, obj, run, path_basis, t_pre)
            if executed is None:
                reasons[why] = reasons.get(why, 0) + 1
                continue
            report = self._score(hand, obj, run, *executed)
            found.append((path_basis, t_pre, executed, scores, report, time.perf_counter() - t0))
        found.sort(key=lambda f: (bool(f[4].force_closure), *self._key(f[4])), reverse=True)
        grasps: list[Grasp] = []
        for path_basis, t_pre, executed, scores, report, dt in found:
            if len(grasps) >= n_grasps:
                break
            tc = time.perf_counter()
            certified, pen, why = certify(
                hand,
                obj,
                path_basis,
                executed,
                np.zeros(1),
                run.settings,
                run.mu,
                run.contact_model,
            )
            if certified is None:
                reasons[why] = reasons.get(why, 0) + 1
                continue
            if certified[0] is not executed[0]:  # pushed out: contacts and scores change
                report = self._score(hand, obj, run, *certified)
            grasp = self._record(
                hand,
                obj,
                run,
                pred,
                path_basis,
                t_pre,
                certified,
                report,
                scores,
                (predict_time, dt, time.perf_counter() - tc),
                pen.depth,
            )
            grasps.append(self._complete(hand, obj, run, grasp))
        detail = "; ".join(f"{why} ({n}x)" for why, n in sorted(reasons.items()))
        none = f"no grasp from {self.n_candidates} candidates (category {pred.category}): {detail}"
        return self._result(grasps, n_grasps, none, pred, t_start)

    def _plan_search(self, hand, obj, run, pred, prim, n_grasps: int, t_start: float):
        """``placement="search"``: the GP mean's movement, pre-grasp to final posture,
        executed at every placement of the search grid (:mod:`handsim.sim.placement`)."""
        phase = np.linspace(0.0, 1.0, N_FRAMES)
        path = prim.to_joints(pred.dense(phase))
        j = pre_index(hand, path, phase)
        q_pre, q_final = path[j], path[-1]
        predict_time = time.perf_counter() - t_start
        t0 = time.perf_counter()
        fields = {
            "mu": run.mu,
            "contact_model": run.contact_model,
            "basis": str(self.basis),
            "k": run.basis.k,
        }
        tol = min(SEARCH_TOL, run.settings.max_penetration)
        passes = [(self.reach, SEARCH_GAP)]
        if self.fallback:
            passes += [p for p in FALLBACK_PASSES if p != passes[0]]
        found: list[Grasp] = []
        for reach, gap in passes:
            if sum(bool(g.metrics.force_closure) for g in found) >= n_grasps:
                break
            found += search_grasps(
                hand, obj, q_final, n_grasps, tol=tol, complete=False, reach=reach, gap=gap,
                q_from=q_pre, planner=self.name, fields=fields,
            )  # fmt: skip
        # best first over the passes (a stable sort: a pass's own order is kept)
        found.sort(key=lambda g: (not g.metrics.force_closure, -self._key(g.metrics)[0]))
        found = found[:n_grasps]
        search_time = time.perf_counter() - t0
        z_of = run.basis.to_synergy
        grasps = []
        params = self.get_params()
        for g in found:
            placed = {
                k: float(g.params[k])
                for k in ("normal_axis", "turn_deg", "palm_x", "palm_y", "gap", "reach")
            }
            report = g.metrics  # the ranking metrics; _complete evaluates the rest
            key = self._key(report)
            pre = StageRecord(
                "pre_grasp",
                g.object_from_palm,
                q_pre,
                z_of(q_pre),
                {"pre_phase": float(phase[j]), "category": float(pred.category),
                 "mean_sd": float(pred.sd.mean()), **placed},
                predict_time,
            )  # fmt: skip
            contact = StageRecord(
                "contact",
                g.object_from_palm,
                g.q,
                z_of(g.q),
                {"n_contacts": float(g.contacts.n), "penetration_mm": g.penetration * 1e3,
                 "epsilon_l1": key[0], "gws_volume": key[1]},
                search_time,
            )  # fmt: skip
            fc = StageRecord(
                "force_closure",
                g.object_from_palm,
                g.q,
                z_of(g.q),
                {"epsilon_l1": key[0], "gws_volume": key[1],
                 "force_closure": float(bool(report.force_closure))},
                0.0,
            )  # fmt: skip
            g = replace(
                g,
                params=params,  # the grid values are in the pre-grasp record's scores
                z=z_of(g.q),
                trace=(pre, contact, fc),
                stage_times={"pre_grasp": predict_time, "contact": search_time,
                             "force_closure": 0.0},
            )  # fmt: skip
            grasps.append(self._complete(hand, obj, run, g))
        none = (
            f"no placement of the search grid gives {MIN_CONTACTS} contacts within "
            f"{tol * 1e3:.0f} mm of exact non-penetration in {len(passes)} passes "
            f"(category {pred.category})"
        )
        return self._result(grasps, n_grasps, none, pred, t_start)

    @staticmethod
    def _result(grasps: list, n_grasps: int, none: str, pred, t_start: float) -> PlanResult:
        """The PlanResult of either placement; ``none``: the reason when no grasp."""
        reason = ""
        if not grasps:
            reason = none
        elif len(grasps) < n_grasps:
            reason = f"found {len(grasps)} of {n_grasps} grasps"
        log.info(
            "primitives planner: %d grasps in %.2f s", len(grasps), time.perf_counter() - t_start
        )
        return PlanResult(tuple(grasps), reason, {"category": float(pred.category)})

    def _record(
        self, hand, obj, run, pred, path_basis, t_pre, executed, report, scores, times, depth
    ):
        """The Grasp of an executed candidate, with its three-stage trace."""
        t_contact, result, contacts = executed
        predict_time, execute_time, certify_time = times
        q_pre = path_basis.path[0]
        z_of = run.basis.to_synergy
        key = self._key(report)
        pre = StageRecord(
            "pre_grasp",
            t_pre,
            q_pre,
            z_of(q_pre),
            {**scores, "category": float(pred.category), "mean_sd": float(pred.sd.mean())},
            predict_time,
        )
        contact = StageRecord(
            "contact",
            t_contact,
            result.q,
            z_of(result.q),
            {
                "n_contacts": float(contacts.n),
                "penetration_mm": result.penetration * 1e3,
                "epsilon_l1": key[0],
                "gws_volume": key[1],
            },
            execute_time,
        )
        fc = StageRecord(
            "force_closure",
            t_contact,
            result.q,
            z_of(result.q),
            {
                "epsilon_l1": key[0],
                "gws_volume": key[1],
                "force_closure": float(bool(report.force_closure)),
            },
            certify_time,
        )
        return self._grasp(
            hand,
            obj,
            run,
            object_from_palm=t_contact,
            q=result.q,
            z=z_of(result.q_ref),
            object_from_pregrasp=t_pre,
            q_pregrasp=q_pre,
            contacts=contacts,
            metrics=report,
            penetration=depth,
            trace=(pre, contact, fc),
            stage_times={
                "pre_grasp": predict_time,
                "contact": execute_time,
                "force_closure": certify_time,
            },
        )
