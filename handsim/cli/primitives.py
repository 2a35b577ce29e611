"""``handsim primitives``: seed 003's object-specific hand primitives (docs/primitives.md).

``handsim primitives postures --out CSV`` builds the final postures of the "seed" task
set (shipped as ``planners/data/primitives_postures.csv``); ``handsim primitives fit
--out MODEL.npz`` fits a model (the shipped ``planners/data/primitives_default.npz``
is ``--protocol seed``); ``handsim primitives evaluate --out DIR`` fits and evaluates
one or both task sets and writes CSV tables, PNG plots, ``summary.md`` and
``manifest.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "primitives",
        help="hand primitives, GMR trajectories and the shape-descriptor GP (seed 003)",
        description="Seed 003's object-specific hand primitives: PCA of grasp movements, "
        "GMM/GMR reference trajectories per task, GPs from the shape descriptor "
        "(docs/primitives.md).",
    )
    sub = p.add_subparsers(dest="primitives_command", metavar="ACTION")
    t = sub.add_parser(
        "postures",
        help="final postures of the seed task set (the closing of each category's grasp)",
        description="Close each catalogue object's seed grasp at hand scales 0.9, 1.0, 1.1.",
    )
    t.add_argument("--out", required=True, help="CSV to write")
    t.set_defaults(func=run_postures)
    for name, helptext in (
        ("fit", "fit a primitives model and write it (.npz)"),
        ("evaluate", "fit and evaluate: variance, GMR, leave-one-out, categories"),
    ):
        a = sub.add_parser(name, help=helptext, description=helptext)
        a.add_argument(
            "--protocol",
            choices=("seed", "dataset", "both") if name == "evaluate" else ("seed", "dataset"),
            default="both" if name == "evaluate" else "seed",
            help="task set: 'seed' (one grasp per category on the catalogue) or 'dataset' "
            "(the project's 99-pair synthetic dataset)",
        )
        a.add_argument("--subjects", type=int, default=30, help="synthetic subjects (default 30)")
        a.add_argument("--seed", type=int, default=0, help="generator and fitting seed")
        a.add_argument("--k", type=int, default=4, help="primitives kept (default 4, the seed's)")
        a.add_argument(
            "--components",
            default="bic",
            help="GMM components per task: 'bic' (1..6 by BIC) or a number (the seed's 3)",
        )
        a.add_argument("--out", required=True, help="model file (fit) or output folder (evaluate)")
        if name == "evaluate":
            a.add_argument("--no-render", action="store_true", help="skip the rendered ±2σ hands")
        a.set_defaults(func=run_fit if name == "fit" else run_evaluate)
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


def _components(text: str) -> int | None:
    from handsim.errors import HandsimError

    if text == "bic":
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 12:
        raise HandsimError(f"--components must be 'bic' or a number from 1 to 12, got {text!r}")
    return n


def run_postures(args: argparse.Namespace) -> int:
    from handsim.motion.postures import build_table
    from planners.primitives.model import protocol_tasks

    pairs = [(t.grasp_id, t.object) for t in protocol_tasks("seed")]
    t0 = time.perf_counter()
    path = build_table(
        args.out, pairs=pairs, command=f"handsim primitives postures --out {args.out}"
    )
    print(f"{len(pairs)} pairs x 3 hand scales in {time.perf_counter() - t0:.0f} s -> {path}")
    return 0


def run_fit(args: argparse.Namespace) -> int:
    from planners.primitives.model import (
        fit_model,
        protocol_generator,
        protocol_tasks,
        synthetic_set,
    )

    n_components = _components(args.components)
    t0 = time.perf_counter()
    gen = protocol_generator(args.protocol, args.subjects, args.seed)
    ts = synthetic_set(gen)
    t1 = time.perf_counter()
    meta = {"protocol": args.protocol, "components": args.components, **gen.get_params()}
    model = fit_model(
        ts, protocol_tasks(args.protocol), args.k, n_components, seed=args.seed, metadata=meta
    )
    t2 = time.perf_counter()
    model.save(args.out)
    print(
        f"{ts.n} movements ({t1 - t0:.1f} s to generate), {len(model.tasks)} tasks, "
        f"{model.primitives.k} primitives explain {100 * model.primitives.explained:.1f} %; "
        f"fit {t2 - t1:.1f} s -> {args.out}"
    )
    return 0


def _summary_md(results: dict) -> str:
    lines = ["# Hand primitives (seed 003): evaluation", ""]
    for protocol, s in results.items():
        lines += [
            f"## Task set `{protocol}`",
            "",
            f"{s['trials']} movements of {s['subjects']} subjects, {s['tasks']} tasks; "
            f"generated in {s['generate_time_s']:.1f} s, fitted in {s['fit_time_s']:.1f} s, "
            f"leave-one-out {s['loo_time_s']:.1f} s.",
            "",
            f"- 4 primitives explain {s['explained_pct']:.1f} % of the variance (the 87 % rule "
            f"picks k = {s['k_for_87pct']}); per subject {min(s['subject_explained_pct']):.1f}–"
            f"{max(s['subject_explained_pct']):.1f} %, smallest principal-angle cosine to the "
            f"pooled primitives {min(s['subject_min_cosine']):.3f}.",
            f"- GMM components chosen by BIC (count: tasks): {s['bic_components']}; median RMS "
            f"of the GMR mean to the subjects' mean movement {s['median_rms_bic']:.4f} (BIC) vs "
            f"{s['median_rms_3']:.4f} (3 components).",
            f"- Category discovery: adjusted Rand index {s['adjusted_rand_index']:.3f} "
            "(contingency.csv: rows the seed's categories, columns the clusters).",
            "",
            "| category | tasks | median final-posture error (deg) | median RMS w | 2σ coverage "
            "| category-mean median error (deg) |",
            "| --- | ---: | ---: | ---: | ---: | ---: |",
        ]
        for r in s["loo"]:
            lines.append(
                f"| {r['category']} | {r['tasks']} | {r['median_final_joint_deg']:.1f} | "
                f"{r['median_rms_w']:.3f} | {100 * r['coverage_2sd']:.1f} % | "
                f"{r['baseline_median_final_joint_deg']:.1f} |"
            )
        lines += ["", "| category | " + " | ".join(f"cluster {j + 1}" for j in range(5)) + " |"]
        lines.append("| --- |" + " ---: |" * 5)
        for row in s["contingency"]:
            lines.append(
                f"| {row['category']} | "
                + " | ".join(str(v) for k, v in row.items() if k != "category")
                + " |"
            )
        lines.append("")
    return "\n".join(lines)


def run_evaluate(args: argparse.Namespace) -> int:
    from handsim.bench.manifest import git_commit, machine, now, versions
    from handsim.hand import load_hand
    from handsim.motion.primitives_plots import primitive_postures
    from planners.primitives.report import evaluate_protocol

    n_components = _components(args.components)
    protocols = ("seed", "dataset") if args.protocol == "both" else (args.protocol,)
    out = Path(args.out)
    started = now()
    results = {}
    for protocol in protocols:
        print(f"{protocol}: generating, fitting, evaluating ...", file=sys.stderr)
        model, summary = evaluate_protocol(
            protocol, out / protocol, args.subjects, args.seed, args.k, n_components
        )
        if not args.no_render:
            primitive_postures(
                load_hand("hand15"), model.primitives, out / protocol / "primitives.png"
            )
        results[protocol] = summary
    (out / "summary.md").write_text(_summary_md(results), encoding="utf-8")
    manifest = {
        "command": "handsim primitives evaluate",
        "config": {k: v for k, v in vars(args).items() if k != "func"},
        "started": started,
        "finished": now(),
        "versions": versions(),
        "git": git_commit(),
        "machine": machine(),
        "results": results,
    }
    (out / "manifest.json").write_text(
        json.dumps(manifest, indent=2, default=str), encoding="utf-8"
    )
    for protocol, s in results.items():
        overall = s["loo"][-1]
        print(
            f"{protocol}: 4 primitives {s['explained_pct']:.1f} %; leave-one-out median "
            f"final-posture error {overall['median_final_joint_deg']:.1f} deg, 2σ coverage "
            f"{100 * overall['coverage_2sd']:.1f} %; fit {s['fit_time_s']:.1f} s"
        )
    print(f"tables and plots in {out}; summary in {out / 'summary.md'}")
    return 0
