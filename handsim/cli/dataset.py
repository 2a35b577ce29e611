"""``handsim dataset``: build annotated-grasp datasets and train the energy model.

``handsim dataset build --planner synergy --objects SPECS --validate --out grasps.jsonl``
plans grasps, optionally keeps only the physics-validated ones, and writes one
annotated grasp per line (format in docs/energy.md).
``handsim dataset train grasps.jsonl --out model.npz`` fits the energy planner's model.
``handsim dataset references`` builds the reference grasps by grasp type
(planners.energy.references), journalled beside the output so a crash loses nothing.
"""

from __future__ import annotations

import argparse
import sys
import time

from handsim.cli.options import add_param_option, parse_assignments
from handsim.cli.progress import add_quiet, bar, write


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "dataset",
        help="build annotated-grasp datasets (JSON lines) and train the energy model",
        description="Build annotated grasps from a planner, or train the energy planner's "
        "model from them (see docs/energy.md).",
    )
    sub = p.add_subparsers(dest="dataset_command", metavar="ACTION")
    b = sub.add_parser(
        "build",
        help="plan grasps and write them as annotated grasps (.jsonl)",
        description="Plan grasps of each object with a registered planner, assign every "
        "contact to the key part whose link touches, and write one JSON record per line.",
    )
    b.add_argument("--planner", default="synergy", help="registered planner (default: synergy)")
    b.add_argument(
        "--objects",
        action="append",
        required=True,
        metavar="SPECS",
        help="object specs separated by ';' (repeatable): ycb:<name>, primitive:..., a mesh "
        "file, or 'catalogue' for every catalogue object",
    )
    b.add_argument("--grasps-per-object", type=int, default=4, help="grasps planned per object")
    b.add_argument("--seed", type=int, default=0, help="planner seed of the first object")
    b.add_argument(
        "--validate",
        action="store_true",
        help="keep only grasps that pass the physics validation (disturb protocol)",
    )
    b.add_argument(
        "--force-closure-only",
        action="store_true",
        help="keep only grasps that are force closure (handsim.quality)",
    )
    add_param_option(b)
    b.add_argument("--out", required=True, help="output .jsonl file")
    b.set_defaults(func=run_build)
    t = sub.add_parser(
        "train",
        help="train the energy planner's model from annotated grasps",
        description="Fit the feature-compatibility forests and the pose prior (seed 004) "
        "from annotated grasps and save the model as .npz.",
    )
    t.add_argument("grasps", nargs="+", help="annotated grasp files (.jsonl)")
    t.add_argument("--out", required=True, help="output model file (.npz)")
    t.add_argument("--trees", type=int, default=30, help="trees per forest (default 30)")
    t.add_argument("--max-leaf-nodes", type=int, default=256, help="leaves per tree (model size)")
    t.add_argument("--clusters", type=int, default=3, help="pose-prior clusters L")
    t.add_argument("--samples", type=int, default=None, help="surface samples per shape")
    t.add_argument("--seed", type=int, default=0)
    t.set_defaults(func=run_train)
    r = sub.add_parser(
        "references",
        help="build the reference grasps by grasp type (rule grasps judged in physics)",
        description="Close each Feix grasp type's rule on each of its catalogue objects at "
        "small placement variants, certify the exact penetration and judge each grasp by the "
        "strict disturb protocol (planners.energy.references, docs/energy.md).",
    )
    r.add_argument("--types", default="all", help="Feix grasp numbers '1,24,...' or 'all'")
    r.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    r.add_argument(
        "--out", default=None, help="output .jsonl (default: the shipped set; needs all types)"
    )
    r.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a SimConfig field of every verdict (repeatable); the shipped set was built "
        "with solver_iterations=100",
    )
    add_quiet(r)
    r.set_defaults(func=run_references)
    from handsim.cli.motion import register_trajectories

    register_trajectories(sub)
    p.set_defaults(func=lambda args: _help(p))


def _help(parser) -> int:
    parser.print_help()
    return 0


