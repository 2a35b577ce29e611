"""Convex decompositions for PyBullet, written as one OBJ with one ``o`` group per hull.

Catalogue objects are decomposed exactly by their recipes (the convex pieces they are
built from, or polar wedges of a vessel's wall); imported meshes that are not convex
go through PyBullet's V-HACD (``p.vhacd``) with :data:`VHACD_PARAMS`. Results are cached
by mesh hash: the catalogue's under ``objects/cache/`` (committed) and everything else
under :func:`cache_root` ``/decompositions`` (``$HANDSIM_CACHE_DIR``, else
``$XDG_CACHE_HOME/handsim``, else ``~/.cache/handsim``).
"""

from __future__ import annotations

import hashlib
import itertools
import logging
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

from handsim.errors import AssetError

log = logging.getLogger(__name__)

#: V-HACD settings (moderate resolution). Single-threaded V-HACD is deterministic.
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
def polar_cells(
    bounds: np.ndarray, sectors: int, floor_z: float, slabs: int
) -> list[trimesh.Trimesh]:
    """Cells for a vessel about the z axis: one floor slab, then ``slabs`` x ``sectors`` wedges."""
    (x0, y0, z0), (x1, y1, z1) = np.asarray(bounds, float)
    big = 2.0 * max(abs(x0), abs(x1), abs(y0), abs(y1)) + 0.01
    cells = [box_cell((-big, -big, z0 - 0.01), (big, big, z0 + floor_z))]
    zs = np.linspace(z0 + floor_z, z1 + 0.01, slabs + 1)
    reach = big / np.cos(np.pi / sectors)
    for za, zb in itertools.pairwise(zs):
        for k in range(sectors):
            t0, t1 = 2 * np.pi * k / sectors, 2 * np.pi * (k + 1) / sectors
            ring = [
                (0.0, 0.0),
                (reach * np.cos(t0), reach * np.sin(t0)),
                (reach * np.cos(t1), reach * np.sin(t1)),
            ]
            pts = [(x, y, z) for x, y in ring for z in (za, zb)]
            cells.append(trimesh.convex.convex_hull(np.array(pts)))
    return cells


def slab_cells(bounds: np.ndarray, axis: int, n: int) -> list[trimesh.Trimesh]:
    """``n`` slabs across ``bounds`` along ``axis``."""
    lo, hi = np.asarray(bounds, float)
    lo, hi = lo - 0.01, hi + 0.01
    edges = np.linspace(lo[axis] + 0.01, hi[axis] - 0.01, n + 1)
    edges[0], edges[-1] = lo[axis], hi[axis]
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
        if len(piece.faces) == 0 or piece.volume < MIN_PIECE_VOLUME:
            continue
        for comp in piece.split(only_watertight=False):
            if len(comp.vertices) >= 4 and comp.volume > MIN_PIECE_VOLUME:
                out.append(comp.convex_hull)
    return out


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


# ----------------------------------------------------------------- OBJ files
def write_parts_obj(
    parts: Sequence[trimesh.Trimesh], path: Path, header: Sequence[str] = ()
) -> Path:
    """Write convex ``parts`` as one OBJ, one ``o hull_<k>`` group per hull."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {h}" for h in header]
    base = 1
    for k, part in enumerate(parts):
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
