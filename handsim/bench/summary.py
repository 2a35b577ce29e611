"""summary.csv and summary.md: per planner × object and per planner overall.

Rates: ``force_closure_rate`` over the grasps returned; ``top1_sim_success`` and
``topk_sim_success`` over trials (a trial that found no grasp or failed counts as a
failure; empty when the protocol is ``none``), each with its spread over seeds: the
sample standard deviation of the per-seed rates (``*_seed_sd``; empty with one seed).
``top1_heldout_success``: the top grasp's held-out hold rate (its perturbed
re-validations on seeds no planner selects with, handsim.sim.robust), averaged over
trials (a trial without a grasp counts 0); empty when the run has no held-out grading.
Medians over the grasps that have the value; ``median_plan_time_s`` over trials.
``failures`` counts, by reason class, the trials that errored or found no grasp, grasp
rows that errored, grasps not in force closure and grasps that failed in physics.
"""

from __future__ import annotations

import csv
import io
import re
import statistics
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ALL = "ALL"
SUMMARY_COLUMNS = (
    "planner",
    "object",
    "trials",
    "grasps",
    "no_grasp",
    "errors",
    "force_closure_rate",
    "top1_force_closure_rate",
    "top1_sim_success",
    "top1_sim_success_seed_sd",
    "topk_sim_success",
    "topk_sim_success_seed_sd",
    "top1_heldout_success",
    "top1_heldout_success_seed_sd",
    "median_epsilon_l1",
    "median_epsilon_soc",
    "median_penetration_mm",
    "median_plan_time_s",
    "failures",
)
SUMMARY_TIMING = ("median_plan_time_s",)


def _float(v: Any) -> float | None:
    if v is None or v == "":
        return None
    return float(v)


def _bool(v: Any) -> bool | None:
    if v is None or v == "":
        return None
    if isinstance(v, bool):
        return v
    return str(v) == "True"


def reason_class(text: str) -> str:
    """A reason without its numbers and details, to count failures by kind:
    ``"object slipped"``, ``"plan: ValueError"``, ``"no grasp from N candidates"``."""
    text = " ".join(str(text).split())
    text = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "N", text)
    head = re.split(r"[(;]| under | by ", text)[0]
    parts = [p.strip() for p in head.split(":")]
    head = ": ".join(p for p in parts[:2] if p)
    return head.strip(" ,.-") or "unspecified"


def _median(values: list[float]) -> float | None:
    return float(statistics.median(values)) if values else None


def group_stats(rows: Sequence[dict[str, Any]], sim_on: bool) -> dict[str, Any]:
    """The summary numbers of one group of trials.csv rows."""
    trials: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        trials.setdefault((r["object"], r["seed"]), []).append(r)
    grasps = [r for r in rows if int(r["rank"]) >= 0]
    failures: Counter[str] = Counter()
    n_no_grasp = 0
    top1_ok = topk_ok = top1_fc = 0
    heldout = 0.0
    heldout_on = sim_on and any(_float(r.get("heldout_runs")) for r in rows)
    # seed -> [trials, top-1 successes, any successes, top-1 held-out rates]
    per_seed: dict[Any, list[float]] = {}
    plan_times = []
    for (_, seed), group in trials.items():
        counts = per_seed.setdefault(seed, [0, 0, 0, 0.0])
        counts[0] += 1
        group = sorted(group, key=lambda r: int(r["rank"]))
        first = group[0]
        t = _float(first.get("plan_time_s"))
        if t is not None:
            plan_times.append(t)
        if int(first["rank"]) < 0:
            if first["status"] == "no_grasp":
                n_no_grasp += 1
                failures[f"no grasp: {reason_class(first['error'])}"] += 1
            else:
                failures[reason_class(first["error"])] += 1
            continue
        top1_fc += bool(_bool(first.get("force_closure")))
        top1 = bool(_bool(first.get("sim_success")))
        topk = any(_bool(r.get("sim_success")) for r in group)
        rate = _float(first.get("heldout_success_rate")) or 0.0
        top1_ok += top1
        topk_ok += topk
        heldout += rate
        counts[1] += top1
        counts[2] += topk
        counts[3] += rate
    for r in grasps:
        if r["status"] == "error":
            failures[reason_class(r["error"])] += 1
        if _bool(r.get("force_closure")) is False:
            failures["not force closure"] += 1
        if _bool(r.get("sim_success")) is False:
            failures[f"sim: {reason_class(r.get('sim_reason') or r.get('sim_status'))}"] += 1
    n_trials = len(trials)
    fc = [_bool(r.get("force_closure")) for r in grasps]
    fc = [x for x in fc if x is not None]

    def med(col):
        return _median([v for v in (_float(r.get(col)) for r in grasps) if v is not None])

    def seed_sd(which: int, on: bool = sim_on) -> float | None:
        if not on or len(per_seed) < 2:
            return None
        return float(statistics.stdev(c[which] / c[0] for c in per_seed.values()))

    return {
        "trials": n_trials,
        "grasps": len(grasps),
        "no_grasp": n_no_grasp,
        "errors": sum(r["status"] == "error" for r in rows),
        "force_closure_rate": sum(fc) / len(fc) if fc else None,
        "top1_force_closure_rate": top1_fc / n_trials if n_trials else None,
        "top1_sim_success": top1_ok / n_trials if n_trials and sim_on else None,
        "top1_sim_success_seed_sd": seed_sd(1),
        "topk_sim_success": topk_ok / n_trials if n_trials and sim_on else None,
        "topk_sim_success_seed_sd": seed_sd(2),
        "top1_heldout_success": heldout / n_trials if n_trials and heldout_on else None,
        "top1_heldout_success_seed_sd": seed_sd(3, heldout_on),
        "median_epsilon_l1": med("epsilon_l1"),
        "median_epsilon_soc": med("epsilon_soc"),
        "median_penetration_mm": med("max_penetration_mm"),
        "median_plan_time_s": _median(plan_times),
        "failures": "; ".join(
            f"{k}: {n}" for k, n in sorted(failures.items(), key=lambda x: (-x[1], x[0]))
        ),
    }


