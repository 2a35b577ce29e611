"""Grasp-type CNN performance (issue 20): training time per group and inference latency.

    python benchmarks/bench_graspclass.py [--subjects 30] [--repeats 3] [--group "group 1"]

1. Training seed 001's CNN (:class:`handsim.graspclass.GraspTypeClassifier`, the
   default schedule: 2,000 Adam iterations of 64 frames) on one group's
   subject-disjoint training frames of the synthetic set (target: <= 60 s on 2 cores).
   The wall time of ``fit`` is reported (XLA compilation, training and the accuracy
   record every 100 iterations included) beside ``history_.train_s`` (the training
   steps alone). Median over ``--repeats`` fits of the same seed (the first one pays
   XLA's compilation; later fits reuse it within the process).
2. Inference per frame (target: <= 1 ms): ``predict_proba`` called on one frame at a
   time, as a control loop would (input checks and standardisation included; median and
   99th percentile), and on all test frames at once divided by their number.

XLA runs one intra-op thread (handsim.graspclass.jaxcpu); BLAS threads pinned to 1.
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--group", default="group 1")
    ap.add_argument("--frames", type=int, default=2000, help="single-frame calls to time")
    args = ap.parse_args()

    from handsim.bench.manifest import machine
    from handsim.graspclass import GraspTypeClassifier
    from handsim.graspclass.data import (
        SEED_GROUPS,
        frame_set,
        load_dataset,
        select_types,
        split_trials,
    )
    from handsim.graspclass.jaxcpu import applied, jax

    print(
        f"# bench_graspclass on {machine()['cpu']}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, jax {jax.__version__}, XLA flags added {applied}"
    )
    trials = select_types(load_dataset("synthetic", args.subjects), SEED_GROUPS[args.group])
    test_mask = split_trials(trials, "subject-disjoint")
    train = frame_set([t for t, m in zip(trials, test_mask, strict=True) if not m])
    test = frame_set([t for t, m in zip(trials, test_mask, strict=True) if m])
    walls, steps = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        clf = GraspTypeClassifier(seed=0).fit(train.x, train.y)
        walls.append(time.perf_counter() - t0)
        steps.append(clf.history_.train_s)
    acc = float(np.mean(clf.predict(test.x) == test.y))
    print(
        f"fit {args.group} ({len(train)} frames, {clf.iterations} iterations of "
        f"{clf.batch_size}): median {statistics.median(walls):.1f} s wall "
        f"(runs {', '.join(f'{x:.1f}' for x in walls)}), training steps alone median "
        f"{statistics.median(steps):.1f} s; held-out frame accuracy {100 * acc:.1f} %"
    )
    x = test.x[: args.frames]
    clf.predict_proba(x[:1])  # compiled once before timing
    per = []
    for frame in x:
        t0 = time.perf_counter()
        clf.predict_proba(frame)
        per.append(time.perf_counter() - t0)
    us = np.array(per) * 1e6
    print(
        f"predict_proba, one frame per call: median {np.median(us):.0f} us, 99th percentile "
        f"{np.percentile(us, 99):.0f} us ({us.size} calls)"
    )
    clf.predict_proba(test.x)
    batch = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        clf.predict_proba(test.x)
        batch.append(time.perf_counter() - t0)
    print(
        f"predict_proba, {len(test)} frames at once: median {statistics.median(batch):.2f} s, "
        f"{1e6 * statistics.median(batch) / len(test):.1f} us per frame"
    )


if __name__ == "__main__":
    main()
