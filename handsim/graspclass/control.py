"""Classifier-driven synergy control of the simulated hand (seed 001 §4.3-4.4, Fig. 15).

A trial's first frames -> the CNN's predicted type (soft vote, :func:`predict_trials`)
-> that type's synergy posture (its mean final posture over the training trials,
projected on the first three synergies of the training frames, seed 001 §4.3: "based
on the three principal components"; read out in hand15's coordinates by
:func:`handsim.motion.trials.to_hand15`, finger abduction from SynGrasp's q̄, which
the HUST joint set does not measure) -> the simulated hand executes it on the object
the subject was grasping and the project's physics protocol judges the grasp.

Execution (ours; the seed gives none). By default (``method="search"``) the palm
placement is searched (:func:`handsim.sim.placement.search_grasp`: 300 palm
placements, every finger and the thumb closed from the ``open`` pose toward the
synergy posture and on up to ``reach`` times the way by SynGrasp's SGcloseHand rule,
the force-closure grasp of largest L1 ε within ``tol`` of exact non-penetration).
``method="rule"`` is the fixed placement of the three palm grasps of group 1 (the
earlier execution): the palm ``gap`` from the object along the palm normal, the
object's centre ``palm_y`` along the palm (fingers +y), its longest principal axis
across the palm (x), each finger closed as one piece until it touches
(:func:`handsim.sim.heuristic.close_fingers`, ``clearance`` short of contact).
:func:`handsim.sim.validate.validate` then grips (the strict protocol presses at the
grasp's contacts; a grasp without contacts squeezes along the first Santello synergy)
and applies its protocol (``disturb``: 1 g along ±x, ±y, ±z).

Objects: the seed's cube, sphere and rod (Fig. 11), paired with group 1's types as
power disk -> cube, power sphere -> sphere, large diameter -> rod; and each type's
catalogue objects (:data:`handsim.motion.taxonomy.GRASP_OBJECTS`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.graspclass.synergies import SynergyAnalysis, synergy_postures
from handsim.hand import Hand
from handsim.motion.taxonomy import GRASP_OBJECTS
from handsim.motion.trials import Trial, to_hand15
from handsim.objects import load
from handsim.sim.config import SimConfig
from handsim.sim.heuristic import close_fingers
from handsim.sim.placement import (
    object_from_palm,
    palm_axes,
    search_grasp,
)
from handsim.sim.result import SimResult
from handsim.sim.validate import validate

#: The seed's three test objects (Fig. 11: square, spherical and rod-shaped) as
#: primitives (m, kg), and the group-1 type each is paired with.
PRIMITIVES: dict[str, str] = {
    "cube": "primitive:box:0.05,0.05,0.05:0.12",
    "sphere": "primitive:sphere:0.0275:0.058",
    "rod": "primitive:cylinder:0.02,0.16:0.15",
}
PRIMITIVE_OF_TYPE: dict[int, str] = {10: "cube", 11: "sphere", 1: "rod"}
#: Synergies the control posture keeps (seed 001 §4.3).
CONTROL_SYNERGIES = 3


@dataclass(frozen=True)
class Placement:
    """Where the palm goes relative to the object (see the module docstring): the
    object's centre ``palm_y`` (m) along the palm (the knuckles are at 82 mm), its
    surface ``gap`` (m) from the palm face; fingers close up to ``reach`` times the way
    from open to the synergy posture and stop ``clearance`` (m) before contact."""

    palm_y: float = 0.08
    gap: float = 0.002
    reach: float = 1.5
    clearance: float = 0.0005


#: palm_y per primitive: on a grid of 0.06, 0.07, 0.08, 0.09, 0.10 m, the value at
#: which the most of the three group-1 synergy postures held the object — postures of
#: the synthetic set of *seed 1* (12 subjects), not of the evaluated seed-0 set. No
#: single value suited all three (docs/graspclass.md). Catalogue objects: 0.08 m.
PLACEMENTS: dict[str, Placement] = {
    "rod": Placement(palm_y=0.07),
    "cube": Placement(palm_y=0.09),
    "sphere": Placement(palm_y=0.09),
}
DEFAULT_PLACEMENT = Placement()


def type_postures(
    hand: Hand, analysis: SynergyAnalysis, trials: Sequence[Trial], k: int = CONTROL_SYNERGIES
) -> dict[int, np.ndarray]:
    """Feix number -> (15,) hand15 synergy posture (rad) of each type in ``trials``."""
    finals = np.array([t.final_pose() for t in trials])
    labels = [t.grasp_id for t in trials]
    out = {}
    for g, q16 in synergy_postures(analysis, finals, labels, k).items():
        out[g] = np.clip(to_hand15(q16), hand.lower, hand.upper)
    return out


OBJECT_SETS = ("primitives", "catalogue", "all")


def objects_for(grasp_id: int, which: str = "all") -> list[tuple[str, str]]:
    """(name, spec) of the objects a type is executed on: "primitives" (the seed's
    object of that type, group 1 only), "catalogue" (its catalogue objects) or "all"."""
    if which not in OBJECT_SETS:
        raise HandsimError(f"objects must be one of {OBJECT_SETS}, got {which!r}")
    out = []
    if which != "catalogue" and grasp_id in PRIMITIVE_OF_TYPE:
        name = PRIMITIVE_OF_TYPE[grasp_id]
        out.append((name, PRIMITIVES[name]))
    if which != "primitives":
        out += [(o, f"ycb:{o}") for o in GRASP_OBJECTS[grasp_id]]
    return out


def placement_for(name: str) -> Placement:
    return PLACEMENTS.get(name, DEFAULT_PLACEMENT)


def palm_pose(obj, placement: Placement) -> np.ndarray:
    """(4, 4) object_from_palm of the rule's placement (module docstring)."""
    return object_from_palm(obj, palm_axes(obj, 2), 0.0, placement.palm_y, placement.gap)