def object_specs(values: list[str]) -> list[str]:
    from handsim.errors import HandsimError
    from planners.dataset import catalogue_specs

    specs: list[str] = []
    for value in values:
        for spec in value.split(";"):
            spec = spec.strip()
            if not spec:
                continue
            if spec == "catalogue":
                specs.extend(catalogue_specs())
            else:
                specs.append(spec)
    if not specs:
        raise HandsimError("--objects must name at least one object")
    return specs


def run_build(args: argparse.Namespace) -> int:
    from handsim import datasets
    from handsim.errors import HandsimError
    from handsim.hand import load_hand
    from planners import dataset

    if args.grasps_per_object < 1:
        raise HandsimError(f"--grasps-per-object must be >= 1, got {args.grasps_per_object}")
    params = parse_assignments(args.param)
    specs = object_specs(args.objects)
    t0 = time.perf_counter()

    def progress(spec, kept, planned):
        print(
            f"{spec}: kept {kept} of {planned} grasps ({time.perf_counter() - t0:.0f} s)",
            file=sys.stderr,
        )

    records = datasets.build(
        load_hand("hand15"),
        specs,
        planner=args.planner,
        n_per_object=args.grasps_per_object,
        seed=args.seed,
        validate=args.validate,
        force_closure_only=args.force_closure_only,
        planner_params=params,
        progress=progress,
    )
    n = dataset.write_jsonl(records, args.out)
    print(
        f"wrote {n} annotated grasps of {len(specs)} objects to {args.out} "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0


def run_train(args: argparse.Namespace) -> int:
    from handsim.errors import HandsimError
    from planners import dataset
    from planners.energy import train_model

    if args.trees < 1:
        raise HandsimError(f"--trees must be >= 1, got {args.trees}")
    records = []
    for path in args.grasps:
        records.extend(dataset.read_jsonl(path))
    t0 = time.perf_counter()
    model = train_model(
        records,
        n_trees=args.trees,
        max_leaf_nodes=args.max_leaf_nodes,
        n_clusters=args.clusters,
        n_samples=args.samples,
        seed=args.seed,
    )
    model.metadata["sources"] = list(args.grasps)
    model.save(args.out)
    print(
        f"trained on {len(records)} grasps of {len(model.metadata['objects'])} objects in "
        f"{time.perf_counter() - t0:.1f} s; saved {args.out}"
    )
    return 0


def run_references(args: argparse.Namespace) -> int:
    from pathlib import Path

    from handsim.cli.journal import Journal
    from handsim.errors import HandsimError
    from handsim.pool import default_workers
    from planners import dataset
    from planners.energy import references

    types = references.parse_types(args.types)
    if args.workers is not None and args.workers < 1:
        raise HandsimError(f"--workers must be >= 1, got {args.workers}")
    workers = default_workers() if args.workers is None else args.workers
    if args.out is None and types != references.parse_types("all"):
        raise HandsimError(
            "--types other than 'all' needs --out: the shipped reference set holds every type"
        )
    sim = parse_assignments(args.sim, "--sim")
    out = Path(args.out) if args.out else references.DEFAULT_PATH
    # build_key checks the --sim fields: a bad one stops here, before the journal
    journal = Journal(out.with_name(out.name + ".partial.jsonl"), references.build_key(sim=sim))
    done = {(int(g), o): rows for (g, o), rows in journal.read().items()}
    todo = [k for k in references.pairs(types) if k not in done]
    if done:
        write(f"resuming: {len(done)} (type, object) pairs already in {journal.path}")
    t0 = time.perf_counter()
    progress = bar(len(todo), "references", "pair", args.quiet)
    rows = references.build(
        types,
        workers,
        lambda n, total: progress.update(n - progress.n),
        done,
        lambda g, o, rows: journal.add((g, o), rows),
        sim,
    )
    progress.close()
    records = [dataset.AnnotatedGrasp.from_json(r) for r in rows]
    out.parent.mkdir(parents=True, exist_ok=True)
    dataset.write_jsonl(records, out)
    journal.finish()
    held = references.held_only(records)
    kinds = len({r.grasp_type for r in held})
    write(
        f"{len(records)} candidates of {len(types)} grasp types, {len(held)} held "
        f"({kinds} types with a reference; {time.perf_counter() - t0:.0f} s) -> {out}"
    )
    return 0