def summarise(
    rows: Sequence[dict[str, Any]], planners: Sequence[str], objects: Sequence[str], sim_on: bool
) -> list[dict[str, Any]]:
    """Summary rows: each planner overall (object ``ALL``), then per object."""
    planners = list(planners) + sorted({r["planner"] for r in rows} - set(planners))
    objects = list(objects) + sorted({r["object"] for r in rows} - set(objects))
    out = []
    for planner in planners:
        mine = [r for r in rows if r["planner"] == planner]
        if mine:
            out.append({"planner": planner, "object": ALL, **group_stats(mine, sim_on)})
    for planner in planners:
        for obj in objects:
            mine = [r for r in rows if r["planner"] == planner and r["object"] == obj]
            if mine:
                out.append({"planner": planner, "object": obj, **group_stats(mine, sim_on)})
    return out


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def write_csv(path: Path, summary: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for row in summary:
        w.writerow(
            [
                "" if row[c] is None else (repr(row[c]) if isinstance(row[c], float) else row[c])
                for c in SUMMARY_COLUMNS
            ]
        )
    path.write_text(buf.getvalue(), encoding="utf-8")


SD = "_seed_sd"


def _cell(row: dict[str, Any], column: str) -> str:
    """The value, with ``± sd over seeds`` where the summary has that spread."""
    text = _fmt(row[column])
    sd = row.get(column + SD)
    return f"{text} ± {sd:.2f}" if text and sd is not None else text


def _table(rows: list[dict[str, Any]], columns: Sequence[str]) -> list[str]:
    # the headers are the summary.csv column names (README's results table uses them
    # too); a rate's sd over seeds (its *_seed_sd column) is shown in the same cell
    columns = [c for c in columns if not c.endswith(SD)]
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_cell(r, c) for c in columns) + " |")
    return lines


def write_markdown(
    path: Path, summary: list[dict[str, Any]], title: str, notes: Sequence[str] = ()
) -> None:
    numeric = [c for c in SUMMARY_COLUMNS if c != "failures"]
    overall = [r for r in summary if r["object"] == ALL]
    per_object = [r for r in summary if r["object"] != ALL]
    lines = [f"# {title}", ""]
    lines += [f"- {n}" for n in notes]
    lines += ["", "## Per planner", "", *_table(overall, numeric), ""]
    lines += ["## Per planner and object", "", *_table(per_object, numeric), ""]
    lines += ["## Failures by reason", ""]
    for r in summary:
        if r["failures"]:
            lines.append(f"- **{r['planner']} / {r['object']}**: {r['failures']}")
    if not any(r["failures"] for r in summary):
        lines.append("- none")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
