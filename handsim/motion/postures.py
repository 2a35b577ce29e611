"""Final grasp postures of the 33 Feix grasps on their objects, made by the hand itself.

Each grasp type is a hand-written rule (:data:`GRASP_RULES`): a pre-shape, a closing
target, where the object sits relative to the palm and how it is turned. The final
posture of a (grasp, object) pair is what the project's adaptive closing
(:func:`planners.closing.approach` then :func:`planners.closing.close_hand`) makes of
that rule on the catalogue object: the hand moves along its palm normal until it
touches, then every joint travels linearly from the pre-shape toward the closing
target (a one-input "synergy" whose mean is the pre-shape), and each finger stops
where it meets the object, another finger or a joint limit.

Hand size enters as the object's scale: a hand s times the model's closes on the
object scaled 1/s. The table is computed for s in :data:`HAND_SCALES` and shipped as
``handsim/motion/data/final_postures.csv`` (``python -m handsim.motion.postures``
rebuilds it; the provenance is in its header lines and in docs/motion.md). The
generator interpolates between the scales.

The vocabulary the rules are written in (finger states as (MCP, PIP) flexion in
degrees; thumb configurations from hand15's poses.toml) is :data:`FINGER_STATES` and
:func:`thumb_config`. These numbers are ours, chosen from the Feix 2016 pictures of
each grasp; they are the "hand-written postures" of the issue, and the only ones.
"""

from __future__ import annotations

import csv
import functools
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handsim.errors import AssetError, HandsimError
from handsim.hand import Hand, load_hand
from handsim.motion.taxonomy import GRASP_IDS, GRASP_NAMES, GRASP_OBJECTS
from handsim.synergy import SynergyBasis, santello

log = logging.getLogger(__name__)

#: Hand scales (hand length / 186.5 mm) at which the table is computed.
HAND_SCALES: tuple[float, ...] = (0.9, 1.0, 1.1)

#: Finger states: (MCP, PIP) flexion in degrees.
FINGER_STATES: dict[str, tuple[float, float]] = {
    "ext": (0.0, 5.0),  # extended
    "open": (15.0, 15.0),  # relaxed open (the pre-shape of wraps)
    "wrap": (90.0, 100.0),  # closing target of wraps (MCP and PIP at their limits)
    "curl": (75.0, 95.0),  # fist-like, not touching (fingers out of the grasp)
    "pad_pre": (25.0, 10.0),  # pre-shape of pad grasps
    "pad": (80.0, 60.0),  # closing target of pad grasps
    "tip_pre": (25.0, 35.0),  # pre-shape of tip grasps
    "tip": (65.0, 100.0),  # closing target of tip grasps (fingertip onto the thumb)
    "hook_pre": (0.0, 25.0),
    "hook": (10.0, 100.0),  # hook: PIP/DIP flexed, MCP straight
    "flat_pre": (10.0, 0.0),
    "flat": (85.0, 5.0),  # extension grasps: MCP flexed, PIP straight
    "side": (60.0, 75.0),  # lateral: the index's radial side meets the thumb
}

#: Abduction sets (rad) for index_abd, ring_abd, little_abd.
ABDUCTION = {
    "together": (0.05, 0.0, -0.10),
    "mean": (0.4533, -0.2229, -0.5283),  # SynGrasp q̄
    "spread": (0.55, -0.35, -0.70),
    "wide": (0.70, -0.35, -0.70),  # index at its abduction limit (adduction grip)
}


@dataclass(frozen=True)
class GraspRule:
    """How one grasp type is shaped and closed.

    thumb : (pre, target) thumb configurations (:func:`thumb_config` names).
    fingers : (pre, target) :data:`FINGER_STATES` names for index, middle, ring, little.
    abduction : (pre, target) :data:`ABDUCTION` names.
    place : where the object's centre starts: "palm" (in front of the palm centre),
        "pad" (where the thumb tip and the closing fingertips meet), "side" (between
        the thumb tip and the index's middle phalanx), "hook" (under the middle
        phalanges), "between" (between the index and middle proximal phalanges).
    orient : palm axes the object's principal axes (longest, middle, shortest) point
        along, e.g. "xyz": longest across the palm (x), shortest along the palm normal.
    """

    thumb: tuple[str, str]
    fingers: tuple[tuple[str, str], ...]
    abduction: tuple[str, str]
    place: str
    orient: str = "xyz"


def _f(*pairs: str) -> tuple[tuple[str, str], ...]:
    return tuple(tuple(p.split(">")) if ">" in p else (p, p) for p in pairs)  # type: ignore[misc]


