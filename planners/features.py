"""Local geometric features of surface samples (seed 004 §3.2.2), as array functions.

A shape's surface is sampled by iterative farthest-point sampling (``1000 · A`` points,
A the area in cm², capped by ``max_samples`` for speed) and every sample gets a
feature vector (:data:`FEATURE_NAMES`):

* normal: its component along the up axis and along the horizontal direction away
  from the up axis through the centre of mass (both invariant to rotations about the
  up axis, which is all the upright-object assumption of the paper leaves free);
* curvature at two scales (1 cm and 2.5 cm): the mean normal curvature estimate
  ``(n − n_i)·(p − p_i) / |p − p_i|²`` over the neighbours (1/R on a sphere of radius R,
  negative where concave), 1/m;
* shape diameter function: median length of rays cast inward within a 30° cone
  around the inward normal until they leave the mesh (trimesh ray casting), m;
* local PCA shape within 4 cm: linearity, planarity, scattering of the eigenvalues;
* D2: the normalised histogram of distances from the sample to the rest of the
  surface, 8 bins over 0–24 cm (absolute scale: the hand has one size);
* height along the up axis above the lowest point (m) and relative to the height.

Geodesic distances (for the training targets) are shortest paths on the edge graph of
the mesh, subdivided so that no edge is longer than a few millimetres
(``scipy.sparse.csgraph.dijkstra``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from handsim.errors import HandsimError

#: The object's up axis (objects are presented upright, as in the paper).
UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class FeatureSettings:
    """Sizes and scales of the sampling and the features (SI units)."""

    density_per_cm2: float = 1000.0  #: samples per cm² of surface (the paper's 1000·A)
    max_samples: int = 600  #: cap on the samples per shape, for speed
    dense_factor: int = 6  #: the FPS picks from dense_factor × n random surface points
    min_dense: int = 3000  #: at least this many dense points (neighbourhoods)
    curvature_radii: tuple[float, float] = (0.01, 0.025)  #: the two curvature scales (m)
    pca_radius: float = 0.04  #: local PCA neighbourhood radius (m)
    sdf_cone_deg: float = 30.0  #: half-angle of the SDF ray cone
    sdf_rays: int = 7  #: rays per sample (axis + a ring)
    d2_bins: int = 8  #: D2 histogram bins
    d2_max: float = 0.24  #: D2 histogram range (m)
    d2_points: int = 1000  #: surface points the D2 histogram is computed against
    geodesic_edge: float = 0.004  #: longest edge of the subdivided mesh for geodesics (m)
    geodesic_max_vertices: int = 20000  #: the edge length grows to keep below this


SETTINGS = FeatureSettings()

FEATURE_NAMES: tuple[str, ...] = (
    "normal_up",
    "normal_radial",
    "curvature_1cm",
    "curvature_2p5cm",
    "shape_diameter",
    "linearity",
    "planarity",
    "scattering",
    *(f"d2_{i}" for i in range(SETTINGS.d2_bins)),
    "height",
    "height_relative",
)


def n_samples_for(mesh: trimesh.Trimesh, settings: FeatureSettings = SETTINGS) -> int:
    """The paper's ``1000 · A`` samples (A in cm²), capped at ``settings.max_samples``."""
    area_cm2 = float(mesh.area) * 1e4
    return int(max(16, min(settings.max_samples, round(settings.density_per_cm2 * area_cm2))))


def farthest_point_indices(points: np.ndarray, n: int, start: int = 0) -> np.ndarray:
    """Indices (n,) of iterative farthest-point sampling over ``points`` (m, 3)."""
    points = np.asarray(points, dtype=float)
    m = len(points)
    if n >= m:
        return np.arange(m)
    chosen = np.empty(n, dtype=int)
    chosen[0] = start
    d = np.linalg.norm(points - points[start], axis=1)
    for i in range(1, n):
        j = int(np.argmax(d))
        chosen[i] = j
        d = np.minimum(d, np.linalg.norm(points - points[j], axis=1))
    return chosen


@dataclass(frozen=True)
class SurfaceSamples:
    """FPS samples of a shape and their features.

    points, normals : (n, 3) samples and outward unit normals (m).
    features : (n, F) see :data:`FEATURE_NAMES`.
    dense_points, dense_normals : (D, 3) the random surface points they were picked from.
    """

    points: np.ndarray
    normals: np.ndarray
    features: np.ndarray
    dense_points: np.ndarray
    dense_normals: np.ndarray


