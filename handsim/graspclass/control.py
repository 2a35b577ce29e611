"""Classifier-driven synergy control of the simulated hand (seed 001 §4.3-4.4, Fig. 15).

A trial's first frames -> the CNN's predicted type (soft vote, :func:`predict_trials`)
-> that type's synergy posture (its mean final posture over the training trials,
projected on the first three synergies of the training frames, seed 001 §4.3: "based
on the three principal components"; read out in hand15's coordinates by
:func:`handsim.motion.trials.to_hand15`, finger abduction from SynGrasp's q̄, which
the HUST joint set does not measure) -> the simulated hand executes it on the object
the subject was grasping and the project's physics protocol judges the grasp.

Execution (our rule; the seed gives none): the palm faces the object, its face
``gap`` from the object's surface along the palm normal, the object's centre
``palm_y`` along the palm (fingers +y), the object's longest principal axis across the
palm (x) and its shortest along the palm normal (z) — the placement of the three palm
grasps of group 1. Each finger then closes from the ``open`` pose toward the synergy
posture and on along the same direction, up to ``reach`` times the way (clipped to the
joint limits), until it touches (:func:`handsim.sim.heuristic.close_fingers`, SynGrasp's
close-until-contact); :func:`handsim.sim.validate.validate` squeezes along the first
Santello synergy and applies its protocol (``disturb``: 1 g along ±x, ±y, ±z).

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
from handsim.sim.heuristic import PALM_FACE_Z, close_fingers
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
    """(4, 4) object_from_palm of the module docstring's placement."""
    axes = np.asarray(obj.principal_axes, dtype=float)  # rows, longest extent first
    r = axes.T.copy()
    if np.linalg.det(r) < 0:
        r[:, 2] *= -1
    verts = np.asarray(obj.mesh.vertices) - np.asarray(obj.center_mass)
    half = float(np.abs(verts @ r[:, 2]).max())  # extent along the palm normal
    centre_in_palm = np.array([0.0, placement.palm_y, PALM_FACE_Z - placement.gap - half])
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = np.asarray(obj.center_mass) - r @ centre_in_palm
    return t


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


def execute(
    hand: Hand,
    spec: str,
    q_synergy: np.ndarray,
    protocol: str = "disturb",
    placement: Placement | None = None,
    observer=None,
    preset: str = "strict",
) -> tuple[Grasp, SimResult]:
    """Place, close and simulate one synergy posture on the object ``spec``
    (``placement`` by default that of the object, :func:`placement_for`) under the
    simulator's ``preset`` (:meth:`handsim.sim.config.SimConfig.preset`)."""
    config = SimConfig.preset(preset)
    obj = load(spec)
    if placement is None:
        names = {v: k for k, v in PRIMITIVES.items()}
        placement = placement_for(names.get(spec, spec))
    grasp = synergy_grasp(hand, obj, q_synergy, placement)
    result = validate(hand, obj, grasp, protocol=protocol, seed=0, config=config, observer=observer)
    return grasp, result
