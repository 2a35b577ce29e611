"""Convex decompositions for PyBullet, written as one OBJ with one ``o`` group per hull,
and how well they match the mesh (:func:`fidelity`).

Catalogue objects are decomposed by their recipes (the convex pieces they are built
from, or polar wedges of a vessel's wall); imported meshes that are not convex go
through CoACD (:func:`coacd`, :data:`COACD`), one connected component at a time, with
PyBullet's V-HACD (:func:`vhacd`) only as the fallback when CoACD fails. Results are
cached: the catalogue's under ``objects/cache/`` (committed, checked by mesh hash) and
everything else under :func:`cache_root` ``/decompositions`` (``$HANDSIM_CACHE_DIR``,
else ``$XDG_CACHE_HOME/handsim``, else ``~/.cache/handsim``), keyed by the mesh hash
and the method with its parameters (:func:`method_key`).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import itertools
import logging
import os
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from handsim.errors import AssetError, HandsimError

if TYPE_CHECKING:
    from handsim.objects.core import GraspObject

log = logging.getLogger(__name__)

#: V-HACD settings (moderate resolution), the fallback when CoACD fails. Single-threaded
#: V-HACD is deterministic.
VHACD_PARAMS: dict[str, float | int] = {
    "resolution": 100_000,
    "concavity": 0.0025,
    "maxNumVerticesPerCH": 64,
    "minVolumePerCH": 0.0001,
}

#: Pieces smaller than this (m^3) are dropped from a sliced decomposition.
MIN_PIECE_VOLUME = 1e-9


def cache_root() -> Path:
    """User cache directory of handsim (created on demand)."""
    env = os.environ.get("HANDSIM_CACHE_DIR")
    if env:
        root = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = (Path(xdg) if xdg else Path.home() / ".cache") / "handsim"
    return root


def mesh_hash(mesh: trimesh.Trimesh) -> str:
    """SHA-256 of the vertices (rounded to 1 nm) and faces: the cache key of a mesh."""
    v = np.round(np.asarray(mesh.vertices, dtype=np.float64), 9) + 0.0
    f = np.asarray(mesh.faces, dtype=np.int64)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(v).tobytes())
    h.update(np.ascontiguousarray(f).tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------- slicing into cells
def levels(mesh: trimesh.Trimesh, axis: int = 2, decimals: int = 7) -> np.ndarray:
    """Sorted distinct vertex coordinates of ``mesh`` along ``axis`` (rounded to 0.1 um).

    For a solid of revolution (or a boolean of them) these are the profile's rows:
    between two consecutive levels every profile segment is straight, so a slab of
    the wall between them has no concavity along the profile.
    """
    return np.unique(np.round(np.asarray(mesh.vertices)[:, axis], decimals))


def polar_cells(
    bounds: np.ndarray, sectors: int, cuts: Sequence[float], floor_z: float
) -> list[trimesh.Trimesh]:
    """Cells for a vessel about the z axis, cut at the heights ``cuts``.

    Below ``bounds[0, 2] + floor_z`` (the solid floor) the slabs are whole discs; above,
    every slab is split into ``sectors`` wedges.
    """
    (x0, y0, z0), (x1, y1, z1) = np.asarray(bounds, float)
    big = 2.0 * max(abs(x0), abs(x1), abs(y0), abs(y1)) + 0.01
    top = z0 + floor_z
    zs = np.unique(np.clip(np.concatenate([[z0 - 0.01, top, z1 + 0.01], cuts]), z0 - 0.01, None))
    zs = zs[zs <= z1 + 0.01]
    cells = []
    for za, zb in itertools.pairwise(zs):
        if zb <= top + 1e-9:
            cells.append(box_cell((-big, -big, za), (big, big, zb)))
        else:
            cells += wedge_cells((0.0, 0.0, 0.0), 2, sectors, big, (za, zb))
    return cells


def wedge_cells(
    center: Sequence[float], axis: int, sectors: int, reach: float, span: tuple[float, float]
) -> list[trimesh.Trimesh]:
    """``sectors`` wedges about the line through ``center`` along ``axis`` (0, 1, 2),
    covering the full turn out to ``reach``, between ``span`` along the axis."""
    c = np.asarray(center, float)
    u, v = [(1, 2), (2, 0), (0, 1)][axis]
    far = reach / np.cos(np.pi / sectors)
    cells = []
    for k in range(sectors):
        t0, t1 = 2 * np.pi * k / sectors, 2 * np.pi * (k + 1) / sectors
        ring = [
            (0.0, 0.0),
            (far * np.cos(t0), far * np.sin(t0)),
            (far * np.cos(t1), far * np.sin(t1)),
        ]
        pts = []
        for a, b in ring:
            for h in span:
                q = c.copy()
                q[u] += a
                q[v] += b
                q[axis] = h
                pts.append(q)
        cells.append(trimesh.convex.convex_hull(np.array(pts)))
    return cells


def slab_cells(bounds: np.ndarray, axis: int, cuts: Sequence[float]) -> list[trimesh.Trimesh]:
    """Slabs across ``bounds`` along ``axis``, cut at ``cuts`` (coordinates on that axis)."""
    lo, hi = np.asarray(bounds, float)
    lo, hi = lo - 0.01, hi + 0.01
    edges = np.unique(np.concatenate([[lo[axis], hi[axis]], np.clip(cuts, lo[axis], hi[axis])]))
    cells = []
    for a, b in itertools.pairwise(edges):
        c_lo, c_hi = lo.copy(), hi.copy()
        c_lo[axis], c_hi[axis] = a, b
        cells.append(box_cell(c_lo, c_hi))
    return cells


def box_cell(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2)
    )


def cell_hulls(mesh: trimesh.Trimesh, cells: Sequence[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """Convex hull of every connected piece of ``mesh`` inside each cell."""
    out = []
    for cell in cells:
        piece = trimesh.boolean.intersection([mesh, cell], engine="manifold", check_volume=False)
        with np.errstate(invalid="ignore", divide="ignore"):  # an empty piece's centroid
            if len(piece.faces) == 0 or piece.volume < MIN_PIECE_VOLUME:
                continue
            for comp in piece.split(only_watertight=False):
                if len(comp.vertices) >= 4 and comp.volume > MIN_PIECE_VOLUME:
                    out.append(comp.convex_hull)
    return out


# ----------------------------------------------------------------- CoACD
@dataclass(frozen=True)
class CoacdSettings:
    """How imported meshes are decomposed by CoACD (Wei et al., SIGGRAPH 2022).

    CoACD measures concavity in a frame where the longest extent of the mesh is 2, so
    its ``threshold`` is relative; here it follows from an absolute ``target`` instead:
    ``threshold = 2 target / longest extent`` of each connected component, clipped to
    CoACD's range. The other fields are CoACD's own parameters.
    """

    target: float = 1.0e-3  #: concavity aimed at (m); the measured outside distance is larger
    min_threshold: float = 0.01  #: CoACD's documented range is 0.01 ... 1
    max_threshold: float = 1.0
    resolution: int = 4000  #: surface samples of CoACD's concavity estimate (default 2000)
    mcts_iterations: int = 100  #: tree-search iterations (default 150)
    mcts_nodes: int = 20
    mcts_max_depth: int = 3
    preprocess_mode: str = "off"  #: loaded meshes are watertight: no remeshing
    merge: bool = True
    max_ch_vertex: int = 256
    seed: int = 0  #: CoACD's random seed (same mesh -> same parts)

    def threshold(self, mesh: trimesh.Trimesh) -> float:
        longest = float(np.max(mesh.extents))
        return float(np.clip(2.0 * self.target / longest, self.min_threshold, self.max_threshold))

    def describe(self) -> str:
        """The settings as ``key=value`` words, with CoACD's version: part of the cache key."""
        words = [f"coacd={coacd_version()}"] + [f"{k}={v}" for k, v in asdict(self).items()]
        return " ".join(words)


