"""Keypoint forward-kinematics throughput: handsim's batched numpy FK vs PyBullet.

    python benchmarks/bench_fk.py [--n 100000] [--repeats 7] [--pybullet-n 2000]

Prints medians over repeats, on one core (BLAS threads pinned to 1), and the speed-up
per posture over PyBullet's resetJointState + getLinkState loop in the same run.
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


def machine() -> str:
    from handsim.bench.manifest import machine as machine_facts

    cpu = machine_facts()["cpu"]
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--pybullet-n", type=int, default=2000)
    args = ap.parse_args()

    import pybullet as p

    from handsim.bullet import load_hand_body
    from handsim.hand import load_hand

    hand = load_hand("hand15")
    rng = np.random.default_rng(0)
    q = rng.uniform(hand.lower, hand.upper, size=(args.n, 15))
    hand.keypoints(q[:10])  # warm caches

    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        _pos, _normals = hand.keypoints(q)
        times.append(time.perf_counter() - t0)
    fk = statistics.median(times)

    client = p.connect(p.DIRECT)
    bh = load_hand_body(hand, client, fixed_base=True)
    joints = [bh.joint_index[n] for n in hand.all_joint_names]
    kp_links = [bh.link_index[k] for k in hand.keypoint_names]
    q_all = hand.expand(q[: args.pybullet_n])
    pb_times = []
    for _ in range(max(3, args.repeats // 2)):
        t0 = time.perf_counter()
        for row in q_all:
            for j, v in zip(joints, row, strict=True):
                p.resetJointState(bh.body, j, float(v), physicsClientId=client)
            p.getLinkStates(bh.body, kp_links, computeForwardKinematics=1, physicsClientId=client)
        pb_times.append(time.perf_counter() - t0)
    p.disconnect(client)
    pb = statistics.median(pb_times) / len(q_all)

    per = fk / args.n
    print(f"machine: {machine()}")
    print(
        f"handsim keypoint FK, {args.n} postures: median {fk * 1e3:.1f} ms "
        f"({per * 1e6:.2f} us/posture, {args.n / fk:,.0f} postures/s)"
    )
    print(
        f"PyBullet resetJointState+getLinkStates, {len(q_all)} postures: "
        f"median {pb * 1e6:.1f} us/posture"
    )
    print(f"speed-up per posture: {pb / per:.0f}x")


if __name__ == "__main__":
    main()