W, C = "open>wrap", "curl"
#: Feix grasp number -> rule. Fingers in order index, middle, ring, little;
#: "a>b" closes from state a toward b, a single name holds that state.
GRASP_RULES: dict[int, GraspRule] = {
    1: GraspRule(("open", "power2"), _f(W, W, W, W), ("together",) * 2, "palm"),
    2: GraspRule(("open", "power2"), _f(W, W, W, W), ("together",) * 2, "palm"),
    3: GraspRule(("mean", "power2"), _f(W, W, W, W), ("together",) * 2, "palm"),
    4: GraspRule(("add", "add"), _f(W, W, W, W), ("together",) * 2, "palm"),
    5: GraspRule(("add", "add_flex"), _f(W, W, W, W), ("together",) * 2, "palm"),
    6: GraspRule(("open", "pinch"), _f(*["pad_pre>pad"] * 4), ("together",) * 2, "pad"),
    7: GraspRule(
        ("open", "pinch"),
        _f("pad_pre>pad", "pad_pre>pad", "pad_pre>pad", C),
        ("together",) * 2,
        "pad",
    ),
    8: GraspRule(
        ("open", "pinch"), _f("pad_pre>pad", "pad_pre>pad", C, C), ("together",) * 2, "pad"
    ),
    9: GraspRule(
        ("open", "pinch"), _f("pad_pre>pad", "open", "open", "open"), ("mean",) * 2, "pad"
    ),
    10: GraspRule(("open", "power2"), _f(W, W, W, W), ("spread",) * 2, "palm"),
    11: GraspRule(("open", "power2"), _f(W, W, W, W), ("spread",) * 2, "palm"),
    12: GraspRule(("open", "pinch"), _f(*["pad_pre>pad"] * 4), ("spread",) * 2, "pad"),
    13: GraspRule(("open", "pinch"), _f(*["pad_pre>pad"] * 4), ("spread",) * 2, "pad"),
    14: GraspRule(
        ("open", "pinch"), _f("pad_pre>pad", "pad_pre>pad", C, C), ("spread",) * 2, "pad"
    ),
    15: GraspRule(("open", "open"), _f(*["hook_pre>hook"] * 4), ("together",) * 2, "hook"),
    16: GraspRule(("add", "lateral"), _f("open>side", C, C, C), ("together",) * 2, "side", "yzx"),
    17: GraspRule(("open", "power2"), _f("ext", W, W, W), ("together",) * 2, "palm"),
    18: GraspRule(("open", "pinch"), _f(*["flat_pre>flat"] * 4), ("together",) * 2, "pad"),
    19: GraspRule(("open", "pinch"), _f("pad_pre>pad", "tip_pre>tip", C, C), ("mean",) * 2, "pad"),
    20: GraspRule(
        ("open", "pinch"), _f("tip_pre>tip", "open>side", C, C), ("together",) * 2, "pad", "yxz"
    ),
    21: GraspRule(
        ("open", "pinch"), _f("tip_pre>tip", "tip_pre>tip", C, C), ("mean",) * 2, "pad", "yxz"
    ),
    22: GraspRule(("add", "pinch"), _f(*["flat_pre>flat"] * 4), ("together",) * 2, "pad"),
    23: GraspRule(("add", "add"), _f("open", "open", C, C), ("wide", "together"), "between", "zxy"),
    24: GraspRule(("open", "pinch"), _f("tip_pre>tip", C, C, C), ("mean",) * 2, "pad"),
    25: GraspRule(
        ("add", "lateral"), _f("open>side", "open>side", C, C), ("together",) * 2, "side", "yzx"
    ),
    26: GraspRule(("open", "power2"), _f(*["open>tip"] * 4), ("spread",) * 2, "pad"),
    27: GraspRule(
        ("open", "pinch"),
        _f("pad_pre>pad", "pad_pre>pad", "pad_pre>pad", C),
        ("spread",) * 2,
        "pad",
    ),
    28: GraspRule(("open", "power2"), _f("open>tip", "open>tip", C, C), ("spread",) * 2, "pad"),
    29: GraspRule(("add", "lateral"), _f(W, W, W, W), ("together",) * 2, "side", "yzx"),
    30: GraspRule(("add", "add"), _f(*["flat_pre>pad"] * 4), ("together",) * 2, "palm"),
    31: GraspRule(("open", "power2"), _f(W, "open", "open", "open"), ("mean",) * 2, "pad"),
    32: GraspRule(("add", "add"), _f("ext", W, W, W), ("together",) * 2, "palm", "yxz"),
    33: GraspRule(("open", "pinch"), _f("tip_pre>tip", "ext", "ext", "ext"), ("mean",) * 2, "pad"),
}
del W, C

