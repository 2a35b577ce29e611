"""Reference grasps by grasp type: consistent examples to train and judge the energy
planner within one grasp type, as seed 004 does with its human annotations.

The paper's references are consistent within a grasp type: the same type on every
object of its categories, on the same part of the object. Here each Feix grasp type's
hand-written rule (:data:`handsim.motion.postures.GRASP_RULES`: pre-shape, closing
target, where the object sits in the hand and how its principal axes lie) is closed
by the project's adaptive closing on each catalogue object of that type
(:data:`handsim.motion.taxonomy.GRASP_OBJECTS`), at each placement of
:data:`VARIANTS` — the rule's own and small moves of it in the palm plane — so the
references of one object differ by a few millimetres, those of one type share a hand
shape, and all are aligned to the object's principal frame.

Every candidate is certified in exact geometry (:func:`handsim.penetration.penetration`,
≤ 1 mm) and judged by the strict disturb protocol (:func:`handsim.sim.validate.validate`,
default :class:`handsim.sim.config.SimConfig`); each record carries both in its
``source`` (``held``, ``verdict``, ``penetration_m``, ``force_closure``,
``epsilon_l1``). The reference set is the candidates that hold
(:func:`held_only`); the rest stay in the file so the within-type evaluation can be
run on the consistent set with and without the physics filter.

``handsim dataset references`` builds the shipped file
(``planners/data/energy_type_references.jsonl``); the same versions rebuild it bit for bit
with the simulator settings it was built with (:data:`SHIPPED_SIM`:
``handsim dataset references --sim solver_iterations=100``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.hand import load_hand
from handsim.motion.postures import close_rule
from handsim.motion.taxonomy import GRASP_IDS, GRASP_OBJECTS, check_grasp_id
from handsim.objects import load
from handsim.penetration import penetration
from handsim.pool import run_ordered
from handsim.quality import evaluate
from handsim.sim.config import SimConfig
from handsim.sim.validate import validate
from planners.closing import MAX_PENETRATION
from planners.dataset import AnnotatedGrasp, record_from_grasp

#: Placements per (type, object): (dx, dy, roll) of
#: :func:`handsim.motion.postures.close_rule` — the rule's own, the object's centre
#: 5 mm along each palm axis, and the object turned 10° either way about the palm normal.
#: The rule's clearance step then moves the object out along its retreat direction:
#: the palm normal for every placement but type 23's "between" (along palm y), where
#: the dy moves are partly undone and a dx move can end far from the rule's.
VARIANTS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0),
    (0.005, 0.0, 0.0),
    (-0.005, 0.0, 0.0),
    (0.0, 0.005, 0.0),
    (0.0, -0.005, 0.0),
    (0.0, 0.0, math.radians(10.0)),
    (0.0, 0.0, math.radians(-10.0)),
)

#: The shipped reference set.
DEFAULT_PATH = Path(__file__).resolve().parents[1] / "data" / "energy_type_references.jsonl"

#: The SimConfig fields, where they differ from today's defaults, that the shipped set
#: was judged with: 100 solver iterations, the default until the convergence study
#: (docs/simulation.md, "Convergence of the engine"; today's default is 400).
SHIPPED_SIM: Mapping[str, Any] = MappingProxyType({"solver_iterations": 100})

#: Modules a worker imports once (the fork server's preload).
PRELOAD = ("planners.energy.references",)


def sim_config(sim: Mapping[str, Any] | None = None) -> SimConfig:
    """The default SimConfig with the fields of ``sim`` changed (names checked)."""
    return SimConfig().replace(**dict(sim or {}))


def build_key(hand_name: str = "hand15", sim: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """What a journalled build's rows depend on besides the code: the placements, the
    hand and the simulator settings (a resumed build with others starts afresh)."""
    return {
        "variants": [list(v) for v in VARIANTS],
        "hand": hand_name,
        "sim": json.loads(json.dumps(sim_config(sim).to_dict(), default=str)),
    }


def parse_types(text: str | Iterable[int] | None) -> tuple[int, ...]:
    """Feix grasp numbers from ``"all"``/None, ``"1,24,13"`` or an iterable."""
    if text is None or text == "all":
        return GRASP_IDS
    items = text.split(",") if isinstance(text, str) else list(text)
    out = tuple(dict.fromkeys(check_grasp_id(str(i).strip()) for i in items if str(i).strip()))
    if not out:
        raise HandsimError(f"no grasp type in {text!r}; give Feix numbers 1..33 or 'all'")
    return out


def candidate(
    hand,
    grasp_id: int,
    object_name: str,
    variant: Sequence[float],
    config: SimConfig | None = None,
) -> AnnotatedGrasp:
    """One rule grasp of ``object_name`` at ``variant``, certified and judged (with
    ``config``, default the default SimConfig)."""
    spec = f"ycb:{object_name}"
    rule = close_rule(hand, grasp_id, object_name, offset=variant)
    obj = load(spec)
    grasp = Grasp(
        object_from_palm=rule.object_from_palm,
        q=rule.q,
        q_pregrasp=rule.q_pre,
        contacts=rule.contacts,
        planner="rule",
        object_spec=spec,
        hand=hand.name,
    )
    depth = penetration(hand, obj, rule.q, rule.object_from_palm).depth
    source: dict[str, Any] = {
        "generator": "handsim.motion.postures rule",
        "variant": [round(float(v), 6) for v in variant],
        "status": rule.status,
        "penetration_m": round(float(depth), 6),
    }
    if rule.contacts is None or rule.contacts.n == 0:
        verdict, held, fc, eps = "no contact", False, False, 0.0
    else:
        grasp = replace(grasp, metrics=evaluate(hand, obj, grasp))
        fc = bool(grasp.metrics.force_closure)
        eps = float(grasp.metrics.epsilon_l1 or 0.0)
        if depth > MAX_PENETRATION:
            verdict, held = f"penetrates {depth * 1e3:.2f} mm in exact geometry", False
        else:
            result = validate(hand, obj, grasp, protocol="disturb", seed=0, config=config)
            held, verdict = bool(result.success), result.reason or "held"
    source |= {"force_closure": fc, "epsilon_l1": round(eps, 6), "held": held}
    source["verdict"] = verdict
    return replace(record_from_grasp(grasp, spec, source), grasp_type=grasp_id)


def pair_records(
    grasp_id: int,
    object_name: str,
    hand_name: str = "hand15",
    sim: Mapping[str, Any] | None = None,
) -> list[dict]:
    """The JSON records of every :data:`VARIANTS` placement of one (type, object),
    judged with the default SimConfig changed by ``sim``."""
    hand, config = load_hand(hand_name), sim_config(sim)
    return [candidate(hand, grasp_id, object_name, v, config).to_json() for v in VARIANTS]


def pairs(types: Sequence[int]) -> list[tuple[int, str]]:
    return [(g, o) for g in types for o in GRASP_OBJECTS[g]]


def build(
    types: Sequence[int],
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    done: dict[tuple[int, str], list[dict]] | None = None,
    on_pair: Callable[[int, str, list[dict]], None] | None = None,
    sim: Mapping[str, Any] | None = None,
) -> list[dict]:
    """The records of every (type, object) pair of ``types``, in type then
    :data:`GRASP_OBJECTS` order whatever the number of workers; ``done`` holds pairs
    already built (not run again), ``on_pair`` is called as each new pair finishes;
    ``sim`` changes SimConfig fields of every verdict."""
    sim = dict(sim or {})
    sim_config(sim)  # names and values checked before any worker starts
    tasks = {key: (*key, "hand15", sim) for key in pairs(types)}
    done = done or {}
    n_todo, n_new = sum(k not in done for k in tasks), 0

    def finished(key: tuple[int, str], rows: list[dict]) -> None:
        nonlocal n_new
        n_new += 1
        if on_pair is not None:
            on_pair(key[0], key[1], rows)
        if progress is not None:
            progress(n_new, n_todo)

    results = run_ordered(pair_records, tasks, workers, PRELOAD, done, finished)
    return [row for rows in results.values() for row in rows]


def held_only(records: Iterable[AnnotatedGrasp]) -> list[AnnotatedGrasp]:
    """The reference set: the records whose grasp held under the strict protocol."""
    return [r for r in records if r.source.get("held")]


def by_type(records: Iterable[AnnotatedGrasp]) -> dict[int, list[AnnotatedGrasp]]:
    """Records grouped by grasp type (unlabelled records are an error)."""
    out: dict[int, list[AnnotatedGrasp]] = {}
    for r in records:
        if r.grasp_type is None:
            raise HandsimError(f"a record of {r.object_key} has no grasp_type")
        out.setdefault(r.grasp_type, []).append(r)
    return dict(sorted(out.items()))
