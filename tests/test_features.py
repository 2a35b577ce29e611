"""Local geometric features of seed 004 (planners.features)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from planners import features as F


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=4, radius=0.04)


def test_sample_count_rule_and_cap():
    tiny = trimesh.creation.icosphere(subdivisions=2, radius=0.002)  # ~0.5 cm²
    area_cm2 = tiny.area * 1e4
    assert F.n_samples_for(tiny) == round(1000 * area_cm2)
    big = trimesh.creation.box((0.1, 0.1, 0.1))
    assert F.n_samples_for(big) == F.SETTINGS.max_samples


def test_farthest_point_sampling_spreads_points():
    rng = np.random.default_rng(0)
    pts = rng.uniform(size=(2000, 3))
    idx = F.farthest_point_indices(pts, 50)
    assert len(set(idx.tolist())) == 50

    def min_gap(p):
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        return d[np.triu_indices(len(p), 1)].min()

    assert min_gap(pts[idx]) > 2 * min_gap(pts[rng.choice(2000, 50, replace=False)])


def test_features_on_a_sphere(sphere):
    s = F.surface_samples(sphere, seed=0, n=120)
    f = dict(zip(F.FEATURE_NAMES, s.features.T, strict=True))
    assert s.features.shape == (120, len(F.FEATURE_NAMES))
    # curvature 1/R at both scales
    np.testing.assert_allclose(np.median(f["curvature_1cm"]), 25.0, rtol=0.08)
    np.testing.assert_allclose(np.median(f["curvature_2p5cm"]), 25.0, rtol=0.08)
    # SDF: axis ray 2R, six cone rays 2R cos 30°: median 2R cos 30°
    np.testing.assert_allclose(np.median(f["shape_diameter"]), 0.08 * np.cos(np.pi / 6), rtol=0.05)
    # the normal is radial; the radial component agrees with the horizontal part
    radial = np.sqrt(np.maximum(0, 1 - f["normal_up"] ** 2))
    np.testing.assert_allclose(f["normal_radial"], radial, atol=0.05)
    np.testing.assert_allclose(f["height"], s.points[:, 2] + 0.04, atol=1e-3)
    d2 = s.features[:, 8:16]
    np.testing.assert_allclose(d2.sum(axis=1), 1.0)


def test_flat_face_is_planar_and_uncurved():
    box = trimesh.creation.box((0.2, 0.2, 0.04))
    s = F.surface_samples(box, seed=0, n=200)
    f = dict(zip(F.FEATURE_NAMES, s.features.T, strict=True))
    top = (s.points[:, 2] > 0.019) & (np.abs(s.points[:, :2]).max(axis=1) < 0.05)
    assert top.sum() > 5
    assert np.all(np.abs(f["curvature_1cm"][top]) < 1.0)
    # the neighbourhood is a flat disc: no scattering, more planar than linear
    assert np.all(f["scattering"][top] < 0.02)
    assert np.all(f["planarity"][top] > f["linearity"][top])
    # axis ray 4 cm, the six cone rays 4 cm / cos 30°: the median is the latter
    np.testing.assert_allclose(f["shape_diameter"][top], 0.04 / np.cos(np.pi / 6), rtol=0.02)
    np.testing.assert_allclose(f["normal_up"][top], 1.0)


def test_geodesic_distance_on_a_sphere(sphere):
    g = F.geodesic_graph(sphere)
    d = F.geodesic_distances(g, np.array([[0, 0, 0.04]]), np.array([[0.04, 0, 0], [0, 0, -0.04]]))
    # edge-graph paths overestimate the true geodesic (π/2 R, π R) by a few per cent
    np.testing.assert_allclose(d[0], [np.pi / 2 * 0.04, np.pi * 0.04], rtol=0.12)
    assert d[0, 0] >= np.pi / 2 * 0.04 * 0.99
