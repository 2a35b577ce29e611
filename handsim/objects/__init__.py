"""Object catalogue, mesh import/repair and geometric queries.

>>> from handsim.objects import load
>>> mug = load("ycb:mug")
>>> d = mug.signed_distance(points)      # (n,), positive outside, metres

See docs/objects.md and objects/README.md.
"""

from __future__ import annotations

from handsim.objects.catalogue import CatalogueEntry, entries
from handsim.objects.core import GraspObject, ObjectLike
from handsim.objects.descriptor import CATEGORIES, ShapeDescriptor
from handsim.objects.loader import load

__all__ = [
    "CATEGORIES",
    "CatalogueEntry",
    "GraspObject",
    "ObjectLike",
    "ShapeDescriptor",
    "catalogue_specs",
    "entries",
    "load",
]


def catalogue_specs() -> list[str]:
    """``ycb:<id>`` spec of every catalogue object, in catalogue order."""
    return [e.spec for e in entries()]
