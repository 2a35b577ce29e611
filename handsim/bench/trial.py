"""One benchmark trial: load → plan → evaluate each grasp → validate it in physics.

:func:`run_trial` runs in a worker process and never raises: a failing stage becomes
``status = "error"`` with the stage and the exception in ``error``. A trial that
fails before it has grasps (object, planner) writes one row with rank -1; a grasp
whose evaluation or simulation fails gets its own error row and the others go on.
The hands (one per model name) and the last few objects are cached per worker process.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import time
import traceback
from typing import Any

from handsim import numerics
from handsim.bench.config import make_planner, sim_config
from handsim.bench.jobs import Job
from handsim.hand import DEFAULT_HAND, load_hand
from handsim.objects import catalogue, load
from handsim.penetration import penetration
from handsim.quality import clear_compiled_problems, evaluate
from handsim.sim import robust
from handsim.sim.validate import validate

log = logging.getLogger(__name__)

ERROR_CHARS = 400


@functools.cache
def get_hand(name: str = DEFAULT_HAND):
    """The hand model ``name`` (urdf/<name>), loaded once per worker process."""
    return load_hand(name)


@functools.lru_cache(maxsize=4)
def get_object(spec: str, scale: float):
    return load(spec, scale=scale)


def fresh_solver_state() -> None:
    """Drop handsim.quality's compiled cvxpy problems before a trial.

    Re-solving a cached problem warm-starts from the previous solution, so ε_SOC and
    the grip force of a grasp changed in the 12th digit with the trials a worker had
    run before: trials.csv then depended on the scheduling. Recompiling costs about
    0.1 s per trial and makes every trial a function of its job alone.
    """
    clear_compiled_problems()


@functools.cache
def worker_numerics() -> dict[str, Any]:
    """This worker's BLAS kernels and NumPy dispatch (handsim.numerics.info)."""
    return numerics.info()


def object_family(spec: str) -> str:
    """Shape family of a spec: the catalogue tag, ``pybullet`` or ``mesh``."""
    if spec.startswith("ycb:"):
        try:
            return catalogue.find(spec.split(":", 1)[1]).tag
        except Exception:  # the catalogue is read at config time; be lenient here
            return "ycb"
    return "pybullet" if spec.startswith("pybullet:") else "mesh"


def error_text(stage: str, exc: BaseException) -> str:
    text = f"{stage}: {type(exc).__name__}: {exc}"
    text = " ".join(text.split())
    return text if len(text) <= ERROR_CHARS else text[: ERROR_CHARS - 3] + "..."


def _num(x: Any) -> float | None:
    if x is None:
        return None
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def base_row(job: Job, family: str) -> dict[str, Any]:
    return {
        "object": job.object,
        "planner": job.planner,
        "seed": job.seed,
        "object_family": family,
        "sim_status": "off" if job.protocol == "none" else "",
    }


def error_row(job: Job, family: str, message: str, status: str = "error") -> dict[str, Any]:
    """The single row of a trial that has no grasp (rank -1)."""
    return {**base_row(job, family), "rank": -1, "status": status, "error": message, "n_grasps": 0}


def quality_columns(report) -> dict[str, Any]:
    d = report.to_dict()
    return {
        "force_closure": bool(d.get("force_closure")),
        "epsilon_l1": _num(d.get("epsilon_l1")),
        "epsilon_soc": _num(d.get("epsilon_soc")),
        "gws_volume": _num(d.get("gws_volume")),
        "closure_margin": _num(d.get("closure_margin")),
        "n_contacts": int(d.get("n_contacts") or 0),
        "min_grip_force_n": _num(d.get("min_grip_force_n")),
        "synergy_feasible": d.get("synergy_feasible"),
        "synergy_margin_n": _num(d.get("synergy_margin_n")),
    }


def sim_columns(result) -> dict[str, Any]:
    disp = list((result.displacement_mm or {}).values())
    rot = list((result.rotation_deg or {}).values())
    return {
        "sim_status": result.status,
        "sim_success": bool(result.success),
        "sim_reason": result.reason,
        "sim_max_disp_mm": _num(max(disp)) if disp else None,
        "sim_max_rot_deg": _num(max(rot)) if rot else None,
        "sim_max_penetration_mm": _num(result.max_penetration_mm),
        "sim_n_contacts": int(result.n_contacts),
        "sim_time_s": float(result.wall_time_s),
    }