_FINGERS = ("index", "middle", "ring", "little")
_ABD = ("index_abd", "ring_abd", "little_abd")


@functools.lru_cache(maxsize=4)
def _thumbs(hand: Hand) -> dict[str, np.ndarray]:
    """Thumb configurations (thumb_1..4, rad): hand15's poses and two of ours."""
    basis = santello(hand=hand)
    q_power2, _ = basis.to_joints(-2.0 * np.eye(basis.k)[0])
    out = {
        "open": hand.pose("open")[:4],
        "mean": hand.pose("mean")[:4],
        "pinch": hand.pose("pinch")[:4],
        "power2": q_power2[:4],  # q̄ − 2·z1 (the power pose closed further)
        # adducted: thumb_2 at its lower limit lays the thumb along the index
        "add": np.array([-0.45, 0.72, 0.15, 0.05]),
        "add_flex": np.array([-0.45, 0.72, 0.15, 0.60]),
        "lateral": np.array([-0.35, 0.72, 0.10, 0.45]),
    }
    return {k: np.clip(v, hand.lower[:4], hand.upper[:4]) for k, v in out.items()}


def thumb_config(hand: Hand, name: str) -> np.ndarray:
    thumbs = _thumbs(hand)
    if name not in thumbs:
        raise HandsimError(f"thumb configuration must be one of {sorted(thumbs)}, got {name!r}")
    return thumbs[name]


def rule_postures(hand: Hand, rule: GraspRule) -> tuple[np.ndarray, np.ndarray]:
    """(pre-shape, closing target), each (15,) rad, of a rule."""
    names = hand.joint_names
    out = []
    for stage in (0, 1):
        q = hand.pose("mean").copy()
        q[:4] = thumb_config(hand, rule.thumb[stage])
        for f, states in zip(_FINGERS, rule.fingers, strict=True):
            mcp, pip = np.radians(FINGER_STATES[states[stage]])
            q[names.index(f"{f}_mcp")] = mcp
            q[names.index(f"{f}_pip")] = pip
        for j, v in zip(_ABD, ABDUCTION[rule.abduction[stage]], strict=True):
            q[names.index(j)] = v
        out.append(np.clip(q, hand.lower, hand.upper))
    return out[0], out[1]


def _palm_rotation(obj, orient: str) -> np.ndarray:
    """object_from_palm rotation: the object's principal axes along ``orient``."""
    from planners.closing import object_frame

    axes, _ = object_frame(obj)
    r = np.zeros((3, 3))
    for i, ax in enumerate(orient):
        r[:, "xyz".index(ax)] = axes[:, i]
    if np.linalg.det(r) < 0:
        r[:, "xyz".index(orient[2])] *= -1
    return r


def _place_point(hand: Hand, rule: GraspRule, q_pre, q_target) -> tuple[np.ndarray, np.ndarray]:
    """(grasp point in the palm frame, direction to retreat the object along)."""
    kp, _ = hand.keypoints(q_target)
    names = hand.keypoint_names
    poses = hand.link_poses(q_pre)
    links = hand.link_names
    down = np.array([0.0, 0.0, -1.0])
    if rule.place == "palm":
        return kp[names.index("palm_centre")] + 0.04 * down, down
    if rule.place == "hook":
        mid = [poses[links.index(f"{f}_pip_link"), :3, 3] for f in ("index", "middle")]
        return np.mean(mid, axis=0) + 0.03 * down, down
    if rule.place == "between":  # between the proximal phalanges, near the PIPs
        mid = [poses[links.index(f"{f}_pip_link"), :3, 3] for f in ("index", "middle")]
        return np.mean(mid, axis=0) - np.array([0.0, 0.01, 0.0]), np.array([0.0, 1.0, 0.0])
    thumb = kp[names.index("thumb_tip")]
    if rule.place == "side":
        pip = hand.link_poses(q_target)[links.index("index_pip_link"), :3, 3]
        return 0.5 * (thumb + pip), down
    moving = [
        kp[names.index(f"{f}_tip")]
        for f, states in zip(_FINGERS, rule.fingers, strict=True)
        if states[0] != states[1]
    ]
    return 0.5 * (thumb + np.mean(moving, axis=0)), down


