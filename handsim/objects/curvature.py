"""Seed 003's shape descriptor as numbers: box extents A ≥ B ≥ H, their ratios and
the surface curvature, from any mesh.

The extents are those of :func:`handsim.objects.descriptor.describe` (the convex
hull's minimum-volume oriented box). Curvature comes from the mesh with trimesh's
discrete mean-curvature measure (``trimesh.curvature.discrete_mean_curvature_measure``:
the integral of the mean curvature over the surface inside a ball): at ``n_samples``
surface points, in a ball of radius ``radius_share`` · B, divided by the disc area
π r² it is the local mean curvature (1/m). The descriptor's ``curvature`` is its
median times B/2: dimensionless, 1 for a sphere, 0.5 for a cylinder grasped across its
diameter, 0 for a box (flat faces; its edges hold less than half the samples) — the
seed's "large / small surface curvature" that separates spheres from cubes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from handsim.errors import HandsimError
from handsim.objects.descriptor import ShapeDescriptor, describe

#: Surface points the curvature is measured at, and the ball radius as a share of B.
N_SAMPLES = 200
RADIUS_SHARE = 0.1
#: The descriptor's values in :meth:`ShapeFeatures.vector` order (SI / dimensionless).
FEATURE_NAMES = ("a_m", "b_m", "h_m", "b_over_a", "h_over_b", "curvature")


@dataclass(frozen=True)
class ShapeFeatures:
    """Extents a ≥ b ≥ h (m), ratios, dimensionless curvature, mean curvature (1/m)
    and the seed's category (1..5, :mod:`handsim.objects.descriptor`)."""

    a: float
    b: float
    h: float
    curvature: float
    mean_curvature: float
    category: int
    category_name: str

    @property
    def vector(self) -> np.ndarray:
        """(6,) the values of :data:`FEATURE_NAMES`."""
        return np.array([self.a, self.b, self.h, self.b / self.a, self.h / self.b, self.curvature])


def mean_curvature(
    mesh: trimesh.Trimesh, radius: float, n_samples: int = N_SAMPLES, seed: int = 0
) -> np.ndarray:
    """(n_samples,) local mean curvature (1/m) at surface points drawn with ``seed``."""
    if not radius > 0:
        raise HandsimError(f"radius must be > 0 m, got {radius}")
    points, _ = trimesh.sample.sample_surface(mesh, n_samples, seed=seed)
    measure = trimesh.curvature.discrete_mean_curvature_measure(mesh, points, radius)
    return np.asarray(measure, float) / (np.pi * radius**2)


def shape_features(
    mesh: trimesh.Trimesh,
    descriptor: ShapeDescriptor | None = None,
    n_samples: int = N_SAMPLES,
    radius_share: float = RADIUS_SHARE,
) -> ShapeFeatures:
    """The descriptor of a watertight mesh (m); pass ``descriptor`` if it is known
    (``GraspObject.descriptor``) to skip the box search."""
    if descriptor is None:
        descriptor = describe(mesh.convex_hull)
    a, b, h = (float(x) for x in descriptor.extents)
    if not h > 0:
        raise HandsimError(f"mesh must have three positive extents, got {descriptor.extents}")
    local = mean_curvature(mesh, radius_share * b, n_samples)
    median = float(np.median(local))
    return ShapeFeatures(
        a, b, h, median * b / 2.0, median, descriptor.category, descriptor.category_name
    )
