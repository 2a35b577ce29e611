"""Symmetry-aware key-point error of the energy planner's leave-one-out benchmark
(benchmarks/energy_loo.py, from handsim.objects.symmetry): symmetry detection on
meshes with known symmetry groups, and the symmetry-reduced error of references moved
by a symmetry."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from handsim.objects import symmetry
from planners.dataset import AnnotatedGrasp


def _is_half_turn_about_frame_axis(r: np.ndarray) -> bool:
    """A diagonal ±1 rotation other than the identity: a half turn about x, y or z."""
    return np.allclose(r, np.diag(np.diag(r)), atol=1e-6) and not np.allclose(r, np.eye(3))


def _turn(axis, degrees):
    return Rotation.from_rotvec(np.deg2rad(degrees) * np.asarray(axis, float)).as_matrix()


# ---------------------------------------------------------------------- detection
def test_cylinder_is_radial_about_its_axis_with_the_end_over_end_flip():
    sym = symmetry.detect_symmetry(trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64))
    assert sym.kind == "radial"
    assert abs(abs(sym.axis @ [0, 0, 1]) - 1) < 1e-6
    assert len(sym.rotations) == 2  # identity and a half turn about a perpendicular axis
    flip = sym.rotations[1]
    assert np.allclose(flip @ sym.axis, -sym.axis, atol=1e-6)


def test_cone_is_radial_without_the_flip():
    sym = symmetry.detect_symmetry(trimesh.creation.cone(radius=0.03, height=0.08, sections=64))
    assert sym.kind == "radial"
    assert len(sym.rotations) == 1


def test_sphere_is_spherical():
    assert symmetry.detect_symmetry(trimesh.creation.icosphere(2, radius=0.04)).kind == "spherical"


def test_box_has_its_three_half_turns_and_no_quarter_turn():
    sym = symmetry.detect_symmetry(trimesh.creation.box([0.04, 0.06, 0.1]))
    assert sym.kind == "discrete"
    assert np.allclose(sym.rotations[0], np.eye(3))
    assert len(sym.rotations) == 4
    assert all(_is_half_turn_about_frame_axis(r) for r in sym.rotations[1:])


def test_square_prism_gets_its_quarter_turn_though_trimesh_calls_it_radial():
    mesh = trimesh.creation.box([0.05, 0.05, 0.12])
    assert mesh.symmetry == "radial"  # equal moments only: trimesh's claim to be checked
    sym = symmetry.detect_symmetry(mesh)
    assert sym.kind == "discrete"
    assert len(sym.rotations) == 8  # the dihedral group of the square
    assert any(np.allclose(r, _turn([0, 0, 1], 90), atol=1e-6) for r in sym.rotations)
    assert not any(np.allclose(r, _turn([1, 0, 0], 90), atol=1e-6) for r in sym.rotations)


def test_cube_has_the_24_rotations_though_trimesh_calls_it_spherical():
    mesh = trimesh.creation.box([0.06, 0.06, 0.06])
    assert mesh.symmetry == "spherical"
    sym = symmetry.detect_symmetry(mesh)
    assert sym.kind == "discrete"
    assert len(sym.rotations) == 24


def test_off_centre_union_has_no_symmetry():
    box = trimesh.creation.box([0.04, 0.06, 0.1])
    bump = trimesh.creation.icosphere(2, radius=0.012)
    bump.apply_translation([0.02, 0.012, 0.03])
    mesh = trimesh.boolean.union([box, bump])
    assert mesh.is_watertight
    sym = symmetry.detect_symmetry(mesh)
    assert sym.kind == "none"
    assert len(sym.rotations) == 1


def test_symmetry_is_about_the_centre_of_mass():
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64)
    mesh.apply_translation([0.1, -0.05, 0.02])
    sym = symmetry.detect_symmetry(mesh)
    assert sym.kind == "radial"
    assert np.allclose(sym.centre, [0.1, -0.05, 0.02], atol=1e-6)


def test_non_watertight_mesh_is_rejected():
    mesh = trimesh.creation.box([0.04, 0.06, 0.1])
    mesh.update_faces(np.arange(len(mesh.faces) - 1))
    with pytest.raises(ValueError, match="watertight"):
        symmetry.detect_symmetry(mesh)


# ---------------------------------------------------------------------- errors
def _symmetry(kind, rotations=None, axis=None, centre=(0.0, 0.0, 0.0)):
    rots = np.eye(3)[None] if rotations is None else np.asarray(rotations, float)
    axis = None if axis is None else np.asarray(axis, float)
    return symmetry.Symmetry(kind, np.asarray(centre, float), axis, rots)


@pytest.fixture
def ref(rng):
    return rng.uniform(-0.08, 0.08, size=(7, 3))


def test_reference_turned_about_the_radial_axis_has_zero_error(ref):
    centre = np.array([0.01, 0.02, -0.01])
    sym = _symmetry("radial", axis=[0, 0, 1], centre=centre)
    for degrees in (0.37, 57.3, 181.0, 300.5):  # off the 1° grid: the refinement matters
        moved = centre + (ref - centre) @ _turn([0, 0, 1], degrees).T
        assert np.linalg.norm(moved - ref, axis=1).mean() > 1e-4
        assert symmetry.symmetric_errors(moved, ref, sym).max() < 1e-5


def test_radial_flip_is_used_only_when_the_symmetry_has_it(ref):
    flipped = ref @ _turn([1, 0, 0], 180).T @ _turn([0, 0, 1], 40).T
    with_flip = _symmetry("radial", rotations=[np.eye(3), _turn([1, 0, 0], 180)], axis=[0, 0, 1])
    without = _symmetry("radial", axis=[0, 0, 1])
    assert symmetry.symmetric_errors(flipped, ref, with_flip).max() < 1e-5
    assert symmetry.symmetric_errors(flipped, ref, without).mean() > 5e-3


def test_reference_rotated_arbitrarily_about_a_spherical_centre_has_zero_error(ref):
    centre = np.array([0.0, 0.01, 0.0])
    sym = _symmetry("spherical", centre=centre)
    for seed in range(3):
        r = Rotation.random(random_state=seed).as_matrix()
        moved = centre + (ref - centre) @ r.T
        assert symmetry.symmetric_errors(moved, ref, sym).max() < 1e-5


def test_discrete_error_reduces_only_by_the_group(ref):
    box = symmetry.detect_symmetry(trimesh.creation.box([0.04, 0.06, 0.1]))
    for r in box.rotations:
        assert symmetry.symmetric_errors(ref @ r.T, ref, box).max() < 1e-9
    quarter = ref @ _turn([0, 0, 1], 90).T  # not a symmetry of this box
    assert symmetry.symmetric_errors(quarter, ref, box).mean() > 5e-3


def test_symmetric_error_never_exceeds_the_plain_error(rng):
    syms = [
        _symmetry("none"),
        _symmetry("discrete", rotations=[np.eye(3), _turn([0, 1, 0], 180)]),
        _symmetry("radial", axis=[0, 1, 0]),
        _symmetry("spherical"),
    ]
    for _ in range(5):
        a, b = rng.uniform(-0.08, 0.08, size=(2, 7, 3))
        plain = np.linalg.norm(a - b, axis=1).mean()
        for sym in syms:
            assert symmetry.symmetric_errors(a, b, sym).mean() <= plain + 1e-12


def test_keypoint_errors_of_a_grasp_moved_by_an_object_symmetry(hand):
    """A reference grasp turned about a cylinder's axis (its world_from_palm is in the
    object frame) is wrong as is and right up to symmetry."""
    sym = symmetry.detect_symmetry(trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64))
    q = np.full(15, 0.3)
    t = np.eye(4)
    t[:3, 3] = [0.0, -0.09, 0.01]
    t[:3, :3] = _turn([1, 0, 0], 90)
    ref = AnnotatedGrasp("primitive:cylinder:0.03,0.1", t, q, (), {})
    turn = np.eye(4)
    turn[:3, :3] = _turn(sym.axis, 75)
    moved = turn @ t
    first, nearest, symmetric = symmetry.keypoint_errors(hand, q, moved, [ref], sym)
    assert np.allclose(first, nearest)
    assert nearest.mean() > 0.05
    assert symmetric.max() < 1e-5


def test_reference_agreement_counts_symmetric_copies_as_agreeing(hand):
    sym = symmetry.detect_symmetry(trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64))
    q = np.full(15, 0.3)
    t = np.eye(4)
    t[:3, 3] = [0.0, -0.09, 0.01]
    t[:3, :3] = _turn([1, 0, 0], 90)
    turn = np.eye(4)
    turn[:3, :3] = _turn(sym.axis, 120)
    refs = [AnnotatedGrasp("primitive:cylinder:0.03,0.1", m, q, (), {}) for m in (t, turn @ t)]
    plain, symmetric = symmetry.reference_agreement(hand, refs, sym)
    assert plain.shape == symmetric.shape == (2, 7)
    assert plain.mean() > 0.05
    assert symmetric.max() < 1e-5
    single = symmetry.reference_agreement(hand, refs[:1], sym)
    assert single[0].shape == single[1].shape == (0, 7)