def heldout_columns(job: Job, hand, obj, grasp) -> dict[str, Any]:
    """The held-out grading of a trial's top grasp: ``job.heldout["runs"]`` perturbed
    executions (handsim.sim.robust) on the grading seeds of the trial's object and seed
    (the same for every planner; no planner selects with them); the rate at which it
    held and their total wall time."""
    seeds = robust.grading_seeds(job.object, job.seed, job.heldout["runs"])
    t0 = time.perf_counter()
    results = robust.perturbed_verdicts(
        hand,
        obj,
        grasp,
        seeds,
        protocol=job.protocol,
        config=sim_config(job.sim),
        pose_noise_m=job.heldout["pose_noise_m"],
        pose_noise_rad=job.heldout["pose_noise_rad"],
    )
    return {
        "heldout_runs": len(results),
        "heldout_success_rate": robust.hold_rate(results),
        "heldout_time_s": time.perf_counter() - t0,
    }


def planned_penetration_mm(hand, obj, grasp) -> float:
    """Deepest penetration (mm) of the planned pose in exact geometry: the grasp's own
    certificate, or measured here (handsim.penetration) for a grasp without one."""
    if grasp.penetration is not None:
        return grasp.penetration_mm
    return penetration(hand, obj, grasp.q, grasp.object_from_palm).depth_mm


def grasp_row(job: Job, family: str, hand, obj, grasp, rank: int, n: int, plan_time: float):
    row = {
        **base_row(job, family),
        "rank": rank,
        "status": "ok",
        "error": "",
        "n_grasps": n,
        "plan_time_s": plan_time,
        "eval_time_s": 0.0,
        "sim_time_s": 0.0,
    }
    errors = []
    try:
        report = grasp.metrics
        if report is None:
            t0 = time.perf_counter()
            report = evaluate(hand, obj, grasp)
            row["eval_time_s"] = time.perf_counter() - t0
        row.update(quality_columns(report))
    except Exception as exc:
        log.debug("evaluate failed: %s", traceback.format_exc())
        errors.append(error_text("evaluate", exc))
    try:
        row["max_penetration_mm"] = planned_penetration_mm(hand, obj, grasp)
    except Exception as exc:
        log.debug("penetration failed: %s", traceback.format_exc())
        errors.append(error_text("penetration", exc))
    if job.protocol != "none":
        try:
            result = grasp.sim
            if result is None or result.protocol != job.protocol:
                # A "-physics" planner already simulated this grasp with the same
                # protocol and this sweep's SimConfig, no pose noise: reuse the verdict.
                result = validate(
                    hand,
                    obj,
                    grasp,
                    protocol=job.protocol,
                    seed=job.seed,
                    config=sim_config(job.sim),
                )
            row.update(sim_columns(result))
        except Exception as exc:
            log.debug("validate failed: %s", traceback.format_exc())
            errors.append(error_text("validate", exc))
            row["sim_status"] = "error"
        if rank == 0 and job.heldout.get("runs"):
            try:
                row.update(heldout_columns(job, hand, obj, grasp))
            except Exception as exc:
                log.debug("held-out validation failed: %s", traceback.format_exc())
                errors.append(error_text("held-out validate", exc))
    if errors:
        row["status"] = "error"
        row["error"] = "; ".join(errors)
    return row


def run_trial(job: Job) -> dict[str, Any]:
    """Rows (and the grasps' arrays) of one trial; never raises."""
    t_start = time.perf_counter()
    family = object_family(job.object)
    out: dict[str, Any] = {
        "index": job.index,
        "key": job.key,
        "grasps": [],
        "pid": os.getpid(),
        "numerics": worker_numerics(),
    }
    fresh_solver_state()
    try:
        hand = get_hand(job.hand)
    except Exception as exc:
        out["rows"] = [error_row(job, family, error_text("load hand", exc))]
        return out
    try:
        obj = get_object(job.object, job.scale)
    except Exception as exc:
        out["rows"] = [error_row(job, family, error_text("load object", exc))]
        return out
    try:
        planner = make_planner(job.target, job.params, job.sim)
        t0 = time.perf_counter()
        found = planner.plan(hand, obj, job.n_grasps, job.seed)
        grasps = list(found)
        plan_time = time.perf_counter() - t0
    except Exception as exc:
        log.debug("plan failed: %s", traceback.format_exc())
        out["rows"] = [error_row(job, family, error_text("plan", exc))]
        return out
    if not grasps:
        reason = found.reason or "no reason given"
        row = error_row(job, family, " ".join(str(reason).split()), "no_grasp")
        row["plan_time_s"] = plan_time
        out["rows"] = [row]
        return out
    rows = []
    for rank, grasp in enumerate(grasps):
        rows.append(grasp_row(job, family, hand, obj, grasp, rank, len(grasps), plan_time))
        out["grasps"].append(grasp.replace(object_spec=job.object))
    out["rows"] = rows
    out["wall_time_s"] = time.perf_counter() - t_start
    return out


def crash_result(job: Job, message: str) -> dict[str, Any]:
    """The result recorded for a trial whose worker died or timed out."""
    return {
        "index": job.index,
        "key": job.key,
        "grasps": [],
        "rows": [error_row(job, object_family(job.object), message)],
    }
