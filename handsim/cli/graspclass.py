"""``handsim graspclass evaluate DATASET --groups seed|all --out DIR`` and
``handsim graspclass demo --out DIR``: seed 001's grasp-type CNN, its baselines and
synergies, and the classifier-driven grasps of the simulated hand (docs/graspclass.md).
"""

from __future__ import annotations

import argparse
import sys

from handsim.cli.options import add_sim_options


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "graspclass",
        help="grasp-type classification from joint motion (seed 001 CNN), synergy control",
        description="Classify grasp types from joint-angle frames (seed 001) and drive the "
        "simulated hand through the predicted type's synergy posture.",
    )
    sub = p.add_subparsers(dest="graspclass_command", metavar="ACTION")
    e = sub.add_parser(
        "evaluate",
        help="CNN and baselines per group and split; synergies; CSV, markdown, PNG",
        description="Train and test the CNN and the scikit-learn baselines on the seed's "
        "groups (--groups seed) or all 33 types (--groups all), pooled and "
        "subject-disjoint; extract the synergies; write the tables and plots into --out.",
    )
    e.add_argument(
        "dataset",
        metavar="DATASET",
        help="'synthetic' (built in), a dataset folder or a trials file",
    )
    e.add_argument("--groups", default="seed", help="seed | all | seed,all (default seed)")
    e.add_argument("--out", required=True, help="output folder")
    e.add_argument("--subjects", type=int, default=None, help="use the first N subjects only")
    e.add_argument("--models", default="cnn,logistic,mlp,synergy-mlp", help="comma list")
    e.add_argument("--splits", default="pooled,subject-disjoint", help="comma list")
    e.add_argument("--iterations", type=int, default=2000, help="CNN training iterations")
    e.add_argument("--stride", type=int, default=5, help="take every Nth motion frame")
    e.add_argument("--seed", type=int, default=0)
    e.set_defaults(func=run_evaluate)
    d = sub.add_parser(
        "demo",
        help="GIFs of classifier-driven grasps (predicted type and confidence on the frames)",
        description="Train the CNN on group 1 (subject-disjoint), predict held-out trials "
        "from their first frames, execute each predicted type's synergy posture on its "
        "object in PyBullet and write one GIF per object.",
    )
    d.add_argument("--out", required=True, help="output folder")
    d.add_argument("--dataset", default="synthetic", help="as for evaluate")
    d.add_argument("--subjects", type=int, default=None, help="use the first N subjects only")
    d.add_argument("--objects", default="primitives", help="primitives | catalogue | all")
    d.add_argument("--fraction", type=float, default=0.5, help="share of the motion seen")
    d.add_argument("--iterations", type=int, default=2000, help="CNN training iterations")
    d.add_argument("--size", default="320x240", help="GIF frame size")
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=run_demo)
    c = sub.add_parser(
        "control",
        help="classifier-driven grasps of the held-out group-1 trials under the physics protocol",
        description="Train the CNN on group 1 (subject-disjoint), predict every held-out "
        "trial from its first frames and simulate the predicted type's synergy posture on "
        "the trial's object (cube/sphere/rod and its catalogue object); write trials.csv, "
        "summary.csv/.md.",
    )
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument("--dataset", default="synthetic", help="as for evaluate")
    c.add_argument("--subjects", type=int, default=None, help="use the first N subjects only")
    c.add_argument("--objects", default="all", help="primitives | catalogue | all")
    c.add_argument("--fraction", type=float, default=0.5, help="share of the motion seen")
    c.add_argument("--protocol", default="disturb", help="disturb | lift")
    c.add_argument(
        "--placement",
        choices=("search", "rule"),
        default="search",
        help="search (default: the force-closure placement of largest epsilon on a grid) "
        "or rule (one fixed placement per object, the earlier execution)",
    )
    c.add_argument(
        "--heldout",
        type=int,
        default=3,
        help="executions with the palm perturbed per grasp (1 mm, 1 deg std; 0: none)",
    )
    add_sim_options(c)
    c.add_argument("--iterations", type=int, default=2000, help="CNN training iterations")
    c.add_argument("--seed", type=int, default=0)
    c.set_defaults(func=run_control)
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


def _list(text: str) -> list[str]:
    return [v.strip() for v in text.split(",") if v.strip()]


def run_evaluate(args: argparse.Namespace) -> int:
    from handsim.errors import HandsimError
    from handsim.graspclass.data import SPLITS, load_dataset, problems
    from handsim.graspclass.models import MODELS
    from handsim.graspclass.study import evaluate_all

    chosen = problems(args.groups)
    models, splits = _list(args.models), _list(args.splits)
    for name, values, allowed in (("--models", models, MODELS), ("--splits", splits, SPLITS)):
        bad = [v for v in values if v not in allowed] or ([] if values else ["(none)"])
        if bad:
            raise HandsimError(f"{name} must be a comma list of {', '.join(allowed)}, got {bad}")
    trials = load_dataset(args.dataset, args.subjects)
    result = evaluate_all(
        trials,
        chosen,
        args.out,
        splits=splits,
        models=models,
        seed=args.seed,
        stride=args.stride,
        cnn_params={"iterations": args.iterations},
        arguments=vars(args) | {"func": None},
        progress=lambda msg: print(msg, file=sys.stderr),
    )
    for row in result["summary"]:
        if row["model"] == "cnn":
            print(
                f"{row['problem']} ({row['split']}): CNN frames {row['frame_accuracy_pct']} %, "
                f"trials {row['trial_accuracy_pct']} %"
            )
    syn = result["synergies"]
    print(
        f"synergies: first 3 components {100 * syn.first3:.1f} %, {syn.n_95} for 95 %; "
        f"tables in {args.out}/summary.md"
    )
    return 0


def run_control(args: argparse.Namespace) -> int:
    from handsim.graspclass.control_study import run_control_study

    summary = run_control_study(
        args.out,
        dataset=args.dataset,
        subjects=args.subjects,
        objects=args.objects,
        fraction=args.fraction,
        protocol=args.protocol,
        iterations=args.iterations,
        seed=args.seed,
        progress=lambda msg: print(msg, file=sys.stderr),
        preset=args.preset,
        method=args.placement,
        heldout=args.heldout,
    )
    for row in summary:
        print(f"{row['objects']}: {row['held']}/{row['trials']} held ({row['held_pct']} %)")
    return 0


def run_demo(args: argparse.Namespace) -> int:
    from handsim.graspclass.demo import run_demo as demo
    from handsim.sim.demo import parse_size

    paths = demo(
        args.out,
        dataset=args.dataset,
        subjects=args.subjects,
        objects=args.objects,
        fraction=args.fraction,
        iterations=args.iterations,
        size=parse_size(args.size),
        seed=args.seed,
    )
    for path in paths:
        print(path)
    return 0
