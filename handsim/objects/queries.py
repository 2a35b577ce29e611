"""Batched geometric queries on a watertight mesh: closest point, normal, signed distance.

Sign convention everywhere: **positive outside, negative inside**, metres.

Two paths:

* :class:`MeshQuery` — exact: libigl's AABB tree gives the closest point on the mesh,
  and the sign comes from the angle-weighted pseudonormal of the closest feature
  (Bærentzen & Aanæs 2005), exact for a closed, consistently wound mesh. About
  10–20 µs a point.
* :class:`SDFGrid` — fast (about 1 µs a point). A signed-distance grid: exact values
  at the nodes within ``grid_band`` of the surface, the distance to the closest point
  of the nearest band node elsewhere (a closest-point transform), trilinear
  interpolation between nodes. Within 20 mm of the surface it over-estimates the
  distance by at most about 0.35 mm (measured on the catalogue; the grid box reaches
  20 mm past the mesh); outside the box the distance is that of the clamped point
  plus the distance to the box (an over-estimate far away).
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import igl
import numpy as np
import trimesh
from scipy import ndimage

from handsim.errors import HandsimError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class QuerySettings:
    """Tolerances and sizes of the query structures (SI units)."""

    grid_spacing: float = 1.0e-3  #: SDF grid spacing (m)
    grid_max_nodes: int = 3_000_000  #: the grid spacing grows to keep the node count below this
    grid_pad: float = 0.02  #: margin of the grid box around the mesh (m)
    grid_band: float = 0.02  #: nodes nearer than this get exact distances (m); the
    #: others the distance to the closest point of their nearest band node


SETTINGS = QuerySettings()

#: Version of the grid-building algorithm; part of the cache key with the settings.
SDF_ALGORITHM = 3


def sdf_key(settings: QuerySettings = SETTINGS) -> str:
    """12 hex digits naming the grid settings and algorithm (the SDF cache key)."""
    text = repr((SDF_ALGORITHM, sorted(dataclasses.asdict(settings).items())))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def as_points(points: np.ndarray) -> np.ndarray:
    """Validate ``points`` : (n, 3) finite float; a single (3,) point becomes (1, 3)."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise HandsimError(f"points must be (n, 3), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise HandsimError("points must be finite, got NaN or inf")
    return arr


