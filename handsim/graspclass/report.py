"""Files of ``handsim graspclass evaluate``: CSV tables, markdown summary, PNG plots.

- ``summary.csv`` / ``summary.md``: one row per problem × split × model.
- ``curves.csv`` + ``curves.png``: the CNN's accuracy every 100 iterations (Fig. 3).
- ``confusion.csv`` (long form: problem, split, model, level, true, predicted,
  count) and ``confusion_<problem>_<split>.png`` (the CNN, frames and trials).
- ``phase.csv`` + ``phase.png``: frame accuracy by tenth of the movement.
- ``synergy_variance.csv`` (Fig. 5b), ``synergy_r2_joint.csv``, ``synergy_r2_type.csv``
  and ``synergy_r2.png`` (the variance per component beside the R² per joint).
- ``manifest.json``: arguments, seed, versions, git commit, numerics.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from handsim.graspclass.evaluate import PHASES, Result
from handsim.graspclass.synergies import SynergyAnalysis
from handsim.motion.taxonomy import GRASP_NAMES
from handsim.motion.trials import HUST_JOINTS


def write_csv(rows: Sequence[dict], path: Path) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


def markdown_table(rows: Sequence[dict], columns: Sequence[str] | None = None) -> str:
    cols = list(columns or rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def _slug(text: str) -> str:
    return text.replace(" ", "")


def write_results(results: Sequence[Result], out: Path) -> list[Path]:
    """summary, curves, confusion and phase files of the classification results."""
    paths = [write_csv([r.row() for r in results], out / "summary.csv")]
    curves = [
        {
            "problem": r.problem,
            "split": r.split,
            "iteration": int(h_it),
            "loss": round(float(loss), 5),
            "train_accuracy_pct": round(100 * float(a), 2),
            "test_accuracy_pct": round(100 * float(b), 2),
        }
        for r in results
        if r.history is not None
        for h_it, loss, a, b in zip(
            r.history.iteration,
            r.history.loss,
            r.history.train_accuracy,
            r.history.test_accuracy,
            strict=True,
        )
    ]
    if curves:
        paths += [write_csv(curves, out / "curves.csv"), plot_curves(results, out / "curves.png")]
    conf = []
    for r in results:
        for level, m in (("frames", r.confusion_frames), ("trials", r.confusion_trials)):
            for i, t in enumerate(r.types):
                for j, p in enumerate(r.types):
                    conf.append(
                        {"problem": r.problem, "split": r.split, "model": r.model,
                         "level": level, "true": t, "predicted": p, "count": int(m[i, j])}
                    )  # fmt: skip
    paths.append(write_csv(conf, out / "confusion.csv"))
    for r in results:
        if r.model == "cnn":
            paths.append(plot_confusion(r, out / f"confusion_{_slug(r.problem)}_{r.split}.png"))
    phase = [
        {"problem": r.problem, "split": r.split, "model": r.model,
         "phase_from_pct": 100 * p // PHASES, "phase_to_pct": 100 * (p + 1) // PHASES,
         "frame_accuracy_pct": round(100 * float(r.phase_accuracy[p]), 2)}
        for r in results
        for p in range(PHASES)
    ]  # fmt: skip
    paths += [write_csv(phase, out / "phase.csv"), plot_phase(results, out / "phase.png")]
    return paths


def plot_curves(results: Sequence[Result], path: Path) -> Path:
    cnn = [r for r in results if r.history is not None]
    problems = list(dict.fromkeys(r.problem for r in cnn))
    fig, axes = plt.subplots(1, len(problems), figsize=(4.2 * len(problems), 3.4), squeeze=False)
    for ax, problem in zip(axes[0], problems, strict=True):
        mine = [r for r in cnn if r.problem == problem]
        for r in mine:
            h = r.history
            ax.plot(h.iteration, 100 * h.test_accuracy, "o-", ms=3, label=f"test, {r.split}")
            ax.plot(h.iteration, 100 * h.train_accuracy, ":", label=f"train, {r.split}")
        ax.set_title(f"{problem}: types {', '.join(map(str, mine[0].types))}", fontsize=9)
        ax.set_xlabel("training iteration")
        ax.set_ylabel("frame accuracy (%)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("CNN accuracy during training, every 100 iterations (seed 001 Fig. 3)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_confusion(r: Result, path: Path) -> Path:
    n = len(r.types)
    size = 3.2 + 0.22 * n
    fig, axes = plt.subplots(1, 2, figsize=(2 * size + 1, size))
    for ax, (level, m) in zip(
        axes, (("frames", r.confusion_frames), ("trials", r.confusion_trials)), strict=True
    ):
        share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        labels = [str(t) if n > 9 else f"{t} {GRASP_NAMES[t]}" for t in r.types]
        ax.set_xticks(range(n), labels, rotation=90, fontsize=6 if n > 9 else 7)
        ax.set_yticks(range(n), labels, fontsize=6 if n > 9 else 7)
        if n <= 9:
            for i in range(n):
                for j in range(n):
                    ax.text(j, i, f"{100 * share[i, j]:.0f}", ha="center", va="center", fontsize=7)
        acc = np.trace(m) / max(m.sum(), 1)
        ax.set_title(f"{level}: {100 * acc:.1f} %", fontsize=9)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
    fig.suptitle(f"CNN confusion (% of each true type), {r.problem}, {r.split}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_phase(results: Sequence[Result], path: Path) -> Path:
    keys = list(dict.fromkeys((r.problem, r.split) for r in results))
    fig, axes = plt.subplots(1, len(keys), figsize=(3.6 * len(keys), 3.2), squeeze=False)
    x = (np.arange(PHASES) + 0.5) * 100 / PHASES
    for ax, (problem, split) in zip(axes[0], keys, strict=True):
        for r in (r for r in results if (r.problem, r.split) == (problem, split)):
            ax.plot(x, 100 * r.phase_accuracy, "o-", ms=3, label=r.model)
        ax.set_title(f"{problem}, {split}", fontsize=9)
        ax.set_xlabel("movement phase (%)")
        ax.set_ylabel("frame accuracy (%)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _joint_values(values: np.ndarray) -> dict:
    return {j: round(float(v), 4) for j, v in zip(HUST_JOINTS, values, strict=True)}


def write_synergies(a: SynergyAnalysis, out: Path) -> list[Path]:
    cum = np.cumsum(a.ratio)
    var = [
        {"component": i + 1, "variance_rad2": f"{a.variance[i]:.6g}",
         "variance_pct": round(100 * a.ratio[i], 3), "cumulative_pct": round(100 * cum[i], 3)}
        for i in range(a.ratio.size)
    ]  # fmt: skip
    ks = range(1, a.r2_joint.shape[0] + 1)
    joint = [
        {"components": k, **_joint_values(a.r2_joint[k - 1]),
         "mean": round(float(np.nanmean(a.r2_joint[k - 1])), 4)}
        for k in ks
    ]  # fmt: skip
    per_type = [
        {"grasp_id": t, "grasp_name": GRASP_NAMES[t], "components": k,
         **_joint_values(a.r2_type[i, k - 1]),
         "mean": round(float(np.nanmean(a.r2_type[i, k - 1])), 4)}
        for i, t in enumerate(a.types)
        for k in ks
    ]  # fmt: skip
    paths = [
        write_csv(var, out / "synergy_variance.csv"),
        write_csv(joint, out / "synergy_r2_joint.csv"),
        write_csv(per_type, out / "synergy_r2_type.csv"),
    ]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    n = a.ratio.size
    ax1.bar(range(1, n + 1), 100 * a.ratio, label="per component")
    ax1.plot(range(1, n + 1), 100 * cum, "o-", color="tab:red", label="cumulative")
    ax1.axhline(95, ls="--", color="grey", lw=0.8)
    ax1.set_title(f"variance: first 3 {100 * a.first3:.1f} %, {a.n_95} components for 95 %")
    ax1.set_xlabel("principal component")
    ax1.set_ylabel("variance (%)")
    ax1.legend(fontsize=8)
    for k in ks:
        ax2.plot(range(len(HUST_JOINTS)), a.r2_joint[k - 1], "o-", ms=3, label=f"{k} comp.")
    ax2.set_xticks(range(len(HUST_JOINTS)), HUST_JOINTS, rotation=90, fontsize=7)
    ax2.set_ylabel("R² of the reconstruction")
    ax2.set_ylim(min(0.0, float(np.nanmin(a.r2_joint))), 1.0)
    ax2.legend(fontsize=7, ncol=5)
    ax2.set_title("R² per joint, all frames")
    fig.tight_layout()
    fig.savefig(out / "synergy_r2.png", dpi=110)
    plt.close(fig)
    paths.append(out / "synergy_r2.png")
    return paths


def write_summary_md(
    results: Sequence[Result], analysis: SynergyAnalysis | None, header: str, out: Path
) -> Path:
    parts = [f"# Grasp-type classification (seed 001)\n\n{header}\n"]
    if results:
        parts.append(markdown_table([r.row() for r in results]) + "\n")
    if analysis is not None:
        parts.append(
            f"## Synergies\n\nFirst 3 components: {100 * analysis.first3:.1f} % of the "
            f"variance; {analysis.n_95} components for 95 %. Mean R² over the 16 joints "
            "from 1..5 components: "
            + ", ".join(
                f"{np.nanmean(analysis.r2_joint[k]):.3f}" for k in range(len(analysis.r2_joint))
            )
            + ".\n"
        )
    path = out / "summary.md"
    path.write_text("\n".join(parts))
    return path


def write_manifest(info: dict, out: Path) -> Path:
    path = out / "manifest.json"
    path.write_text(json.dumps(info, indent=2, default=str))
    return path
