"""Building datasets from planned and simulated grasps: annotated grasps (the energy
planner's training data), optionally kept only when they hold in physics, and the
robustness table (features and strict verdicts, handsim.robustness's training data).
Composition layer: it plans (planners, via handsim.pipeline) and simulates
(handsim.sim)."""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from handsim import pipeline, robustness
from handsim.bench.executor import PRELOAD
from handsim.errors import HandsimError
from handsim.hand import KEYPOINT_NAMES, load_hand
from handsim.objects import load
from handsim.pool import run_ordered
from handsim.sim.validate import validate as sim_validate
from planners.dataset import AnnotatedGrasp, record_from_grasp


def _num(v) -> float | None:
    return None if v is None else float(v)


def _jsonable(v) -> bool:
    try:
        json.dumps(v)
    except TypeError:
        return False
    return True


log = logging.getLogger(__name__)


def build(
    hand,
    objects: Sequence[str],
    planner: str = "synergy",
    n_per_object: int = 4,
    seed: int = 0,
    validate: bool = False,
    force_closure_only: bool = False,
    planner_params: dict[str, Any] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[AnnotatedGrasp]:
    """Annotated grasps of ``objects`` (specs) planned by ``planner`` (any name
    :func:`handsim.pipeline.get` takes).

    With ``validate`` only grasps that pass :func:`handsim.sim.validate.validate`
    (disturb protocol) are kept; with ``force_closure_only`` only force-closure grasps.
    ``progress(spec, kept, planned)`` is called per object.
    """
    if not isinstance(n_per_object, int) or n_per_object < 1:
        raise HandsimError(f"n_per_object must be a positive integer, got {n_per_object!r}")
    p = pipeline.get(planner, **(planner_params or {}))
    records: list[AnnotatedGrasp] = []
    for i, spec in enumerate(objects):
        obj = load(spec)
        t0 = time.perf_counter()
        try:
            grasps = list(p.plan(hand, obj, n_per_object, seed + i))
        except HandsimError as exc:  # one bad object must not end the build
            log.warning("dataset: %s: planner failed: %s", spec, exc)
            grasps = []
        plan_s = time.perf_counter() - t0
        kept = 0
        for rank, g in enumerate(grasps):
            src: dict[str, Any] = {
                "planner": planner,
                "params": {k: v for k, v in p.get_params().items() if _jsonable(v)},
                "seed": seed + i,
                "rank": rank,
                "plan_time_s": round(plan_s, 3),
                "epsilon_l1": _num(g.metrics.epsilon_l1 if g.metrics else None),
                "force_closure": bool(g.metrics.force_closure if g.metrics else False),
            }
            if force_closure_only and not src["force_closure"]:
                continue
            if validate:
                res = g.sim  # a "-physics" planner's own check
                if res is None or res.protocol != "disturb":
                    res = sim_validate(hand, obj, g, protocol="disturb", seed=0)
                src["validated"] = {
                    "protocol": "disturb",
                    "success": bool(res.success),
                    "status": res.status,
                    "displacement_mm": {k: float(v) for k, v in res.displacement_mm.items()},
                }
                if not res.success:
                    continue
            rec = record_from_grasp(g, obj.spec or spec, src)
            if all(isinstance(rec.assignment(pt), str) for pt in KEYPOINT_NAMES):
                continue
            records.append(rec)
            kept += 1
        if progress is not None:
            progress(spec, kept, len(grasps))
        log.info("dataset: %s: kept %d of %d grasps", spec, kept, len(grasps))
    return records


def robustness_rows(
    hand_name: str,
    spec: str,
    planner: str = "synergy",
    budget: int = 8,
    seed: int = 0,
    planner_params: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """One object's rows of the robustness table: ``budget`` grasps planned by
    ``planner`` (ranked by the planner itself), each with its
    :func:`handsim.robustness.grasp_features` and its strict ``disturb`` verdict."""
    hand = load_hand(hand_name)
    obj = load(spec)
    p = pipeline.get(planner, **(planner_params or {}))
    try:
        grasps = list(p.plan(hand, obj, budget, seed))
    except HandsimError as exc:  # one bad object must not end the build
        log.warning("robustness: %s: planner failed: %s", spec, exc)
        return []
    edges = robustness.sharp_edges(obj.mesh)
    rows = []
    for rank, g in enumerate(grasps):
        if g.metrics is None or g.contacts is None or g.contacts.n == 0:
            continue
        res = sim_validate(hand, obj, g, protocol="disturb", seed=0)
        row: dict[str, Any] = {"planner": planner, "hand": hand_name, "object": spec}
        row.update({"seed": seed, "rank": rank})
        row.update({k: round(v, 6) for k, v in robustness.grasp_features(g, obj, edges).items()})
        row["held"] = int(bool(res.success))
        row["max_disp_mm"] = round(max(res.displacement_mm.values(), default=math.nan), 2)
        row["max_rot_deg"] = round(max(res.rotation_deg.values(), default=math.nan), 2)
        rows.append(row)
    return rows


def robustness_table(
    hand_name: str,
    objects: Sequence[str],
    seeds: Sequence[int],
    planner: str = "synergy",
    budget: int = 8,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    done: dict[tuple[str, int], list[dict[str, Any]]] | None = None,
    on_task: Callable[[str, int, list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """:func:`robustness_rows` of every object and seed, in that order whatever the
    number of worker processes; ``progress(done, total)`` per task. ``done`` holds the
    rows of (object, seed) tasks already run (they are not run again);
    ``on_task(spec, seed, rows)`` is called as each new task finishes (to save it)."""
    tasks = {(spec, s): (hand_name, spec, planner, budget, s) for spec in objects for s in seeds}
    done = done or {}
    n_todo, n_new = sum(k not in done for k in tasks), 0

    def finished(key: tuple[str, int], rows: list[dict[str, Any]]) -> None:
        nonlocal n_new
        n_new += 1
        if on_task is not None:
            on_task(key[0], key[1], rows)
        if progress is not None:
            progress(n_new, n_todo)

    results = run_ordered(robustness_rows, tasks, workers, PRELOAD, done, finished)
    return [row for rows in results.values() for row in rows]