def sample_surface(
    mesh: trimesh.Trimesh, seed: int, n: int | None = None, settings: FeatureSettings = SETTINGS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """FPS samples (n, 3) with normals, and the dense random points (D, 3) with normals."""
    if mesh.area <= 0:
        raise HandsimError(f"mesh must have a positive surface area, got {mesh.area}")
    n = n_samples_for(mesh, settings) if n is None else int(n)
    n_dense = max(settings.min_dense, settings.dense_factor * n)
    dense, face = trimesh.sample.sample_surface(mesh, n_dense, seed=int(seed))
    dense = np.asarray(dense, dtype=float)
    dnorm = np.asarray(mesh.face_normals[face], dtype=float)
    idx = farthest_point_indices(dense, n)
    return dense[idx], dnorm[idx], dense, dnorm


def _neighbour_lists(tree: cKDTree, points: np.ndarray, r: float) -> list[list[int]]:
    return tree.query_ball_point(points, r)


def curvature(
    points: np.ndarray,
    normals: np.ndarray,
    dense: np.ndarray,
    dense_normals: np.ndarray,
    radius: float,
    tree: cKDTree | None = None,
) -> np.ndarray:
    """Mean normal-curvature estimate (n,) (1/m) within ``radius`` (1/R on a sphere)."""
    tree = cKDTree(dense) if tree is None else tree
    out = np.zeros(len(points))
    for i, nb in enumerate(_neighbour_lists(tree, points, radius)):
        nb = np.asarray(nb, dtype=int)
        dp = points[i] - dense[nb]
        d2 = np.einsum("ij,ij->i", dp, dp)
        ok = d2 > (0.05 * radius) ** 2
        if not ok.any():
            continue
        dn = normals[i] - dense_normals[nb[ok]]
        out[i] = float(np.mean(np.einsum("ij,ij->i", dn, dp[ok]) / d2[ok]))
    return out


def pca_shape(points: np.ndarray, dense: np.ndarray, radius: float, tree=None) -> np.ndarray:
    """(n, 3) linearity, planarity, scattering of the neighbourhood covariance."""
    tree = cKDTree(dense) if tree is None else tree
    out = np.zeros((len(points), 3))
    for i, nb in enumerate(_neighbour_lists(tree, points, radius)):
        if len(nb) < 4:
            out[i] = (1.0, 0.0, 0.0)
            continue
        x = dense[nb] - dense[nb].mean(axis=0)
        lam = np.sort(np.linalg.eigvalsh(x.T @ x / len(nb)))[::-1]
        l1 = max(lam[0], 1e-18)
        out[i] = ((lam[0] - lam[1]) / l1, (lam[1] - lam[2]) / l1, lam[2] / l1)
    return out


def shape_diameter(
    mesh: trimesh.Trimesh,
    points: np.ndarray,
    normals: np.ndarray,
    cone_deg: float = SETTINGS.sdf_cone_deg,
    n_rays: int = SETTINGS.sdf_rays,
) -> np.ndarray:
    """Shape diameter function (n,) (m): median inward ray length within a cone."""
    n = len(points)
    inward = -np.asarray(normals, dtype=float)
    helper = np.where(np.abs(inward[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(inward, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(inward, u)
    half = np.radians(cone_deg)
    dirs = [inward]
    for k in range(n_rays - 1):
        phi = 2 * np.pi * k / max(1, n_rays - 1)
        dirs.append(np.cos(half) * inward + np.sin(half) * (np.cos(phi) * u + np.sin(phi) * v))
    d = np.stack(dirs, axis=1).reshape(-1, 3)
    origins = np.repeat(points + 1e-4 * inward, n_rays, axis=0)
    locs, ray_idx, _ = mesh.ray.intersects_location(origins, d, multiple_hits=False)
    length = np.full(len(origins), np.nan)
    if len(ray_idx):
        length[ray_idx] = np.linalg.norm(locs - origins[ray_idx], axis=1)
    length = length.reshape(n, n_rays)
    with np.errstate(all="ignore"):
        med = np.nanmedian(np.where(np.isfinite(length), length, np.nan), axis=1)
    return np.where(np.isfinite(med), med, 0.0)


def d2_histogram(
    points: np.ndarray, dense: np.ndarray, bins: int, d_max: float, n_ref: int, seed: int = 0
) -> np.ndarray:
    """(n, bins) normalised histograms of the distances to ``n_ref`` surface points."""
    rng = np.random.default_rng(seed)
    ref = dense[rng.choice(len(dense), size=min(n_ref, len(dense)), replace=False)]
    d = np.linalg.norm(points[:, None, :] - ref[None, :, :], axis=2)
    idx = np.minimum((d / d_max * bins).astype(int), bins - 1)
    out = np.zeros((len(points), bins))
    for b in range(bins):
        out[:, b] = (idx == b).sum(axis=1)
    return out / ref.shape[0]


def compute_features(
    mesh: trimesh.Trimesh,
    points: np.ndarray,
    normals: np.ndarray,
    dense: np.ndarray,
    dense_normals: np.ndarray,
    settings: FeatureSettings = SETTINGS,
) -> np.ndarray:
    """Feature matrix (n, F) of samples ``points`` with outward ``normals``."""
    points = np.asarray(points, dtype=float)
    normals = np.asarray(normals, dtype=float)
    tree = cKDTree(dense)
    n_up = normals @ UP
    horiz = points - np.outer(points @ UP, UP)
    hn = np.linalg.norm(horiz, axis=1, keepdims=True)
    radial = np.where(hn > 1e-6, horiz / np.maximum(hn, 1e-12), 0.0)
    n_rad = np.einsum("ij,ij->i", normals, radial)
    c1 = curvature(points, normals, dense, dense_normals, settings.curvature_radii[0], tree)
    c2 = curvature(points, normals, dense, dense_normals, settings.curvature_radii[1], tree)
    sdf = shape_diameter(mesh, points, normals, settings.sdf_cone_deg, settings.sdf_rays)
    pca = pca_shape(points, dense, settings.pca_radius, tree)
    d2 = d2_histogram(points, dense, settings.d2_bins, settings.d2_max, settings.d2_points)
    h_all = np.asarray(mesh.vertices) @ UP
    lo, hi = float(h_all.min()), float(h_all.max())
    height = points @ UP - lo
    rel = height / max(hi - lo, 1e-9)
    return np.column_stack([n_up, n_rad, c1, c2, sdf, pca, d2, height, rel])


def surface_samples(
    mesh: trimesh.Trimesh, seed: int = 0, n: int | None = None, settings: FeatureSettings = SETTINGS
) -> SurfaceSamples:
    """FPS samples of ``mesh`` (object frame, COM at the origin) and their features."""
    pts, nrm, dense, dnorm = sample_surface(mesh, seed, n, settings)
    feats = compute_features(mesh, pts, nrm, dense, dnorm, settings)
    return SurfaceSamples(pts, nrm, feats, dense, dnorm)


# ---------------------------------------------------------------------- geodesics
@dataclass(frozen=True)
class GeodesicGraph:
    """Edge graph of a (subdivided) mesh for shortest-path distances on the surface."""

    vertices: np.ndarray  # (V, 3)
    graph: object  # scipy.sparse csr (V, V), edge lengths
    tree: cKDTree


def geodesic_graph(mesh: trimesh.Trimesh, settings: FeatureSettings = SETTINGS) -> GeodesicGraph:
    """The mesh's edge graph after subdividing edges longer than ``geodesic_edge``."""
    m = mesh.copy()
    m.merge_vertices()
    area = float(m.area)
    # ~2 triangles per vertex of area ~ e²·√3/4 each: pick e so V stays below the cap.
    e_cap = np.sqrt(area / (0.866 * settings.geodesic_max_vertices))
    edge = max(settings.geodesic_edge, float(e_cap))
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=edge, max_iter=12)
    sub = trimesh.Trimesh(v, f, process=True)
    e = sub.edges_unique
    w = np.linalg.norm(sub.vertices[e[:, 0]] - sub.vertices[e[:, 1]], axis=1)
    nv = len(sub.vertices)
    g = coo_matrix(
        (np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(nv, nv)
    ).tocsr()
    return GeodesicGraph(np.asarray(sub.vertices), g, cKDTree(sub.vertices))


def geodesic_distances(
    graph: GeodesicGraph, sources: np.ndarray, targets: np.ndarray
) -> np.ndarray:
    """Geodesic distances (s, t) (m) between surface points ``sources`` (s, 3) and
    ``targets`` (t, 3), via their nearest graph vertices (inf across components)."""
    sources = np.asarray(sources, dtype=float).reshape(-1, 3)
    targets = np.asarray(targets, dtype=float).reshape(-1, 3)
    ds, si = graph.tree.query(sources)
    dt, ti = graph.tree.query(targets)
    d = dijkstra(graph.graph, directed=False, indices=si)
    return d[:, ti] + ds[:, None] + dt[None, :]
