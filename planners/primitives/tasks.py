"""Which movements are the seed's "tasks", and how each category is approached.

Seed 003 recorded one grasping task per object: 50 parametric objects (spheres, cubes,
columns, disks, prisms) and tools; "the grasping posture for each kind of object was
unified", every subject using one grasp per category. Two task sets stand for that
here (docs/primitives.md):

- **"seed"** (:func:`seed_tasks`, the shipped model's): every catalogue object (44)
  with its category's one grasp (:data:`SEED_GRASP`); the final postures are the
  project's closing of that grasp's rule on the object (``planners/data/
  primitives_postures.csv``, :func:`seed_table`), the movements the synthetic
  generator's (:class:`handsim.motion.synth.TrajectoryGenerator` with ``pairs``).
- **"dataset"** (:func:`dataset_tasks`): the project's synthetic dataset as shipped,
  the 33 Feix grasps on three catalogue objects each (99 pairs, 38 objects, most
  under several grasps). Each object becomes one task: the first grasp of its
  category's list (:data:`PREFERRED_GRASPS`) that the dataset has for it, so a
  category mixes several grasp types.

The approach rule of each category (:data:`APPROACH`), after the seed's "Category"
paragraphs and its Fig. 3B protocol: spheres and disks from the top (the palm faces
the shortest axis), cubes by the smallest dimension, prolate objects from the side
(long axis across the palm, the fingers wrapping round it), oblate ones by their
smallest dimension, small thin ones in a lateral grasp (long axis along the fingers,
thin axis across the palm, pinched between the thumb and the side of the index).
These are the palm placements of the seed grasps' own rules
(:data:`handsim.motion.postures.GRASP_RULES`).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

from handsim.errors import HandsimError
from handsim.motion.taxonomy import GRASP_OBJECTS

#: Seed category -> the one Feix grasp of the "seed" task set: precision sphere for
#: spheres and disks (precision disk, 12, has the same rule) and for cubes (the seed:
#: cube grasps are "quite similar" to sphere grasps), prismatic 4-finger from the side
#: for prolate objects (fingertips along the object opposite the thumb), extension
#: type for oblate ones (by the smallest dimension, MCP flexed and PIP straight: the
#: seed's primitive 2), lateral for small thin ones.
SEED_GRASP: dict[int, int] = {1: 13, 2: 13, 3: 6, 4: 18, 5: 16}
#: The shipped final postures of the "seed" tasks (built by ``handsim primitives postures``).
SEED_TABLE = "primitives_postures.csv"

#: Seed category (1..5) -> Feix grasps in order of preference (the seed's subjects
#: picked objects up with precision grasps unless the object asked otherwise).
PREFERRED_GRASPS: dict[int, tuple[int, ...]] = {
    # spheres and disks: precision sphere/disk, then the other sphere grasps, power last
    1: (13, 12, 27, 14, 26, 28, 11, 10, 9, 24, 33, 3, 1, 15),
    # cubes: like small spheres (the seed: sphere03 and cube02 coincide)
    2: (9, 24, 33, 13, 27, 14, 30, 18),
    # prolate: fingertips along the object, opposite the thumb, then the wraps
    3: (6, 7, 3, 2, 1, 30, 29, 31, 15),
    # oblate: by the smallest dimension
    4: (18, 22, 30, 16, 4, 17, 2, 15, 19),
    # small and thin: lateral grasps first
    5: (16, 25, 29, 8, 20, 7, 21, 23, 5, 19, 32),
}

#: Categories whose objects a category borrows when it has fewer than the model's
#: ``min_objects`` of its own (the seed: cube grasps are "quite similar" to sphere
#: grasps; small thin objects are held like thin columns).
PARTNER = {1: 2, 2: 1, 3: 5, 4: 3, 5: 3}


@dataclass(frozen=True)
class Approach:
    """How the hand is put on an object of a category.

    orient : palm axes (x across the palm, y along the fingers, z out of the back of
        the hand) that the object's principal axes (longest, middle, shortest) lie
        along, as in :mod:`handsim.motion.postures`.
    place : "pad" — the object's centre at the midpoint of the thumb tip and the
        tips of the fingers that close, at the predicted final posture; "side" —
        midway between the thumb tip and the index's middle phalanx.
    """

    orient: str
    place: str


APPROACH: dict[int, Approach] = {
    1: Approach("xyz", "pad"),  # from the top: the palm faces the shortest axis
    2: Approach("xyz", "pad"),  # by the smallest dimension
    3: Approach("xyz", "pad"),  # from the side: the long axis across the palm
    4: Approach("xyz", "pad"),  # by the smallest dimension, palm on the flat face
    5: Approach("yzx", "side"),  # lateral: long axis along the fingers
}


@dataclass(frozen=True)
class Task:
    """One object and the grasp its movements use."""

    object: str
    grasp_id: int
    category: int


def seed_tasks(categories: dict[str, int]) -> list[Task]:
    """One task per object (object -> category 1..5): its category's seed grasp."""
    return [Task(o, SEED_GRASP[c], c) for o, c in sorted(categories.items())]


def seed_table() -> str:
    """Path of the shipped final postures of the "seed" tasks."""
    return str(resources.files("planners").joinpath("data", SEED_TABLE))


def dataset_tasks(categories: dict[str, int]) -> list[Task]:
    """One task per dataset object, given each object's category (object -> 1..5).

    Objects are those of :data:`~handsim.motion.taxonomy.GRASP_OBJECTS`; an object
    none of whose grasps its category lists is left out."""
    grasps_of: dict[str, list[int]] = {}
    for g, objects in GRASP_OBJECTS.items():
        for o in objects:
            grasps_of.setdefault(o, []).append(g)
    tasks = []
    for obj in sorted(grasps_of):
        if obj not in categories:
            raise HandsimError(f"no category given for dataset object {obj!r}")
        c = categories[obj]
        chosen = next((g for g in PREFERRED_GRASPS[c] if g in grasps_of[obj]), None)
        if chosen is not None:
            tasks.append(Task(obj, chosen, c))
    return tasks


def dataset_objects() -> list[str]:
    """Catalogue ids of the objects in the synthetic dataset, sorted."""
    return sorted({o for objects in GRASP_OBJECTS.values() for o in objects})