@dataclass(frozen=True)
class PostureResult:
    grasp_id: int
    object: str
    hand_scale: float
    q: np.ndarray  # (15,) final posture (rad)
    q_pre: np.ndarray  # (15,) pre-shape
    n_contacts: int
    fingers: str  # fingers touching, "+"-joined
    status: str  # "closed on object" or why not
    object_from_palm: np.ndarray | None = None  # (4, 4) palm pose in the object frame (m)
    contacts: Any = None  # planners.closing contacts of the final posture


def close_rule(
    hand: Hand,
    grasp_id: int,
    object_name: str,
    hand_scale: float = 1.0,
    offset: Sequence[float] = (0.0, 0.0, 0.0),
):
    """Run one grasp rule through approach and adaptive closing on a catalogue object.

    offset : (dx, dy, roll) moves the rule's placement in the palm plane before the
        approach: the object's centre ``dx``, ``dy`` (m) along the palm's x and y axes
        from the rule's grasp point, the object turned ``roll`` (rad) about the palm
        normal. Zero is the rule itself (the shipped table).
    """
    from handsim.objects import load
    from planners.closing import (
        CloseSettings,
        approach,
        close_hand,
        extract_contacts,
        min_clearance,
    )

    rule = GRASP_RULES[grasp_id]
    obj = load(f"ycb:{object_name}", scale=1.0 / hand_scale)
    q_pre, q_target = rule_postures(hand, rule)
    settings = CloseSettings(close_step=0.04, close_span=1.0)
    point, retreat = _place_point(hand, rule, q_pre, q_target)
    dx, dy, roll = (float(v) for v in offset)
    c, s = np.cos(roll), np.sin(roll)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # about the palm normal
    t = np.eye(4)
    t[:3, :3] = _palm_rotation(obj, rule.orient) @ turn.T
    t[:3, 3] = -t[:3, :3] @ (point + np.array([dx, dy, 0.0]))  # the object's centre there
    # Move the object out along ``retreat`` (i.e. the hand the other way) until clear.
    for _ in range(60):
        if min_clearance(hand, obj, q_pre, t) > 3e-3:
            break
        t[:3, 3] += t[:3, :3] @ (-retreat) * 4e-3
    status = "closed on object"
    if rule.place != "between":
        t_contact, why = approach(hand, obj, q_pre, t, settings)
        if t_contact is None:
            status = f"no approach contact ({why}); closed in free space"
        else:
            t = t_contact
    basis = SynergyBasis(
        q_pre, (q_target - q_pre)[:, None], hand.joint_names, hand.lower, hand.upper
    )
    result = close_hand(hand, obj, basis, np.zeros(1), t, np.ones(1), settings)
    contacts = extract_contacts(hand, obj, result, t, settings, 0.6, "hard")
    fingers = sorted({link.split("_")[0] for link in contacts.links})
    if contacts.n == 0:
        status = "no contact: closing travel ended in free space"
    return PostureResult(
        grasp_id,
        object_name,
        hand_scale,
        result.q,
        q_pre,
        contacts.n,
        "+".join(fingers),
        status,
        t,
        contacts,
    )


# ---------------------------------------------------------------------- the table
TABLE_NAME = "final_postures.csv"


def table_path() -> Path:
    return Path(__file__).with_name("data") / TABLE_NAME


