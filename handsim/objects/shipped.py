"""The catalogue as shipped: one mesh file and one decomposition file per object.

The catalogue's meshes are built once by the recipes (``handsim objects build``) and
shipped as ``objects/meshes/<ycb_id>.npz`` (vertices in metres, origin at the centre
of mass, and faces), beside their convex decompositions ``objects/cache/<ycb_id>.obj``
whose header names the SHA-256 of the mesh they were made for. Loading a catalogue
object reads the shipped mesh, so what a user plans on does not depend on the
installed versions of the libraries the recipes use (manifold3d's booleans move
vertices between releases); the recipes are a build tool, checked against the
shipped meshes geometrically by the test suite.
"""

from __future__ import annotations

import functools
import io
import zipfile
from pathlib import Path

import numpy as np
import trimesh

from handsim.assets import asset_dir
from handsim.objects import catalogue, decompose

MESH_DIR = "meshes"
DECOMPOSITION_DIR = "cache"


def mesh_file(ycb_id: str, root: Path | None = None) -> Path:
    """Path of the shipped mesh of ``ycb_id``."""
    return (asset_dir("objects") if root is None else Path(root)) / MESH_DIR / f"{ycb_id}.npz"


def decomposition_file(ycb_id: str, root: Path | None = None) -> Path:
    """Path of the shipped convex decomposition of ``ycb_id``."""
    base = asset_dir("objects") if root is None else Path(root)
    return base / DECOMPOSITION_DIR / f"{ycb_id}.obj"


@functools.lru_cache(maxsize=64)
def _arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with np.load(path) as data:
        vertices = np.asarray(data["vertices"], dtype=np.float64)
        faces = np.asarray(data["faces"], dtype=np.int64)
    vertices.flags.writeable = False
    faces.flags.writeable = False
    return vertices, faces


def read_mesh(path: Path) -> trimesh.Trimesh:
    """The mesh stored in ``path`` exactly as written (no merging or re-ordering)."""
    vertices, faces = _arrays(Path(path))
    return trimesh.Trimesh(vertices.copy(), faces.copy(), process=False)


def write_mesh(mesh: trimesh.Trimesh, path: Path) -> Path:
    """Write ``mesh`` as a compressed npz whose bytes depend on the arrays only."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {
        "vertices": np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        "faces": np.ascontiguousarray(mesh.faces, dtype=np.int32),
    }
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            entry = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            entry.compress_type = zipfile.ZIP_DEFLATED
            member = io.BytesIO()
            np.lib.format.write_array(member, array, allow_pickle=False)
            zf.writestr(entry, member.getvalue())
    path.write_bytes(buffer.getvalue())
    _arrays.cache_clear()
    return path


def build(root: Path | None = None) -> list[Path]:
    """Rebuild every catalogue mesh from its recipe and its decomposition.

    Writes ``meshes/<ycb_id>.npz`` and ``cache/<ycb_id>.obj`` under ``root`` (default:
    the shipped ``objects/`` folder); each decomposition's header records its
    :func:`decompose.fidelity`. Needs manifold3d (the recipes' booleans).
    """
    from handsim.objects import recipes
    from handsim.objects.core import GraspObject

    written = []
    for entry in catalogue.entries():
        built = recipes.RECIPES[entry.recipe](**entry.recipe_kwargs())
        mesh = built.mesh
        centre = trimesh.transformations.translation_matrix(-mesh.center_mass)
        mesh.apply_transform(centre)
        parts = built.transformed(centre).parts()
        written.append(write_mesh(mesh, mesh_file(entry.ycb_id, root)))
        obj = GraspObject(name=entry.key, spec=entry.spec, mesh=mesh, mass=entry.mass)
        header = [
            f"mesh_sha256 {decompose.mesh_hash(mesh)}",
            "method recipe",
            f"object {entry.ycb_id}",
            *decompose.fidelity(obj, parts).header(),
        ]
        written.append(
            decompose.write_parts_obj(parts, decomposition_file(entry.ycb_id, root), header)
        )
    return written