COACD = CoacdSettings()


def coacd_version() -> str:
    try:
        return importlib.metadata.version("coacd")
    except importlib.metadata.PackageNotFoundError:
        return "missing"


def coacd(mesh: trimesh.Trimesh, settings: CoacdSettings = COACD) -> list[trimesh.Trimesh]:
    """Convex parts of ``mesh`` by CoACD, one connected component at a time.

    A component that is convex (hull volume within 0.1 % of its own) is its own hull;
    the others go through CoACD with a threshold from ``settings.target``. Deterministic
    (CoACD is seeded). Raises :class:`AssetError` if CoACD is missing or returns nothing.
    """
    try:
        import coacd as coacd_lib
    except ImportError as exc:
        raise AssetError(f"CoACD is not installed ({exc}); pip install 'coacd'") from exc
    from handsim.bullet import quiet_stdout

    coacd_lib.set_log_level("error")
    parts: list[trimesh.Trimesh] = []
    for comp in mesh.split(only_watertight=False):
        hull = comp.convex_hull
        if hull.volume - comp.volume <= 1e-3 * hull.volume:
            parts.append(hull)
            continue
        with quiet_stdout():
            result = coacd_lib.run_coacd(
                coacd_lib.Mesh(np.asarray(comp.vertices), np.asarray(comp.faces)),
                threshold=settings.threshold(comp),
                preprocess_mode=settings.preprocess_mode,
                resolution=settings.resolution,
                mcts_nodes=settings.mcts_nodes,
                mcts_iterations=settings.mcts_iterations,
                mcts_max_depth=settings.mcts_max_depth,
                merge=settings.merge,
                max_ch_vertex=settings.max_ch_vertex,
                seed=settings.seed,
            )
        if not result:
            raise AssetError(f"CoACD returned no part for a component of {len(comp.faces)} faces")
        parts += [trimesh.Trimesh(v, f).convex_hull for v, f in result]
    if not parts:
        raise AssetError("CoACD produced no convex hull")
    return parts