class MeshQuery:
    """Exact closest-point / signed-distance queries on a watertight mesh (libigl's AABB
    tree, signs from angle-weighted pseudonormals)."""

    def __init__(self, mesh: trimesh.Trimesh, settings: QuerySettings = SETTINGS) -> None:
        self.mesh = mesh
        self.settings = settings
        self._v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self._f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self._face_n = np.asarray(mesh.face_normals, dtype=np.float64)

    def query(
        self, points: np.ndarray, bound: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Closest points, signed distances, outward normals and face ids.

        points : (n, 3). Returns ``closest (n, 3), signed_distance (n,), normals (n, 3),
        face (n,)``. The normal is the unit vector from the closest point towards an
        outside query point (the face normal for points on the surface). With
        ``bound``, points farther than it from the surface get distance ±bound only
        (their closest points and normals are then meaningless).
        """
        pts = np.ascontiguousarray(as_points(points))
        if not len(pts):
            return np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0, np.int64)
        limits = {} if bound is None else {"lower_bound": -bound, "upper_bound": bound}
        dist, face, closest, _ = igl.signed_distance(
            pts, self._v, self._f, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL, **limits
        )
        dist = np.asarray(dist, dtype=float)
        face = np.clip(np.asarray(face, dtype=np.int64), 0, len(self._f) - 1)
        closest = np.asarray(closest, dtype=float)
        delta = pts - closest
        norm = np.linalg.norm(delta, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            normals = np.where(
                norm[:, None] > 1e-12,
                np.sign(dist)[:, None] * delta / norm[:, None],
                self._face_n[face],
            )
        return closest, dist, normals, face


@dataclass(frozen=True)
class SDFGrid:
    """Signed-distance samples on a regular grid; trilinear interpolation."""

    origin: np.ndarray  #: (3,) position of node (0, 0, 0) (m)
    spacing: float  #: node spacing (m)
    values: np.ndarray  #: (nx, ny, nz) float32 signed distances (m)

    @classmethod
    def build(cls, query: MeshQuery, settings: QuerySettings = SETTINGS) -> SDFGrid:
        lo, hi = query.mesh.bounds
        lo, hi = lo - settings.grid_pad, hi + settings.grid_pad
        h = settings.grid_spacing
        while np.prod(np.ceil((hi - lo) / h) + 1) > settings.grid_max_nodes:
            h *= 1.25
        shape = (np.ceil((hi - lo) / h) + 1).astype(int)
        axes = [lo[i] + h * np.arange(shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        band = settings.grid_band
        values = np.empty(len(nodes))
        closest = np.empty((len(nodes), 3))
        near = np.zeros(len(nodes), dtype=bool)
        chunk = 250_000
        for s in range(0, len(nodes), chunk):
            part = nodes[s : s + chunk]
            c, d, _, _ = query.query(part, bound=band)
            close = np.abs(d) < band
            values[s : s + chunk] = d
            closest[s : s + chunk] = c
            near[s : s + chunk] = close
        # far field: sign by flood fill (regions of far nodes touching the grid boundary
        # are outside); magnitude = the distance to the surface point closest to the
        # nearest band node (a closest-point transform: a point of the surface, so never
        # below the true distance, and within a few µm of it for these meshes)
        near = near.reshape(shape)
        labels, _ = ndimage.label(~near)
        border = np.unique(
            np.concatenate(
                [
                    labels[0].ravel(),
                    labels[-1].ravel(),
                    labels[:, 0].ravel(),
                    labels[:, -1].ravel(),
                    labels[:, :, 0].ravel(),
                    labels[:, :, -1].ravel(),
                ]
            )
        )
        outside = np.isin(labels, border[border > 0])
        _, nearest = ndimage.distance_transform_edt(~near, return_indices=True)
        flat = np.ravel_multi_index(tuple(nearest.reshape(3, -1)), shape)
        far_mag = np.linalg.norm(nodes - closest[flat], axis=1).reshape(shape)
        far = np.where(outside, far_mag, -far_mag)
        values = np.where(near, values.reshape(shape), far)
        log.debug("SDF grid %s nodes, spacing %.2f mm", shape.tolist(), h * 1e3)
        return cls(lo, float(h), values.astype(np.float32))

    def save(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, origin=self.origin, spacing=self.spacing, values=self.values)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> SDFGrid:
        with np.load(path) as z:
            return cls(z["origin"], float(z["spacing"]), z["values"])

    def _cell(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        shape = np.array(self.values.shape)
        upper = self.origin + (shape - 1) * self.spacing
        clamped = np.clip(pts, self.origin, upper)
        g = (clamped - self.origin) / self.spacing
        i = np.clip(np.floor(g).astype(np.int64), 0, shape - 2)
        t = g - i
        return clamped, i, t, shape

    def _corners(self, i: np.ndarray, shape: np.ndarray) -> np.ndarray:
        flat = self.values.ravel()
        sy, sz = shape[1] * shape[2], shape[2]
        base = i[:, 0] * sy + i[:, 1] * sz + i[:, 2]
        offs = np.array([dx * sy + dy * sz + dz for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])
        return flat[base[:, None] + offs[None, :]].astype(np.float64)  # (n, 8)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Interpolated signed distance (n,) at ``points`` : (n, 3); positive outside."""
        pts = as_points(points)
        clamped, i, t, shape = self._cell(pts)
        v = self._corners(i, shape)
        tx, ty, tz = t[:, 0:1], t[:, 1:2], t[:, 2:3]
        v = v.reshape(-1, 2, 2, 2)
        vx = v[:, 0] * (1 - tx[:, :, None]) + v[:, 1] * tx[:, :, None]  # (n, 2, 2)
        vy = vx[:, 0] * (1 - ty) + vx[:, 1] * ty  # (n, 2)
        d = vy[:, 0] * (1 - tz[:, 0]) + vy[:, 1] * tz[:, 0]
        return d + np.linalg.norm(pts - clamped, axis=1)

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """Unit gradient (n, 3) of the interpolated field (outward normal near the surface)."""
        pts = as_points(points)
        clamped, i, t, shape = self._cell(pts)
        v = self._corners(i, shape).reshape(-1, 2, 2, 2)
        tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
        wx = np.stack([1 - tx, tx], 1)
        wy = np.stack([1 - ty, ty], 1)
        wz = np.stack([1 - tz, tz], 1)
        dw = np.array([-1.0, 1.0])
        gx = np.einsum("nabc,a,nb,nc->n", v, dw, wy, wz)
        gy = np.einsum("nabc,na,b,nc->n", v, wx, dw, wz)
        gz = np.einsum("nabc,na,nb,c->n", v, wx, wy, dw)
        g = np.stack([gx, gy, gz], axis=1) / self.spacing
        outside = np.linalg.norm(pts - clamped, axis=1) > 0
        g[outside] = pts[outside] - clamped[outside]
        norm = np.linalg.norm(g, axis=1, keepdims=True)
        return np.divide(g, norm, out=np.zeros_like(g), where=norm > 0)
