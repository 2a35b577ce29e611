"""Solid-building helpers of the catalogue recipes (handsim.objects.recipes): solids of
revolution, convex hulls of placed points, manifold3d booleans that must stay closed,
and open-topped shells. Everything in metres; every result watertight and consistently
wound, or an :class:`AssetError`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from handsim.errors import AssetError

#: Sections around a circle; a multiple of 4 so that vertices sit on the ±x/±y axes
#: and circular extents are exact.
SECTIONS = 64


def revolve(profile: Sequence[tuple[float, float]], sections: int = SECTIONS) -> trimesh.Trimesh:
    """Solid of revolution about z of ``profile`` : (m, 2) rows ``(r, z)``.

    The profile runs from the bottom pole to the top pole: its first and last rows
    must have ``r == 0`` and all others ``r > 0``.
    """
    prof = np.asarray(profile, dtype=float)
    if prof.ndim != 2 or prof.shape[1] != 2 or len(prof) < 3:
        raise AssetError(f"profile must be (m >= 3, 2), got shape {prof.shape}")
    if prof[0, 0] != 0 or prof[-1, 0] != 0 or np.any(prof[1:-1, 0] <= 0):
        raise AssetError("profile must start and end on the axis (r = 0) with r > 0 between")
    rings = prof[1:-1]
    theta = np.arange(sections) * (2 * np.pi / sections)
    ring_xyz = np.stack(
        [
            rings[:, :1] * np.cos(theta)[None, :],
            rings[:, :1] * np.sin(theta)[None, :],
            np.repeat(rings[:, 1:2], sections, axis=1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    n_ring = len(rings)
    bottom = len(ring_xyz)
    top = bottom + 1
    vertices = np.vstack([ring_xyz, [0, 0, prof[0, 1]], [0, 0, prof[-1, 1]]])
    j = np.arange(sections)
    jn = (j + 1) % sections
    faces = [np.stack([np.full(sections, bottom), jn, j], axis=1)]
    for i in range(n_ring - 1):
        a, b = i * sections + j, i * sections + jn
        c, d = (i + 1) * sections + jn, (i + 1) * sections + j
        faces += [np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)]
    last = (n_ring - 1) * sections
    faces.append(np.stack([np.full(sections, top), last + j, last + jn], axis=1))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of ``points`` : (m, 3)."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def sphere_points(center: Sequence[float], radius: float, subdivisions: int = 3) -> np.ndarray:
    """Vertices of an icosphere (vertices on the ±axes, so extents are exact)."""
    unit = trimesh.creation.icosphere(subdivisions=subdivisions).vertices
    return np.asarray(center, dtype=float) + radius * unit


def ellipse_points(
    center: Sequence[float], rx: float, ry: float, axis: str = "z", sections: int = SECTIONS
) -> np.ndarray:
    """Points of an ellipse with half-axes ``rx``, ``ry`` in the plane normal to ``axis``."""
    t = np.arange(sections) * (2 * np.pi / sections)
    u, v = rx * np.cos(t), ry * np.sin(t)
    zero = np.zeros_like(t)
    cols = {"z": (u, v, zero), "x": (zero, u, v), "y": (u, zero, v)}[axis]
    return np.asarray(center, dtype=float) + np.stack(cols, axis=1)


def union(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    return _checked(trimesh.boolean.union(list(meshes), engine="manifold"))


def difference(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    return _checked(trimesh.boolean.difference([a, b], engine="manifold"))


def intersection(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    return _checked(trimesh.boolean.intersection([a, b], engine="manifold"))


def _checked(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    if not mesh.is_watertight or mesh.volume <= 0:
        raise AssetError("a recipe boolean produced an open or empty mesh")
    return mesh


def box_at(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2)
    )


def shell(outer: list[tuple[float, float]], wall: float, bottom: float) -> trimesh.Trimesh:
    """Open-topped vessel: the solid of revolution ``outer`` minus an inner cavity.

    ``outer`` runs from the bottom centre (r=0) out and up to the rim (r>0) and is
    closed over the top; the cavity is the outer profile moved in by ``wall`` and up
    by ``bottom``, extended above the rim.
    """
    prof = np.asarray(outer, float)
    rim_r, rim_z = prof[-1]
    solid = revolve([*map(tuple, prof), (0.0, rim_z)])
    inner = [(0.0, prof[0, 1] + bottom)]
    for r, z in prof[1:]:
        inner.append((max(r - wall, 1e-4), max(z, prof[0, 1] + bottom)))
    inner.append((rim_r - wall, rim_z + 0.01))
    inner.append((0.0, rim_z + 0.01))
    return difference(solid, revolve(_monotone(inner)))


def _monotone(profile: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop profile rows that do not climb in z (keeps the revolved cavity simple)."""
    out = [profile[0]]
    for r, z in profile[1:]:
        if z > out[-1][1] + 1e-6 or r == 0.0:
            out.append((r, z))
    return out