def method_key(method: str) -> str:
    """Short hash of a method description: the second half of a cache file's name."""
    return hashlib.sha256(method.encode()).hexdigest()[:12]


# ----------------------------------------------------------------- V-HACD
def vhacd(
    mesh: trimesh.Trimesh, params: dict[str, float | int] | None = None
) -> list[trimesh.Trimesh]:
    """Convex parts of ``mesh`` by PyBullet's V-HACD (deterministic)."""
    import pybullet as p

    from handsim.quiet import quiet_stdout

    params = dict(VHACD_PARAMS if params is None else params)
    with tempfile.TemporaryDirectory(prefix="handsim_vhacd_") as tmp:
        src, dst, logf = (str(Path(tmp) / n) for n in ("in.obj", "out.obj", "log.txt"))
        mesh.export(src)
        with quiet_stdout():
            p.vhacd(src, dst, logf, **params)
        if not Path(dst).is_file():
            raise AssetError("V-HACD produced no output")
        parts = read_parts_obj(dst)
    if not parts:
        raise AssetError("V-HACD produced no convex hull")
    return parts


# ----------------------------------------------------------------- fidelity
@dataclass(frozen=True)
class FidelitySettings:
    """Sampling of :func:`fidelity` (SI units)."""

    spacing: float = 1.5e-3  #: one surface sample per spacing^2 of area (m)
    min_samples: int = 4000  #: per surface, at least
    max_samples: int = 80_000  #: per surface, at most (the spacing grows beyond)
    volume_samples: int = 2000  #: points inside the parts (a covered cavity's far inside)
    near: float = 1.0e-5  #: points nearer than this (m) keep the closest point's sign
    seed: int = 0


FIDELITY = FidelitySettings()

#: A mesh sample whose outward side is still inside the mesh this far out (m) lies on an
#: internal wall, not on the solid's surface.
WALL_PROBE = 5e-5


@dataclass(frozen=True)
class DecompositionFidelity:
    """How well a decomposition's union of convex parts matches its mesh.

    ``outside_mm``: how far any part stands outside the mesh (the one-sided Hausdorff
    distance from the union to the mesh); ``missing_mm``: how far the mesh's surface is
    outside the union (material the decomposition lost); ``volume_ratio``: union volume
    over mesh volume; ``n_parts``: convex parts.
    """

    outside_mm: float
    missing_mm: float
    volume_ratio: float
    n_parts: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)

    def header(self) -> list[str]:
        """``key value`` lines for a parts OBJ's header (:func:`read_fidelity` reads them)."""
        return [
            f"outside_mm {self.outside_mm:.3f}",
            f"missing_mm {self.missing_mm:.3f}",
            f"volume_ratio {self.volume_ratio:.4f}",
            f"parts {self.n_parts}",
        ]


