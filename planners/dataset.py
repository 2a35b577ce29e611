"""Annotated grasps for the energy planner: the JSON-lines format, objects, building.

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
     "source": {...}}                           # free-form provenance

The object frame is the planner's: the centre of mass at the origin, the object
upright (up = +z). Key parts missing from ``contacts`` count as ``unassigned``.

``build`` makes such records from any registered planner (the synergy planner by
default): every grasp's contacts are assigned to the key part whose link touches
(:func:`planners.closing.keypoint_of_link`), optionally keeping only the grasps
that pass the physics validation (``handsim.sim.validate``, protocol "disturb").
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from handsim.errors import HandsimError
from handsim.hand import KEYPOINT_NAMES

log = logging.getLogger(__name__)

FORMAT = "handsim.annotated_grasp/1"
GROUND = "ground"
UNASSIGNED = "unassigned"


@dataclass(frozen=True)
class AnnotatedGrasp:
    """One training example: object, wrist pose, joint angles, per-part contacts.

    contacts : key part -> (3,) surface point (m), ``"ground"`` or ``"unassigned"``.
    """

    object: str
    world_from_palm: np.ndarray  # (4, 4)
    q: np.ndarray  # (15,) rad
    joint_names: tuple[str, ...]
    contacts: dict[str, Any]
    mesh: str | None = None
    source: dict[str, Any] = field(default_factory=dict)

    @property
    def object_key(self) -> str:
        return self.mesh if self.mesh else self.object

    def assignment(self, part: str):
        return self.contacts.get(part, UNASSIGNED)

    def to_json(self) -> dict[str, Any]:
        contacts = {}
        for part in KEYPOINT_NAMES:
            c = self.assignment(part)
            contacts[part] = c if isinstance(c, str) else [float(x) for x in c]
        return {
            "format": FORMAT,
            "object": self.object,
            "mesh": self.mesh,
            "world_from_palm": np.asarray(self.world_from_palm, float).tolist(),
            "joint_names": list(self.joint_names),
            "q": [float(x) for x in self.q],
            "contacts": contacts,
            "source": self.source,
        }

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
        return cls(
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


# ---------------------------------------------------------------------- objects
class MeshObject:
    """A minimal planner object from a trimesh mesh (recentred on its centre of mass).

    Provides what the planners need: ``mesh``, ``signed_distance``, ``closest``,
    ``sample_surface``, ``characteristic_length``, ``mass``, ``center_mass``.
    """

    def __init__(self, mesh: trimesh.Trimesh, spec: str = "mesh", density: float = 500.0):
        from handsim.objects.queries import MeshQuery, SDFGrid

        mesh = mesh.copy()
        if mesh.is_watertight and mesh.volume > 0:
            mesh.apply_translation(-mesh.center_mass)
        self.mesh = mesh
        self.spec = spec
        self.mass = float(density * abs(mesh.volume)) if mesh.is_watertight else 0.1
        self.center_mass = np.zeros(3)
        self.characteristic_length = float(np.linalg.norm(mesh.vertices, axis=1).max())
        self._query = MeshQuery(mesh)
        self._grid = SDFGrid.build(self._query)

    def signed_distance(self, points) -> np.ndarray:
        return self._grid.signed_distance(np.asarray(points, float).reshape(-1, 3))

    def sdf_gradient(self, points) -> np.ndarray:
        return self._grid.gradient(np.asarray(points, float).reshape(-1, 3))

    def closest(self, points):
        c, d, n, _ = self._query.query(np.asarray(points, float).reshape(-1, 3))
        return c, np.abs(d), n

    def sample_surface(self, n: int, seed: int = 0):
        pts, fid = trimesh.sample.sample_surface(self.mesh, int(n), seed=int(seed))
        return np.asarray(pts), np.asarray(self.mesh.face_normals[fid])

    def __repr__(self) -> str:
        return f"MeshObject({self.spec!r})"


def _floats(text: str, n: int, spec: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise HandsimError(f"object spec {spec!r}: dimensions must be numbers (m)") from None
    if len(vals) != n or not all(v > 0 and math.isfinite(v) for v in vals):
        raise HandsimError(f"object spec {spec!r}: needs {n} positive dimensions (m)")
    return vals


def primitive_mesh(spec: str) -> trimesh.Trimesh:
    """``primitive:cylinder:R,H``, ``primitive:box:X,Y,Z``, ``primitive:sphere:R`` (m)."""
    parts = spec.split(":")
    if len(parts) != 3 or parts[0] != "primitive":
        raise HandsimError(
            f"primitive spec must be primitive:<cylinder|box|sphere>:<dims>, got {spec!r}"
        )
    kind, dims = parts[1], parts[2]
    if kind == "cylinder":
        r, h = _floats(dims, 2, spec)
        return trimesh.creation.cylinder(radius=r, height=h, sections=48)
    if kind == "box":
        return trimesh.creation.box(_floats(dims, 3, spec))
    if kind == "sphere":
        (r,) = _floats(dims, 1, spec)
        return trimesh.creation.icosphere(subdivisions=3, radius=r)
    raise HandsimError(f"primitive kind must be cylinder, box or sphere, got {kind!r}")


def load_object(spec: str, mesh: str | None = None):
    """An object for planning or training from a spec.

    ``primitive:...`` (see :func:`primitive_mesh`), a mesh file path (``.stl``,
    ``.obj``, ``.ply``, ``.off``, ``.glb``), or anything ``handsim.objects.load``
    accepts (``ycb:<name>``). ``mesh`` (a file) takes precedence when given.
    """
    if mesh:
        p = Path(mesh)
        if not p.is_file():
            raise HandsimError(f"mesh file not found: {mesh}")
        m = trimesh.load(p, force="mesh")
        return MeshObject(m, spec=spec or str(p))
    if spec.startswith("primitive:"):
        return MeshObject(primitive_mesh(spec), spec=spec)
    if (
        Path(spec).suffix.lower() in (".stl", ".obj", ".ply", ".off", ".glb")
        and Path(spec).is_file()
    ):
        return MeshObject(trimesh.load(spec, force="mesh"), spec=spec)
    import handsim.objects as objects

    loader = getattr(objects, "load", None)
    if loader is None:
        raise HandsimError(
            f"object spec {spec!r} needs the object catalogue (handsim.objects.load), "
            "which is not available; use primitive:... or a mesh file"
        )
    return loader(spec)


def catalogue_specs() -> list[str]:
    """Every catalogue object spec (``ycb:<id>``), in catalogue order."""
    from handsim.objects import catalogue

    return [e.spec for e in catalogue.entries()]


# ---------------------------------------------------------------------- building
def record_from_grasp(grasp, spec: str, source: dict[str, Any] | None = None) -> AnnotatedGrasp:
    """An annotated grasp from a planned :class:`planners.grasp.Grasp`.

    Each key part gets the contact made by its link (the one closest to the key
    point when several); parts without a contact are ``unassigned``.
    """
    contacts: dict[str, Any] = {p: UNASSIGNED for p in KEYPOINT_NAMES}
    c = grasp.contacts
    if c is not None:
        for point, kp in zip(c.points, c.keypoints, strict=True):
            if kp in contacts and isinstance(contacts[kp], str):
                contacts[kp] = np.asarray(point, float)
    from handsim.hand import load_hand

    names = load_hand("hand15").joint_names if len(grasp.q) == 15 else ()
    return AnnotatedGrasp(
        object=spec,
        world_from_palm=np.asarray(grasp.world_from_palm, float),
        q=np.asarray(grasp.q, float),
        joint_names=tuple(names),
        contacts=contacts,
        source=dict(source or {}),
    )


def build(
    hand,
    objects: Sequence[str],
    planner: str = "synergy",
    n_per_object: int = 4,
    seed: int = 0,
    validate: bool = False,
    force_closure_only: bool = False,
    planner_params: dict[str, Any] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[AnnotatedGrasp]:
    """Annotated grasps of ``objects`` (specs) planned by a registered planner.

    With ``validate`` only grasps that pass ``handsim.sim.validate`` (disturb
    protocol) are kept; with ``force_closure_only`` only force-closure grasps.
    ``progress(spec, kept, planned)`` is called per object.
    """
    from planners import base

    if not isinstance(n_per_object, int) or n_per_object < 1:
        raise HandsimError(f"n_per_object must be a positive integer, got {n_per_object!r}")
    records: list[AnnotatedGrasp] = []
    for i, spec in enumerate(objects):
        obj = load_object(spec)
        p = base.get(planner, **(planner_params or {}))
        t0 = time.perf_counter()
        try:
            grasps = p.plan(hand, obj, n_per_object, seed + i)
        except HandsimError as exc:  # one bad object must not end the build
            log.warning("dataset: %s: planner failed: %s", spec, exc)
            grasps = []
        plan_s = time.perf_counter() - t0
        kept = 0
        for rank, g in enumerate(grasps):
            src: dict[str, Any] = {
                "planner": planner,
                "params": {k: v for k, v in p.get_params().items() if _jsonable(v)},
                "seed": seed + i,
                "rank": rank,
                "plan_time_s": round(plan_s, 3),
                "epsilon_l1": _num(getattr(g.metrics, "epsilon_l1", None)),
                "force_closure": bool(getattr(g.metrics, "force_closure", False)),
            }
            if force_closure_only and not src["force_closure"]:
                continue
            if validate:
                from handsim.sim.validate import validate as sim_validate

                res = getattr(g, "sim", None)  # a planner's own physics check (disturb)
                if res is None or res.protocol != "disturb":
                    res = sim_validate(hand, obj, g, protocol="disturb", seed=0)
                src["validated"] = {
                    "protocol": "disturb",
                    "success": bool(res.success),
                    "status": res.status,
                    "displacement_mm": {k: float(v) for k, v in res.displacement_mm.items()},
                }
                if not res.success:
                    continue
            rec = record_from_grasp(g, str(getattr(obj, "spec", spec) or spec), src)
            if all(isinstance(rec.assignment(pt), str) for pt in KEYPOINT_NAMES):
                continue
            records.append(rec)
            kept += 1
        if progress is not None:
            progress(spec, kept, len(grasps))
        log.info("dataset: %s: kept %d of %d grasps", spec, kept, len(grasps))
    return records


def _num(v) -> float | None:
    return None if v is None else float(v)


def _jsonable(v) -> bool:
    try:
        json.dumps(v)
    except TypeError:
        return False
    return True
