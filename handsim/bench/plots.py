"""PNG plots of a benchmark (matplotlib, Agg backend)."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

PLOTS = (
    "success_by_object.png",
    "epsilon_by_planner.png",
    "plan_time_vs_epsilon.png",
    "success_vs_grasps_tried.png",
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _float(v: Any) -> float | None:
    if v is None or v == "":
        return None
    x = float(v)
    return x if math.isfinite(x) else None


def pair_label(top1: float, anyk: float) -> str:
    """The label over a bar pair: "top-1 / any grasp", or one value when they agree."""
    return f"{top1:.2g}" if math.isclose(top1, anyk) else f"{top1:.2g} / {anyk:.2g}"


def success_within(
    rows: Sequence[dict[str, Any]], planner: str, column: str, ks: Sequence[int]
) -> tuple[list[float], int]:
    """For each k of ``ks``: the share of ``planner``'s trials in which one of the
    grasps of rank < k has ``column`` True; and the number of trials."""
    trials: dict[tuple, list[tuple[int, bool]]] = {}
    for r in rows:
        if r["planner"] == planner:
            ok = str(r.get(column)) == "True"
            trials.setdefault((r["object"], r["seed"]), []).append((int(r["rank"]), ok))
    if not trials:
        return [], 0
    rates = [
        sum(any(ok for rank, ok in t if 0 <= rank < k) for t in trials.values()) / len(trials)
        for k in ks
    ]
    return rates, len(trials)


def heldout_top1(rows: Sequence[dict[str, Any]], planner: str) -> float | None:
    """``planner``'s mean held-out hold rate of its top grasp over its trials (a trial
    without a grasp counts 0, as in the summary); None when no trial ran held-out
    validations."""
    trials: dict[tuple, float] = {}
    ran = False
    for r in rows:
        if r["planner"] != planner:
            continue
        key = (r["object"], r["seed"])
        trials.setdefault(key, 0.0)
        if str(r["rank"]) == "0" and _float(r.get("heldout_runs")):
            ran = True
            trials[key] = _float(r.get("heldout_success_rate")) or 0.0
    return sum(trials.values()) / len(trials) if ran else None


#: Widest figure (inches) of the per-object bars; more objects wrap onto new rows.
MAX_WIDTH_IN = 24.0


#: The summary column drawn as a black tick on each top-1 bar where the bench ran
#: held-out validations (handsim.sim.robust).
HELDOUT = "top1_heldout_success"


def _object_bars(ax, plt, objects, planners, by, top1: str, anyk: str, slots: int) -> None:
    """One row of grouped bars: per object, each planner's top-1 (solid) and any (pale),
    and a black tick at the held-out top-1 rate where the summary has one; ``slots``
    objects' room, so every row's bars are as wide."""
    width = 0.8 / max(1, len(planners))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ticked = False
    for i, planner in enumerate(planners):
        xs = [j + (i - (len(planners) - 1) / 2) * width for j in range(len(objects))]
        color = colors[i % len(colors)]
        cells = [by.get((planner, o)) or {} for o in objects]
        v1 = [c.get(top1) or 0.0 for c in cells]
        vk = [c.get(anyk) or 0.0 for c in cells]
        ax.bar(xs, vk, width, color=color, alpha=0.3)
        ax.bar(xs, v1, width, color=color, label=planner)
        held = [(x, _float(c.get(HELDOUT))) for x, c in zip(xs, cells, strict=True)]
        held = [(x, h) for x, h in held if h is not None]
        if held and top1 == "top1_sim_success":
            ax.hlines(
                [h for _, h in held],
                [x - 0.45 * width for x, _ in held],
                [x + 0.45 * width for x, _ in held],
                colors="black",
                linewidth=2,
                label=None if ticked else f"{HELDOUT} (tick)",
            )
            ticked = True
        for x, a, b in zip(xs, v1, vk, strict=True):
            ax.text(
                x,
                max(a, b) + 0.02,
                pair_label(a, b),
                ha="center",
                va="bottom",
                fontsize=6,
                rotation=90,
            )
    ax.set_xticks(range(len(objects)))
    labels = [o.split(":", 1)[-1].rsplit("/", 1)[-1] for o in objects]
    ax.set_xticklabels(labels, rotation=60, ha="right", fontsize=8)
    ax.set_xlim(-0.6, max(slots, len(objects), 1) - 0.4)
    ax.set_ylim(0, 1.3)
    ax.set_ylabel(f"{top1} (solid), {anyk} (pale)", fontsize=8)


def success_by_object(path: Path, summary: Sequence[dict[str, Any]], sim_on: bool) -> None:
    """Grouped bars per object and planner: ``top1_sim_success`` (solid) and
    ``topk_sim_success`` (pale, behind), labelled "top-1 / any" where they differ, with
    a black tick at ``top1_heldout_success`` where the bench ran held-out validations;
    ``top1_force_closure_rate`` and ``force_closure_rate`` without physics."""
    plt = _pyplot()
    rows = [r for r in summary if r["object"] != "ALL"]
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    objects = list(dict.fromkeys(r["object"] for r in rows))
    top1, anyk = (
        ("top1_sim_success", "topk_sim_success")
        if sim_on
        else ("top1_force_closure_rate", "force_closure_rate")
    )
    by = {(r["planner"], r["object"]): r for r in rows}
    # At most MAX_WIDTH_IN inches wide: many objects wrap onto further rows of bars.
    per_inch = 0.6 * max(1, len(planners))
    per_row = max(1, int(MAX_WIDTH_IN / per_inch))
    chunks = [objects[i : i + per_row] for i in range(0, len(objects), per_row)] or [[]]
    width_in = max(6.0, per_inch * len(chunks[0]))
    fig, axes = plt.subplots(len(chunks), 1, figsize=(width_in, 4.0 * len(chunks)), squeeze=False)
    for ax, chunk in zip(axes[:, 0], chunks, strict=True):
        _object_bars(ax, plt, chunk, planners, by, top1, anyk, len(chunks[0]))
    ax = axes[0, 0]
    what = "physics success" if sim_on else "force closure"
    ax.set_title(
        f"{what.capitalize()} per object and planner (labels: top-1 / any grasp)", fontsize=10
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def epsilon_by_planner(path: Path, rows: Sequence[dict[str, Any]], planners: Sequence[str]) -> None:
    """Box plots of the L1 epsilon of every returned grasp, per planner."""
    plt = _pyplot()
    data = []
    for planner in planners:
        eps = [
            _float(r["epsilon_l1"]) for r in rows if r["planner"] == planner and int(r["rank"]) >= 0
        ]
        data.append([e for e in eps if e is not None])
    fig, ax = plt.subplots(figsize=(max(4.0, 1.5 * len(planners)), 4.0))
    ax.boxplot([d if d else [math.nan] for d in data], showmeans=True)
    ax.set_xticks(range(1, len(planners) + 1))
    ax.set_xticklabels([f"{p}\n(n={len(d)})" for p, d in zip(planners, data, strict=True)])
    ax.set_ylabel("epsilon L1 (Ferrari-Canny, torques / L)")
    ax.set_title("Grasp quality per planner")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plan_time_vs_epsilon(
    path: Path, rows: Sequence[dict[str, Any]], planners: Sequence[str]
) -> None:
    """Scatter: plan time of the trial against the epsilon of its best grasp."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for planner in planners:
        pts = [
            (_float(r["plan_time_s"]), _float(r["epsilon_l1"]))
            for r in rows
            if r["planner"] == planner and str(r["rank"]) == "0"
        ]
        pts = [(t, e) for t, e in pts if t is not None and e is not None]
        ax.scatter(
            [t for t, _ in pts], [e for _, e in pts], label=f"{planner} (n={len(pts)})", s=18
        )
    ax.set_xlabel("plan time per trial (s)")
    ax.set_ylabel("epsilon L1 of the best grasp")
    ax.set_title("Plan time vs quality")
    if any(len(c.get_offsets()) for c in ax.collections):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def success_vs_grasps_tried(
    path: Path, rows: Sequence[dict[str, Any]], planners: Sequence[str], sim_on: bool
) -> None:
    """Per planner, the share of trials in which one of the first k grasps (k = 1, 2, …
    up to the grasps asked) held in physics (was force closure without physics); a
    trial without grasps counts as a failure. Where the bench ran held-out validations,
    a hollow diamond at k = 1 marks the top grasp's held-out rate."""
    plt = _pyplot()
    column = "sim_success" if sim_on else "force_closure"
    k_max = max([int(r["rank"]) + 1 for r in rows] + [1])
    ks = list(range(1, k_max + 1))
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    heldout = {p: heldout_top1(rows, p) if sim_on else None for p in planners}
    for planner in planners:
        rates, n = success_within(rows, planner, column, ks)
        if not n:
            continue
        held = heldout[planner]
        label = f"{planner} (n={n} trials)"
        if held is not None:
            label = f"{planner} (n={n} trials; held-out top-1 {held:.2g})"
        (line,) = ax.plot(ks, rates, marker="o", label=label)
        if held is not None:
            ax.plot([1], [held], marker="D", fillstyle="none", color=line.get_color())
        for k in (1, 3, 5):
            if k <= k_max:
                ax.annotate(
                    f"{rates[k - 1]:.2g}",
                    (k, rates[k - 1]),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=7,
                    color=line.get_color(),
                )
    ax.set_xticks(ks)
    ax.set_xlim(0.8, k_max + 0.4)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("grasps tried (the planner's first k, best first)")
    what = "held in physics" if sim_on else "force closure"
    ax.set_ylabel(f"share of trials: one of the first k {what}", fontsize=8)
    first = "top1_sim_success" if sim_on else "top1_force_closure_rate"
    title = f"Success against grasps tried (k = 1 is {first})"
    if any(h is not None for h in heldout.values()):
        title += f"\n(hollow diamond at k = 1: {HELDOUT})"
    ax.set_title(title, fontsize=10)
    if ax.lines:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(
    out_dir: Path,
    rows: Sequence[dict[str, Any]],
    summary: Sequence[dict[str, Any]],
    planners: Sequence[str],
    sim_on: bool,
) -> list[Path]:
    """Write :data:`PLOTS` into ``out_dir``; returns their paths."""
    planners = list(planners) + sorted({r["planner"] for r in rows} - set(planners))
    paths = [out_dir / name for name in PLOTS]
    success_by_object(paths[0], summary, sim_on)
    epsilon_by_planner(paths[1], rows, planners)
    plan_time_vs_epsilon(paths[2], rows, planners)
    success_vs_grasps_tried(paths[3], rows, planners, sim_on)
    return paths
