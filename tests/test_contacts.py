"""Contacts dataclass and contact-model helpers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handsim.config import DEFAULT_MU
from handsim.contacts import (
    Contacts,
    contact_jacobian,
    friction_edges,
    selection_matrix,
    tangent_frames,
)
from handsim.errors import HandsimError


def _two() -> Contacts:
    return Contacts([[0.05, 0, 0], [-0.05, 0, 0]], [[-2.0, 0, 0], [1.0, 0, 0]])


def test_defaults_normalise_and_freeze():
    c = _two()
    assert c.n == 2 and len(c) == 2
    assert c.mu == DEFAULT_MU
    assert c.model == ("hard", "hard")
    assert c.links == (None, None) and c.keypoints == (None, None)
    np.testing.assert_allclose(c.normals, [[-1, 0, 0], [1, 0, 0]])
    assert c.n_l == 6
    with pytest.raises(ValueError):
        c.points[0, 0] = 1.0  # read-only
    soft = c.replace(model=["soft", "hard"])
    assert soft.n_l == 7 and list(soft.components) == [4, 3]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"points": [[np.nan, 0, 0]], "normals": [[1, 0, 0]]}, r"points must be finite"),
        ({"points": [[0, 0, 0]], "normals": [[np.nan, 0, 0]]}, r"normals must be finite"),
        ({"points": [[0, 0, 0]], "normals": [[0, 0, 0]]}, r"normals must be non-zero.*\[0"),
        ({"points": [[0, 0, 0]], "normals": [[1, 0, 0]], "mu": -0.1}, r"mu must be .*-0\.1"),
        ({"points": [[0, 0, 0]], "normals": [[1, 0, 0]], "mu": np.nan}, r"mu must be"),
        (
            {"points": [[0, 0, 0], [1, 0, 0]], "normals": [[1, 0, 0]]},
            r"normals must have the shape of points \(2, 3\), got \(1, 3\)",
        ),
        ({"points": [[0, 0]], "normals": [[1, 0]]}, r"points must be an \(n, 3\) array"),
        ({"points": [[0, 0, 0]], "normals": [[1, 0, 0]], "model": "sticky"}, r"model\[0\]"),
        ({"points": [[0, 0, 0]], "normals": [[1, 0, 0]], "links": ["a", "b"]}, r"links"),
        ({"points": [[0, 0, 0]], "normals": [[1, 0, 0]], "torsion": -1}, r"torsion"),
    ],
)
def test_bad_input_names_the_problem(kwargs, message):
    with pytest.raises(HandsimError, match=message):
        Contacts(**kwargs)
    assert issubclass(HandsimError, ValueError)


def test_zero_contacts_are_valid():
    c = Contacts(np.zeros((0, 3)), [])
    assert c.n == 0 and c.n_l == 0 and c.model == ()


def test_transformed_and_round_trip():
    c = _two().replace(links=("index_distal", None), model="soft", mu=0.3)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    T[:3, 3] = [0.1, 0.2, -0.3]
    m = c.transformed(T)
    np.testing.assert_allclose(m.points, c.points @ T[:3, :3].T + T[:3, 3])
    np.testing.assert_allclose(m.normals, c.normals @ T[:3, :3].T)
    back = Contacts.from_dict(c.to_dict())
    np.testing.assert_array_equal(back.points, c.points)
    assert back.links == c.links and back.model == c.model and back.mu == 0.3
    with pytest.raises(HandsimError, match="missing required key 'normals'"):
        Contacts.from_dict({"points": [[0, 0, 0]]})


def test_frames_are_orthonormal_and_move_with_the_grasp():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(5, 3)) * 0.05
    N = -P / np.linalg.norm(P, axis=1)[:, None] + 0.3 * rng.normal(size=(5, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    o = np.array([0.01, -0.02, 0.0])
    F = tangent_frames(P, N, o)
    for R in F:
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(F[:, :, 0], N)
    Rm = Rotation.from_euler("zyx", [0.7, 0.1, -0.4]).as_matrix()
    t = np.array([1.0, 2.0, 3.0])
    F2 = tangent_frames(P @ Rm.T + t, N @ Rm.T, Rm @ o + t)
    np.testing.assert_allclose(F2, Rm[None] @ F, atol=1e-12)


def test_single_contact_frame_falls_back_to_an_axis():
    F = tangent_frames(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(F[0].T @ F[0], np.eye(3), atol=1e-12)


def test_edges_lie_on_the_cone():
    N = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    F = tangent_frames(np.array([[0, 0, -1.0], [-1.0, 0.2, 0]]), N, np.zeros(3))
    E = friction_edges(F, 0.4, 8)
    assert E.shape == (2, 8, 3)
    fn = np.einsum("ijk,ik->ij", E, N)
    np.testing.assert_allclose(fn, 1.0)
    ft = np.linalg.norm(E - fn[..., None] * N[:, None, :], axis=2)
    np.testing.assert_allclose(ft, 0.4)
    with pytest.raises(HandsimError, match="n_edges"):
        friction_edges(F, 0.4, 2)


def test_selection_matrix_and_contact_jacobian():
    c = _two().replace(model=["soft", "hard"])
    H = selection_matrix(c.model, c.normals)
    assert H.shape == (7, 12)
    rng = np.random.default_rng(0)
    J6 = rng.normal(size=(2, 6, 15))
    J = contact_jacobian(c, J6)
    Jtilde = J6.reshape(12, 15)
    np.testing.assert_allclose(J, H @ Jtilde)
    np.testing.assert_allclose(J[3], c.normals[0] @ J6[0, 3:6])
    with pytest.raises(HandsimError, match=r"J6 must be \(2, 6, n_q\)"):
        contact_jacobian(c, J6[:, :3])
