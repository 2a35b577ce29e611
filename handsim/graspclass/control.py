"""Classifier-driven synergy control of the simulated hand (seed 001 §4.3-4.4, Fig. 15).

A trial's first frames -> the CNN's predicted type (soft vote, :func:`predict_trials`)
-> that type's synergy posture (its mean final posture over the training trials,
projected on the first three synergies of the training frames, seed 001 §4.3: "based
on the three principal components"; read out in hand15's coordinates by
:func:`handsim.motion.trials.to_hand15`, finger abduction from SynGrasp's q̄, which
the HUST joint set does not measure) -> the simulated hand executes it on the object
the subject was grasping and the project's physics protocol judges the grasp.

Execution (ours; the seed gives none). By default (``method="search"``) the palm
placement is searched: :data:`SEARCH_GRID` places the palm facing the object along its
shortest or its middle principal axis, turned about the palm normal, the object's
centre shifted across and along the palm, its surface ``gap`` from the palm face; at
each placement every finger and the thumb close from the ``open`` pose toward the
synergy posture and on along the same direction, up to ``reach`` times the way, by
SynGrasp's SGcloseHand rule (:func:`handsim.sim.wrap.close_chain`: a link that
touches stops the joints that move it, the distal ones go on); the links within
``tol`` of the object are the grasp's contacts. The placement whose grasp is force
closure with the largest L1 ε (:mod:`handsim.quality`; no simulation) and penetrates
the object by at most ``tol`` in exact geometry (:mod:`handsim.penetration`) wins.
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

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handsim.contacts import Contacts
from handsim.errors import HandsimError
from handsim.grasp import Grasp
from handsim.graspclass.synergies import SynergyAnalysis, synergy_postures
from handsim.hand import Hand
from handsim.motion.taxonomy import GRASP_OBJECTS
from handsim.motion.trials import Trial, to_hand15
from handsim.objects import load
from handsim.penetration import penetration
from handsim.quality import evaluate
from handsim.sim.config import SimConfig
from handsim.sim.heuristic import PALM_FACE_Z, close_fingers
from handsim.sim.result import SimResult
from handsim.sim.validate import validate
from handsim.sim.wrap import SphereCover, close_chain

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


def _object_from_palm(obj, r: np.ndarray, x: float, y: float, gap: float) -> np.ndarray:
    """(4, 4) object_from_palm with the palm axes ``r`` (columns, object frame), the
    object's centre at (x, y) in the palm plane and its surface ``gap`` below the palm
    face along the palm normal."""
    verts = np.asarray(obj.mesh.vertices) - np.asarray(obj.center_mass)
    half = float(np.abs(verts @ r[:, 2]).max())  # extent along the palm normal
    centre_in_palm = np.array([x, y, PALM_FACE_Z - gap - half])
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = np.asarray(obj.center_mass) - r @ centre_in_palm
    return t


def _palm_axes(obj, normal_axis: int) -> np.ndarray:
    """Palm axes (columns): across the palm the longest of the two other principal
    axes, along the palm normal the principal axis ``normal_axis`` (0 longest)."""
    axes = np.asarray(obj.principal_axes, dtype=float)  # rows, longest extent first
    across, along = (k for k in range(3) if k != normal_axis)
    r = np.column_stack([axes[across], axes[along], axes[normal_axis]])
    if np.linalg.det(r) < 0:
        r[:, 2] *= -1
    return r


def palm_pose(obj, placement: Placement) -> np.ndarray:
    """(4, 4) object_from_palm of the rule's placement (module docstring)."""
    return _object_from_palm(obj, _palm_axes(obj, 2), 0.0, placement.palm_y, placement.gap)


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


#: The placement search: the principal axis along the palm normal (2 shortest,
#: 1 middle), the turn about the palm normal (deg), the object's centre across (x) and
#: along (y) the palm (m; the knuckles are at 82 mm): 2 x 6 x 5 x 5 = 300 placements.
SEARCH_GRID = {
    "normal_axis": (2, 1),
    "turn_deg": (0.0, 30.0, 60.0, 90.0, 120.0, 150.0),
    "palm_x": (-0.02, -0.01, 0.0, 0.01, 0.02),
    "palm_y": (0.05, 0.06, 0.07, 0.08, 0.09),
}
#: A link this close (m) to the object touches it; the deepest exact penetration a
#: searched grasp may have.
SEARCH_TOL = 0.001
#: Fewer contacts than this cannot be force closure with hard fingers here; skipped.
MIN_CONTACTS = 3
METHODS = ("search", "rule")