def synergy_grasp(
    hand: Hand, obj, q_synergy: np.ndarray, placement: Placement = Placement()
) -> Grasp:
    """The grasp the hand executes for one synergy posture on one object."""
    object_from_palm = palm_pose(obj, placement)
    q_open = hand.pose("open")
    q_to = np.clip(q_open + placement.reach * (q_synergy - q_open), hand.lower, hand.upper)
    q = close_fingers(hand, obj, object_from_palm, q_open, q_to, placement.clearance)
    return Grasp(
        object_from_palm=object_from_palm,
        q=q,
        hand=hand.name,
        planner="graspclass-synergy",
        params={"palm_y": placement.palm_y, "gap": placement.gap, "reach": placement.reach},
        object_spec=obj.spec,
    )


#: How the predicted posture is placed (module docstring).
METHODS = ("search", "rule")


def execute(
    hand: Hand,
    spec: str,
    q_synergy: np.ndarray,
    protocol: str = "disturb",
    placement: Placement | None = None,
    observer=None,
    preset: str = "strict",
    method: str = "search",
) -> tuple[Grasp, SimResult]:
    """Place, close and simulate one synergy posture on the object ``spec`` under the
    simulator's ``preset`` (:meth:`handsim.sim.config.SimConfig.preset`): placed by the
    search (``method="search"``, :func:`search_grasp`) or by the rule (``"rule"``,
    ``placement`` by default that of the object, :func:`placement_for`)."""
    if method not in METHODS:
        raise HandsimError(f"method must be one of {METHODS}, got {method!r}")
    config = SimConfig.preset(preset)
    obj = load(spec)
    if method == "search":
        grasp = search_grasp(hand, obj, q_synergy, planner="graspclass-synergy")
    else:
        if placement is None:
            names = {v: k for k, v in PRIMITIVES.items()}
            placement = placement_for(names.get(spec, spec))
        grasp = synergy_grasp(hand, obj, q_synergy, placement)
    result = validate(hand, obj, grasp, protocol=protocol, seed=0, config=config, observer=observer)
    return grasp, result