def fidelity(
    obj: GraspObject,
    parts: Sequence[trimesh.Trimesh] | None = None,
    settings: FidelitySettings = FIDELITY,
) -> DecompositionFidelity:
    """Measure ``parts`` (default: ``obj.convex_parts``) against ``obj.mesh``.

    Outside: the mesh's exact signed distance (``obj.signed_distance(..., exact=True)``)
    at dense samples of the union's surface (where the parts' surfaces can stand
    farthest out), the union's and parts' vertices, and points inside the parts (a part
    covering a cavity stands out farthest inside it): the largest distance among the
    points outside the mesh. Missing: the exact distance to the union at samples and
    vertices of the mesh surface: the largest among the samples outside the union (and
    on the solid's surface, not on a wall inside it). Inside or outside is decided by
    the generalised winding number (:func:`winding_number`), not by the sign of the
    closest point, which touching or overlapping shells fool. The union is
    manifold3d's boolean union of the parts. Sampled maxima are lower bounds of the
    true ones, short by about the sample spacing times the slope of the distance there;
    points within ``settings.near`` of the surface keep the closest point's sign
    (error <= ``near``).
    """
    parts = list(obj.convex_parts if parts is None else parts)
    if not parts:
        raise HandsimError("parts must hold at least one convex part, got none")
    rng = np.random.default_rng(settings.seed)
    solids = [p for p in parts if len(p.faces) >= 4 and abs(p.volume) > 1e-15]
    union = (
        solids[0].convex_hull
        if len(solids) == 1
        else trimesh.boolean.union(solids, engine="manifold", check_volume=False)
    )
    probes = [
        _surface_samples(union, settings, rng),
        np.asarray(union.vertices),
        *[np.asarray(p.vertices) for p in parts],
        _volume_samples(solids, settings.volume_samples, rng),
    ]
    points = np.vstack(probes)
    d_out = obj.exact_query.query(points)[1]
    outside = _largest_outside(
        d_out, settings.near, lambda i: winding_number(obj.mesh, points[i]) < 0.5
    )
    from handsim.objects.queries import MeshQuery

    surface, normals = _surface_samples(obj.mesh, settings, rng, with_normals=True)
    surface = np.vstack([surface, obj.mesh.vertices])
    normals = np.vstack([normals, obj.mesh.vertex_normals])
    with np.errstate(invalid="ignore", divide="ignore"):  # the union's zero-length edges
        union_query = MeshQuery(union)
    d_miss = union_query.query(surface)[1]

    def lost(i: np.ndarray) -> np.ndarray:
        """Outside the union, and on the solid's surface (not on a wall inside it)."""
        off = winding_number(union, surface[i]) < 0.5
        probe = surface[i] + WALL_PROBE * normals[i]
        return off & (winding_number(obj.mesh, probe) < 0.5)

    missing = _largest_outside(d_miss, settings.near, lost)
    return DecompositionFidelity(
        outside_mm=round(outside * 1e3, 4),
        missing_mm=round(missing * 1e3, 4),
        volume_ratio=round(float(union.volume) / obj.volume, 5),
        n_parts=len(parts),
    )


def read_fidelity(path: Path) -> DecompositionFidelity | None:
    """The fidelity recorded in a parts OBJ's header, or None if it records none."""
    head = read_header(path)
    try:
        return DecompositionFidelity(
            outside_mm=float(head["outside_mm"]),
            missing_mm=float(head["missing_mm"]),
            volume_ratio=float(head["volume_ratio"]),
            n_parts=int(head["parts"]),
        )
    except (KeyError, ValueError):
        return None


def _surface_samples(
    mesh: trimesh.Trimesh,
    settings: FidelitySettings,
    rng: np.random.Generator,
    with_normals: bool = False,
):
    n = int(np.clip(mesh.area / settings.spacing**2, settings.min_samples, settings.max_samples))
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=rng)
    if with_normals:
        return np.asarray(points), np.asarray(mesh.face_normals[faces])
    return np.asarray(points)


def _volume_samples(
    parts: Sequence[trimesh.Trimesh], n: int, rng: np.random.Generator
) -> np.ndarray:
    """``n`` points uniform in the convex ``parts`` (by volume; overlaps count twice):
    each part is a fan of tetrahedra from its centroid to its faces."""
    if n <= 0 or not parts:
        return np.empty((0, 3))
    tets = [
        np.concatenate(
            [np.broadcast_to(p.centroid, (len(p.faces), 1, 3)), p.vertices[p.faces]], axis=1
        )
        for p in parts
    ]
    tet = np.concatenate(tets)  # (t, 4, 3)
    e = tet[:, 1:] - tet[:, :1]
    vol = np.abs(np.linalg.det(e)) / 6.0
    pick = rng.choice(len(tet), size=n, p=vol / vol.sum())
    # uniform barycentric coordinates in a tetrahedron: sorted uniforms' gaps (Dirichlet 1)
    u = np.sort(rng.random((n, 3)), axis=1)
    w = np.diff(np.concatenate([np.zeros((n, 1)), u, np.ones((n, 1))], axis=1), axis=1)
    return np.einsum("nk,nkj->nj", w, tet[pick])