def search_placements(obj, gap: float = 0.002) -> list[tuple[np.ndarray, dict]]:
    """(object_from_palm, its grid values) of every placement of :data:`SEARCH_GRID`."""
    out = []
    grid = SEARCH_GRID
    for axis, turn, x, y in itertools.product(
        grid["normal_axis"], grid["turn_deg"], grid["palm_x"], grid["palm_y"]
    ):
        c, s = np.cos(np.radians(turn)), np.sin(np.radians(turn))
        r = _palm_axes(obj, axis) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        values = {"normal_axis": axis, "turn_deg": turn, "palm_x": x, "palm_y": y, "gap": gap}
        out.append((_object_from_palm(obj, r, x, y, gap), values))
    return out


def close_chains(
    hand: Hand, obj, object_from_palm: np.ndarray, q_from: np.ndarray, q_to: np.ndarray,
    tol: float = SEARCH_TOL,
) -> np.ndarray:  # fmt: skip
    """Each finger, then the thumb, closed from ``q_from`` toward ``q_to`` by the
    SGcloseHand rule (:func:`handsim.sim.wrap.close_chain`; sphere cover against the
    object's signed distance); the closed posture (15,)."""
    q = np.asarray(q_from, dtype=float).copy()
    names = hand.joint_names
    for chain in ("index", "middle", "ring", "little", "thumb"):
        cols = [i for i, n in enumerate(names) if n.startswith(chain + "_")]
        target = q.copy()
        target[cols] = np.asarray(q_to, dtype=float)[cols]
        cover = SphereCover(hand, obj, object_from_palm, chain + "_")
        q = close_chain(cover, hand, q, target, tol)[0]
    return q


def cover_contacts(
    hand: Hand, obj, object_from_palm: np.ndarray, q: np.ndarray, tol: float = SEARCH_TOL
) -> Contacts | None:
    """One contact per link within ``tol`` of the object (the object point nearest its
    nearest cover sphere, the inward normal there); None when a sphere penetrates
    deeper than ``tol``."""
    cover = SphereCover(hand, obj, object_from_palm, "")
    gap, centres = cover.gaps(np.asarray(q, dtype=float)[None])
    if gap.min() < -tol:
        return None
    links, nearest = cover.touching_spheres(gap[0], centres[0], tol)
    if not links:
        return Contacts(np.zeros((0, 3)), np.zeros((0, 3)))
    points, _, normals = obj.closest(nearest)
    names = tuple(hand.link_names[li] for li in links)
    return Contacts(points, -normals, links=names, keypoints=(None,) * len(names))


def search_grasp(
    hand: Hand, obj, q_synergy: np.ndarray, reach: float = 1.5, gap: float = 0.002,
    tol: float = SEARCH_TOL,
) -> Grasp:  # fmt: skip
    """The searched execution of one synergy posture on one object (module docstring):
    the force-closure grasp of largest L1 ε among :func:`search_placements`, with
    contacts, every metric and its exact penetration; when none is force closure (or
    none is within ``tol`` in exact geometry) the best of the rest."""
    q_open = hand.pose("open")
    q_to = np.clip(q_open + reach * (q_synergy - q_open), hand.lower, hand.upper)
    scored = []
    for k, (t, values) in enumerate(search_placements(obj, gap)):
        q = close_chains(hand, obj, t, q_open, q_to, tol)
        contacts = cover_contacts(hand, obj, t, q, tol)
        if contacts is None or len(contacts.links) < MIN_CONTACTS:
            continue
        grasp = Grasp(
            object_from_palm=t, q=q, contacts=contacts, q_pregrasp=q_open, hand=hand.name,
            planner="graspclass-synergy", params={**values, "reach": reach, "method": "search"},
            object_spec=obj.spec,
        )  # fmt: skip
        report = evaluate(hand, obj, grasp, metrics=("force_closure", "hull"))
        scored.append((not report.force_closure, -report.epsilon_l1, k, grasp))
    if not scored:
        raise HandsimError(
            f"no placement of the search grid gives {MIN_CONTACTS} contacts on {obj.spec}"
        )
    scored.sort(key=lambda s: s[:3])
    fallback = None
    for *_, grasp in scored:
        depth = penetration(hand, obj, grasp.q, grasp.object_from_palm).depth
        grasp = dataclasses.replace(grasp, penetration=depth)
        if depth <= tol:
            return dataclasses.replace(grasp, metrics=evaluate(hand, obj, grasp))
        fallback = fallback or grasp
    return dataclasses.replace(fallback, metrics=evaluate(hand, obj, fallback))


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
        grasp = search_grasp(hand, obj, q_synergy)
    else:
        if placement is None:
            names = {v: k for k, v in PRIMITIVES.items()}
            placement = placement_for(names.get(spec, spec))
        grasp = synergy_grasp(hand, obj, q_synergy, placement)
    result = validate(hand, obj, grasp, protocol=protocol, seed=0, config=config, observer=observer)
    return grasp, result
