"""Annotated grasps for the energy planner: the JSON-lines format.

One annotated grasp per line of a ``.jsonl`` file (docs/energy.md has the full
description)::

    {"format": "handsim.annotated_grasp/1",
     "object": "ycb:tomato soup can",          # object spec (or a mesh path, below)
     "mesh": null,                              # optional mesh file (object frame)
     "world_from_palm": [[...], [...], [...], [0, 0, 0, 1]],   # m, object frame
     "joint_names": ["thumb_1", ...],           # the 15 independent joints
     "q": [...],                                # rad, in joint_names order
     "contacts": {"thumb_tip": [x, y, z],       # surface point (m, object frame)
                  "palm_centre": "unassigned",  # or "ground"
                  ...},                         # all 7 key parts of the hand
     "grasp_type": 24,                          # optional: Feix grasp number (1..33)
     "source": {...}}                           # free-form provenance

The object frame is the planner's: the centre of mass at the origin, the object
upright (up = +z). Key parts missing from ``contacts`` count as ``unassigned``.

:func:`record_from_grasp` makes one from a planned grasp: every contact is assigned
to the key part whose link touches (:func:`planners.closing.keypoint_of_link`).
``handsim.datasets.build`` plans and optionally validates such records.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handsim.errors import HandsimError
from handsim.hand import KEYPOINT_NAMES, load_hand
from handsim.motion.taxonomy import check_grasp_id
from handsim.objects import catalogue, load

log = logging.getLogger(__name__)

FORMAT = "handsim.annotated_grasp/1"
GROUND = "ground"
UNASSIGNED = "unassigned"


@dataclass(frozen=True)
class AnnotatedGrasp:
    """One training example: object, wrist pose, joint angles, per-part contacts.

    contacts : key part -> (3,) surface point (m), ``"ground"`` or ``"unassigned"``.
    grasp_type : Feix grasp number (:mod:`handsim.motion.taxonomy`), None if unlabelled.
    """

    object: str
    world_from_palm: np.ndarray  # (4, 4)
    q: np.ndarray  # (15,) rad
    joint_names: tuple[str, ...]
    contacts: dict[str, Any]
    mesh: str | None = None
    source: dict[str, Any] = field(default_factory=dict)
    grasp_type: int | None = None

    @property
    def object_key(self) -> str:
        return self.mesh if self.mesh else self.object

    def load_object(self):
        """The object of this grasp: its mesh file, else its spec."""
        return load(self.object_key)

    def assignment(self, part: str):
        return self.contacts.get(part, UNASSIGNED)

    def to_json(self) -> dict[str, Any]:
        contacts = {}
        for part in KEYPOINT_NAMES:
            c = self.assignment(part)
            contacts[part] = c if isinstance(c, str) else [float(x) for x in c]
        out = {
            "format": FORMAT,
            "object": self.object,
            "mesh": self.mesh,
            "world_from_palm": np.asarray(self.world_from_palm, float).tolist(),
            "joint_names": list(self.joint_names),
            "q": [float(x) for x in self.q],
            "contacts": contacts,
        }
        if self.grasp_type is not None:
            out["grasp_type"] = int(self.grasp_type)
        return out | {"source": self.source}

    @classmethod
    def from_json(cls, data: dict[str, Any], where: str = "record") -> AnnotatedGrasp:
        if not isinstance(data, dict):
            raise HandsimError(f"{where}: an annotated grasp must be a JSON object")
        fmt = data.get("format", FORMAT)
        if fmt != FORMAT:
            raise HandsimError(f"{where}: format must be {FORMAT!r}, got {fmt!r}")
        for key in ("object", "world_from_palm", "q", "contacts"):
            if key not in data:
                raise HandsimError(f"{where}: missing key {key!r}")
        t = np.asarray(data["world_from_palm"], dtype=float)
        if t.shape != (4, 4) or not np.all(np.isfinite(t)):
            raise HandsimError(f"{where}: world_from_palm must be a finite 4x4, got {t.shape}")
        r = t[:3, :3]
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-5:
            raise HandsimError(f"{where}: world_from_palm rotation must be orthonormal")
        q = np.asarray(data["q"], dtype=float)
        names = tuple(data.get("joint_names", ()))
        if names and len(names) != len(q):
            raise HandsimError(
                f"{where}: joint_names ({len(names)}) and q ({len(q)}) differ in length"
            )
        contacts: dict[str, Any] = {}
        raw = data["contacts"]
        if not isinstance(raw, dict):
            raise HandsimError(f"{where}: contacts must be an object keyed by key part")
        for part, value in raw.items():
            if part not in KEYPOINT_NAMES:
                raise HandsimError(
                    f"{where}: contact key part must be one of {KEYPOINT_NAMES}, got {part!r}"
                )
            if isinstance(value, str):
                if value not in (GROUND, UNASSIGNED):
                    raise HandsimError(
                        f"{where}: contacts[{part!r}] must be a point, 'ground' or "
                        f"'unassigned', got {value!r}"
                    )
                contacts[part] = value
            else:
                p = np.asarray(value, dtype=float)
                if p.shape != (3,) or not np.all(np.isfinite(p)):
                    raise HandsimError(f"{where}: contacts[{part!r}] must be [x, y, z] (m)")
                contacts[part] = p
        grasp_type = data.get("grasp_type")
        if grasp_type is not None:
            try:
                grasp_type = check_grasp_id(grasp_type, "grasp_type")
            except HandsimError as exc:
                raise HandsimError(f"{where}: {exc}") from None
        return cls(
            grasp_type=grasp_type,
            object=str(data["object"]),
            world_from_palm=t,
            q=q,
            joint_names=names,
            contacts=contacts,
            mesh=data.get("mesh"),
            source=dict(data.get("source") or {}),
        )


def write_jsonl(records: Iterable[AnnotatedGrasp], path: str | Path) -> int:
    """Write records, one per line; returns the count."""
    n = 0
    with open(path, "w") as fh:
        for rec in records:
            fh.write(json.dumps(rec.to_json()) + "\n")
            n += 1
    return n


def read_jsonl(path: str | Path) -> list[AnnotatedGrasp]:
    """Read a ``.jsonl`` of annotated grasps (blank lines ignored)."""
    path = Path(path)
    if not path.is_file():
        raise HandsimError(f"annotated grasp file not found: {path}")
    out = []
    for i, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
        except json.JSONDecodeError as exc:
            raise HandsimError(f"{path}:{i}: not valid JSON: {exc}") from None
        out.append(AnnotatedGrasp.from_json(data, where=f"{path}:{i}"))
    return out


def catalogue_specs() -> list[str]:
    """Every catalogue object spec (``ycb:<id>``), in catalogue order."""
    return [e.spec for e in catalogue.entries()]


def imported_specs() -> list[str]:
    """20 objects of pybullet_data that no planner was tuned on, chosen without
    looking at results: the duck, the teddy bear, the mug and the first 17 of the
    procedurally generated ``random_urdfs`` (000-016)."""
    return ["pybullet:duck", "pybullet:teddy", "pybullet:mug"] + [
        f"pybullet:random/{i:03d}" for i in range(17)
    ]


# ---------------------------------------------------------------------- building
def record_from_grasp(grasp, spec: str, source: dict[str, Any] | None = None) -> AnnotatedGrasp:
    """An annotated grasp from a planned :class:`handsim.grasp.Grasp`.

    Each key part gets the contact made by its link (the one closest to the key
    point when several); parts without a contact are ``unassigned``.
    """
    contacts: dict[str, Any] = {p: UNASSIGNED for p in KEYPOINT_NAMES}
    c = grasp.contacts
    if c is not None:
        for point, kp in zip(c.points, c.keypoints, strict=True):
            if kp in contacts and isinstance(contacts[kp], str):
                contacts[kp] = np.asarray(point, float)
    names = load_hand("hand15").joint_names if len(grasp.q) == 15 else ()
    return AnnotatedGrasp(
        object=spec,
        world_from_palm=np.asarray(grasp.object_from_palm, float),
        q=np.asarray(grasp.q, float),
        joint_names=tuple(names),
        contacts=contacts,
        source=dict(source or {}),
    )