def winding_number(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Generalised winding number (n,) of ``points`` : (n, 3) with respect to ``mesh``
    (libigl's exact one, Jacobson et al. 2013).

    About 1 inside and 0 outside a consistently wound closed mesh, and right where
    the pseudonormal sign of a closest point is not: beside the coincident faces of
    shells that touch (manifold3d keeps touching solids apart by a zero-thickness gap)
    or overlap (2 inside both).
    """
    import igl

    return np.asarray(
        igl.winding_number(
            np.ascontiguousarray(mesh.vertices, dtype=float),
            np.ascontiguousarray(mesh.faces, dtype=np.int64),
            np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3)),
        ),
        dtype=float,
    )


def _largest_outside(d: np.ndarray, near: float, outside, batch: int = 1024) -> float:
    """The largest ``|d|`` (m) among the points ``outside(indices) -> (k,) bool`` accepts.

    ``d`` are exact signed distances; their magnitudes are right, their pseudonormal
    signs are not always (see :func:`winding_number`), so the sign is decided by
    ``outside``, trying the farthest points first in batches, until one is accepted.
    Points within ``near`` keep their guessed sign (they change the answer by at most
    ``near``).
    """
    mag = np.abs(d)
    far = np.nonzero(mag > near)[0]
    order = far[np.argsort(-mag[far])]
    for start in range(0, len(order), batch):
        idx = order[start : start + batch]
        ok = np.asarray(outside(idx), dtype=bool)
        if ok.any():
            return float(mag[idx[ok]].max())
    close = d[mag <= near]
    return float(max(0.0, close.max())) if len(close) else 0.0


# ----------------------------------------------------------------- OBJ files
def write_parts_obj(
    parts: Sequence[trimesh.Trimesh], path: Path, header: Sequence[str] = ()
) -> Path:
    """Write convex ``parts`` as one OBJ, one ``o hull_<k>`` group per hull.

    The file holds 9 significant digits; each part is written as the convex hull of
    its vertices rounded to them, so that it reads back exactly and convex (the hull of
    the unrounded vertices can have faces that rounding bends by a nanometre).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {h}" for h in header]
    base = 1
    for k, part in enumerate(parts):
        rounded = np.array([float(f"{c:.9g}") for c in np.ravel(part.vertices)])
        part = trimesh.convex.convex_hull(rounded.reshape(-1, 3))
        lines.append(f"o hull_{k}")
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in part.vertices]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in part.faces]
        base += len(part.vertices)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text("\n".join(lines) + "\n", encoding="ascii")
    tmp.replace(path)  # atomic: concurrent writers never leave a half file
    return path


def read_parts_obj(path: Path) -> list[trimesh.Trimesh]:
    """Read an OBJ with one group (``o``/``g``) per convex hull."""
    verts: list[list[float]] = []
    groups: list[list[list[int]]] = []
    for line in Path(path).read_text(encoding="ascii", errors="replace").splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] in ("o", "g"):
            groups.append([])
        elif tok[0] == "v":
            verts.append([float(t) for t in tok[1:4]])
        elif tok[0] == "f":
            if not groups:
                groups.append([])
            idx = [int(t.split("/")[0]) for t in tok[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            groups[-1] += [[idx[0], idx[j], idx[j + 1]] for j in range(1, len(idx) - 1)]
    vert_arr = np.asarray(verts, float)
    parts = []
    for faces in groups:
        if faces:
            f = np.asarray(faces)
            used = np.unique(f)
            parts.append(trimesh.Trimesh(vert_arr[used], np.searchsorted(used, f), process=False))
    return parts


def read_header(path: Path) -> dict[str, str]:
    """``# key value`` comment lines at the top of a parts OBJ."""
    out = {}
    with Path(path).open(encoding="ascii", errors="replace") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            key, _, value = line[1:].strip().partition(" ")
            out[key] = value.strip()
    return out