def build_table(
    path: str | Path | None = None,
    scales=HAND_SCALES,
    grasps: tuple[int, ...] | None = None,
    pairs: Sequence[tuple[int, str]] | None = None,
    command: str = "python -m handsim.motion.postures",
) -> Path:
    """Compute every (grasp, object, scale) posture and write the CSV table.

    ``grasps``: recompute only these and keep the table's other rows. ``pairs``:
    the (grasp, catalogue object) pairs of the table instead of every grasp on its
    :data:`GRASP_OBJECTS` (a table for :class:`~handsim.motion.synth.TrajectoryGenerator`'s
    ``pairs``; ``grasps`` must then be None). ``command``: how the table was built,
    for its header.
    """
    import handsim

    hand = load_hand("hand15")
    path = Path(path) if path is not None else table_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    if pairs is not None and grasps is not None:
        raise HandsimError("build_table takes grasps or pairs, not both")
    t0 = time.perf_counter()
    old = {}
    if grasps is not None:
        table = load_table(str(path))
        for (g, obj), qs in table.q.items():
            for i, s in enumerate(table.scales):
                n, fingers, status = table.info[(g, obj)][i]
                old[(g, obj, round(float(s), 2))] = PostureResult(
                    g, obj, float(s), qs[i], qs[i], n, fingers, status
                )
    todo = [(g, o) for g in GRASP_IDS for o in GRASP_OBJECTS[g]] if pairs is None else pairs
    rows = []
    for g, obj in todo:
        for s in scales:
            if grasps is not None and g not in grasps:
                r = old[(g, obj, round(float(s), 2))]
            else:
                r = close_rule(hand, g, obj, s)
            rows.append(r)
            log.info("grasp %d %s scale %.2f: %s (%d contacts)", g, obj, s, r.status, r.n_contacts)
    with path.open("w", newline="") as fh:
        what = (
            "the 33 Feix grasps on their catalogue objects"
            if pairs is None
            else f"{len(todo)} (grasp, catalogue object) pairs"
        )
        fh.write(
            f"# Final postures of {what} (rad, hand15\n"
            "# coordinates), made by handsim.motion.postures.close_rule: the hand-written\n"
            "# rule of each grasp (GRASP_RULES) run through planners.closing.approach and\n"
            "# close_hand on the object scaled 1/hand_scale.\n"
            f"# Built by `{command}` with handsim {handsim.__version__}"
            f" in {time.perf_counter() - t0:.0f} s"
            + ("" if grasps is None else f" (only grasps {list(grasps)} recomputed)")
            + ".\n"
        )
        w = csv.writer(fh)
        w.writerow(
            ["grasp_id", "grasp_name", "object", "hand_scale", "n_contacts", "fingers", "status"]
            + [f"{n}_rad" for n in hand.joint_names]
        )
        for r in rows:
            w.writerow(
                [r.grasp_id, GRASP_NAMES[r.grasp_id], r.object, f"{r.hand_scale:.2f}"]
                + [r.n_contacts, r.fingers, r.status]
                + [f"{v:.5f}" for v in r.q]
            )
    return path


@dataclass(frozen=True)
class PostureTable:
    """The shipped final postures: ``q[(grasp_id, object)]`` is (len(scales), 15)."""

    scales: np.ndarray
    q: dict[tuple[int, str], np.ndarray]
    info: dict[tuple[int, str], list[tuple[int, str, str]]]

    def posture(self, grasp_id: int, object_name: str, hand_scale: float) -> np.ndarray:
        """(15,) final posture for a hand scale (linear between the table's scales)."""
        key = (int(grasp_id), object_name)
        if key not in self.q:
            raise HandsimError(f"no final posture for grasp {grasp_id} on {object_name!r}")
        qs = self.q[key]
        s = float(np.clip(hand_scale, self.scales[0], self.scales[-1]))
        return np.array([np.interp(s, self.scales, qs[:, j]) for j in range(qs.shape[1])])


@functools.lru_cache(maxsize=2)
def load_table(path: str | None = None) -> PostureTable:
    path = Path(path) if path is not None else table_path()
    if not path.exists():
        raise AssetError(f"final posture table missing: {path} (python -m handsim.motion.postures)")
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    by_key: dict[tuple[int, str], list[tuple[float, np.ndarray, tuple]]] = {}
    joint_cols = [c for c in rows[0] if c.endswith("_rad")]
    if len(joint_cols) != 15:
        raise AssetError(f"{path}: expected 15 joint columns, got {len(joint_cols)}")
    for r in rows:
        key = (int(r["grasp_id"]), r["object"])
        q = np.array([float(r[c]) for c in joint_cols])
        by_key.setdefault(key, []).append(
            (float(r["hand_scale"]), q, (int(r["n_contacts"]), r["fingers"], r["status"]))
        )
    scales = None
    q, info = {}, {}
    for key, items in by_key.items():
        items.sort(key=lambda x: x[0])
        s = np.array([x[0] for x in items])
        if scales is None:
            scales = s
        elif not np.allclose(s, scales):
            raise AssetError(f"{path}: grasp {key} has scales {s}, others {scales}")
        q[key] = np.array([x[1] for x in items])
        info[key] = [x[2] for x in items]
    return PostureTable(np.asarray(scales), q, info)


def main(argv=None) -> int:  # pragma: no cover - the table's build script
    import argparse

    parser = argparse.ArgumentParser(description="rebuild the final posture table")
    parser.add_argument("--out", default=None)
    parser.add_argument("--grasps", default=None, help="recompute only these (comma list)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    grasps = None if args.grasps is None else tuple(int(g) for g in args.grasps.split(","))
    path = build_table(args.out, grasps=grasps)
    logging.getLogger(__name__).info("wrote %s", path)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
