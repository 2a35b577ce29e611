"""`GraspObject`: a rigid object for planning and simulation, in SI units.

Frame: the mesh origin is the centre of mass (uniform density), the axes those of the
source (catalogue recipe or file). Sign convention of distances: positive outside.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import trimesh

from handsim.errors import HandsimError
from handsim.objects import decompose
from handsim.objects.descriptor import ShapeDescriptor, describe
from handsim.objects.queries import MeshQuery, SDFGrid, as_points, sdf_key

log = logging.getLogger(__name__)


@runtime_checkable
class ObjectLike(Protocol):
    """What the planners, the grasp analysis and the simulator read of an object.

    :class:`GraspObject` (from :func:`handsim.objects.load`) is the implementation;
    anything else passed where an object is expected needs the same members.
    """

    spec: str
    mesh: trimesh.Trimesh
    mass: float
    primitive: tuple[str, tuple[float, ...]] | None

    @property
    def center_mass(self) -> np.ndarray: ...

    @property
    def characteristic_length(self) -> float: ...

    @property
    def bounds(self) -> np.ndarray: ...

    @property
    def inertia(self) -> np.ndarray: ...

    @property
    def decomposition_path(self) -> Path: ...

    def signed_distance(self, points: np.ndarray, exact: bool = False) -> np.ndarray: ...

    def closest(
        self, points: np.ndarray, exact: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def sample_surface(self, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True, eq=False)
class GraspObject:
    """An object: watertight mesh (m, origin at the centre of mass) plus physical data.

    Build it with :func:`handsim.objects.load`. Geometry is cached on first use.
    """

    name: str
    spec: str
    mesh: trimesh.Trimesh  #: metres, origin at the centre of mass
    mass: float  #: kg
    shape_tag: str = "mesh"
    ycb_id: str | None = None
    repairs: tuple[str, ...] = ()  #: what the loader repaired ("warning: ..." = note only)
    #: convex parts in the mesh frame, computed on demand (None: convex mesh or CoACD)
    parts_fn: Callable[[], list[trimesh.Trimesh]] | None = field(default=None, repr=False)
    #: committed decomposition to use if its mesh hash matches (catalogue objects)
    shipped_decomposition: Path | None = field(default=None, repr=False)
    #: ("sphere" | "box" | "cylinder", sizes in m) for a primitive: the simulator
    #: then uses PyBullet's exact shape instead of the mesh's decomposition
    primitive: tuple[str, tuple[float, ...]] | None = None

    def __post_init__(self) -> None:
        if not (self.mass > 0 and np.isfinite(self.mass)):
            raise HandsimError(f"mass must be a positive number of kg, got {self.mass!r}")

    # ------------------------------------------------------------------ physical
    @functools.cached_property
    def volume(self) -> float:
        """m^3."""
        return float(self.mesh.volume)

    @property
    def density(self) -> float:
        """kg/m^3 (uniform)."""
        return self.mass / self.volume

    @functools.cached_property
    def center_mass(self) -> np.ndarray:
        """(3,) centre of mass in the object frame: zero up to round-off (m)."""
        return np.asarray(self.mesh.center_mass, dtype=float)

    @functools.cached_property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia tensor about the centre of mass, uniform density (kg m^2)."""
        return np.asarray(self.mesh.moment_inertia, dtype=float) * self.density

    @functools.cached_property
    def principal_inertia(self) -> tuple[np.ndarray, np.ndarray]:
        """``(moments (3,), axes (3, 3))``: columns of ``axes`` are the principal axes."""
        vals, vecs = np.linalg.eigh(self.inertia)
        if np.linalg.det(vecs) < 0:
            vecs[:, 2] *= -1
        return vals, vecs

    # ------------------------------------------------------------------ geometry
    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounding box (m)."""
        return np.asarray(self.mesh.bounds, dtype=float)

    @property
    def extents(self) -> np.ndarray:
        """(3,) axis-aligned extents (m)."""
        return np.asarray(self.mesh.extents, dtype=float)

    @functools.cached_property
    def characteristic_length(self) -> float:
        """Maximum distance of the surface from the centre of mass (m); the torque scale."""
        return float(np.linalg.norm(self.mesh.vertices - self.center_mass, axis=1).max())

    @functools.cached_property
    def descriptor(self) -> ShapeDescriptor:
        """Principal extents and the grasp category of seed 003 (see descriptor.py)."""
        return describe(self.mesh.convex_hull)

    @property
    def principal_axes(self) -> np.ndarray:
        """(3, 3) rows: axes of the hull's minimum-volume box, longest extent first."""
        return self.descriptor.axes

    @property
    def category(self) -> str:
        return self.descriptor.category_name

    @functools.cached_property
    def is_convex(self) -> bool:
        hull = self.mesh.convex_hull
        return bool(hull.volume - self.volume <= 1e-3 * hull.volume)

    @functools.cached_property
    def mesh_hash(self) -> str:
        return decompose.mesh_hash(self.mesh)

    def sample_surface(self, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``n`` evenly spread surface points and their outward unit normals, (n, 3) each.

        Uniform area sampling of 4 n candidates, thinned to ``n`` by farthest-point
        sampling (even spacing). Same ``seed`` -> same points.
        """
        if not isinstance(n, int | np.integer) or n < 1:
            raise HandsimError(f"n must be a positive integer, got {n!r}")
        rng = np.random.default_rng(seed)
        m = 4 * n if n <= 5000 else n
        pts, faces = trimesh.sample.sample_surface(self.mesh, m, seed=rng)
        if m > n:
            chosen = _farthest_points(pts, n, int(rng.integers(m)))
            pts, faces = pts[chosen], faces[chosen]
        return np.asarray(pts), np.asarray(self.mesh.face_normals[faces])

    # ------------------------------------------------------------------ queries
    @functools.cached_property
    def exact_query(self) -> MeshQuery:
        return MeshQuery(self.mesh)

    @functools.cached_property
    def sdf_grid(self) -> SDFGrid:
        """The signed-distance grid, built on first use and cached on disk by mesh hash
        and the grid's settings and algorithm (:func:`handsim.objects.queries.sdf_key`)."""
        path = decompose.cache_root() / "sdf" / f"{self.mesh_hash[:24]}-{sdf_key()}.npz"
        if path.is_file():
            try:
                return SDFGrid.load(path)
            except Exception as exc:  # a corrupt cache entry is rebuilt
                log.warning("ignoring unreadable SDF cache %s: %s", path, exc)
        grid = SDFGrid.build(self.exact_query)
        try:
            grid.save(path)
        except OSError as exc:
            log.warning("cannot write SDF cache %s: %s", path, exc)
        return grid

    def signed_distance(self, points: np.ndarray, exact: bool = False) -> np.ndarray:
        """Signed distance (n,) of ``points`` : (n, 3) to the surface; positive outside (m).

        ``exact=False`` interpolates the cached grid (fast; error <= ~0.5 mm within a
        few mm of the surface, an over-estimate far outside the grid box);
        ``exact=True`` computes it from the triangles.
        """
        if exact:
            return self.exact_query.query(points)[1]
        return self.sdf_grid.signed_distance(points)

    def closest(
        self, points: np.ndarray, exact: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(closest points (n, 3), signed distances (n,), outward normals (n, 3))``.

        Fast path: ``p - d * grad`` on the grid; ``exact=True``: from the triangles.
        """
        if exact:
            c, d, n, _ = self.exact_query.query(points)
            return c, d, n
        pts = as_points(points)
        d = self.sdf_grid.signed_distance(pts)
        g = self.sdf_grid.gradient(pts)
        return pts - d[:, None] * g, d, g

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: strictly inside (exact)."""
        return self.signed_distance(points, exact=True) < 0

    # ------------------------------------------------------------------ decomposition
    @functools.cached_property
    def decomposition_method(self) -> str:
        """How the decomposition is made when no shipped one fits: ``recipe`` (the
        catalogue's parts, e.g. scaled), ``convex`` (the mesh is its own hull) or
        ``coacd`` with CoACD's version and settings (:data:`decompose.COACD`)."""
        if self.parts_fn is not None:
            return "recipe"
        if self.is_convex:
            return "convex"
        return "coacd " + decompose.COACD.describe()

    def decomposition_status(self) -> DecompositionStatus:
        """Where the convex decomposition is, or why it still has to be computed.

        The user cache holds one file per mesh and method:
        ``decompositions/<mesh hash>-<method key>.obj``, so changing the method or its
        parameters never reuses a file made with others.
        """
        shipped = self.shipped_decomposition
        key = decompose.method_key(self.decomposition_method)
        cached = decompose.cache_root() / "decompositions" / f"{self.mesh_hash[:24]}-{key}.obj"
        reason = "not computed yet for this mesh and method"
        if shipped is not None:
            if shipped.is_file() and _made_for(shipped) == self.mesh_hash:
                return DecompositionStatus(shipped, True, "shipped")
            reason = (
                f"the shipped decomposition {shipped} was made for another mesh"
                if shipped.is_file()
                else f"the shipped decomposition {shipped} is missing"
            )
        if cached.is_file():
            header = decompose.read_header(cached)
            if header.get("mesh_sha256") == self.mesh_hash and header.get("key") == key:
                return DecompositionStatus(cached, True, "cached")
        return DecompositionStatus(cached, False, reason)

    @functools.cached_property
    def decomposition_path(self) -> Path:
        """OBJ of the convex decomposition (one ``o`` group per hull), in the mesh frame.

        A computed one records its method and its :func:`decompose.fidelity` in the
        header.
        """
        status = self.decomposition_status()
        if status.ready:
            return status.path
        t0 = time.perf_counter()
        parts, method = self._compute_parts(status)
        seconds = time.perf_counter() - t0
        measured = decompose.fidelity(self, parts)
        log.info(
            "%s: %s decomposition in %.1f s: %d parts, %.2f mm outside, %.2f mm missing",
            self.name,
            method.split()[0],
            seconds,
            measured.n_parts,
            measured.outside_mm,
            measured.missing_mm,
        )
        header = [
            f"mesh_sha256 {self.mesh_hash}",
            f"method {method}",
            f"key {decompose.method_key(self.decomposition_method)}",
            f"object {self.name}",
            *measured.header(),
        ]
        return decompose.write_parts_obj(parts, status.path, header=header)

    def _compute_parts(
        self, status: DecompositionStatus | None = None
    ) -> tuple[list[trimesh.Trimesh], str]:
        """Convex parts and the method line of the header: recipe, convex, CoACD or
        (when CoACD fails, said once on stderr) V-HACD."""
        parts = self.parts_fn() if self.parts_fn is not None else None
        if parts:
            return parts, "recipe"
        if self.is_convex:
            return [self.mesh.convex_hull], "convex"
        if status is not None:
            announce(
                f"{self.name}: computing a convex decomposition with CoACD ({status.reason}); "
                f"caching it in {status.path}"
            )
        try:
            return decompose.coacd(self.mesh), "coacd " + decompose.COACD.describe()
        except Exception as exc:  # CoACD missing or failing: V-HACD, said once
            reason = " ".join(str(exc).split()) or type(exc).__name__
            announce(
                f"{self.name}: CoACD failed ({reason}); falling back to V-HACD, whose hulls "
                "stand farther outside the mesh"
            )
        params = " ".join(f"{k}={v}" for k, v in decompose.VHACD_PARAMS.items())
        return decompose.vhacd(self.mesh), f"vhacd {params} (CoACD failed)"

    @functools.cached_property
    def convex_parts(self) -> list[trimesh.Trimesh]:
        """Convex hulls (mesh frame) whose union approximates the mesh."""
        return decompose.read_parts_obj(self.decomposition_path)

    @functools.cached_property
    def decomposition_fidelity(self) -> decompose.DecompositionFidelity:
        """How well the decomposition matches the mesh (:func:`decompose.fidelity`): as
        recorded in the decomposition file's header, else measured now."""
        recorded = decompose.read_fidelity(self.decomposition_path)
        return recorded if recorded is not None else decompose.fidelity(self)


def _farthest_points(pts: np.ndarray, n: int, start: int) -> np.ndarray:
    """Indices of ``n`` points of ``pts`` chosen by farthest-point sampling."""
    chosen = np.empty(n, dtype=np.int64)
    chosen[0] = start
    d = np.linalg.norm(pts - pts[start], axis=1)
    for i in range(1, n):
        j = int(np.argmax(d))
        chosen[i] = j
        d = np.minimum(d, np.linalg.norm(pts - pts[j], axis=1))
    return chosen


@dataclass(frozen=True)
class DecompositionStatus:
    """Where an object's decomposition file is (``ready``) or will be written."""

    path: Path
    ready: bool
    reason: str  #: "shipped", "cached", or why it must be computed


def _made_for(path: Path) -> str | None:
    return decompose.read_header(path).get("mesh_sha256")


_ANNOUNCED: set[str] = set()


def announce(message: str) -> None:
    """Say ``message`` once per process on stderr (through logging, as a warning)."""
    if message not in _ANNOUNCED:
        _ANNOUNCED.add(message)
        log.warning(message)
