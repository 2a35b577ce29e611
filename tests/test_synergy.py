"""Postural synergies: the SynGrasp data, projection, Jacobian, files, PCA fitting."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from handsim.errors import HandsimError
from handsim.hand import model_dir
from handsim.synergy import SynergyBasis, fit, load_basis, santello


def test_data_file_dip_rows_are_two_thirds_of_pip_rows():
    with open(model_dir("hand15") / "santello_synergies_syngrasp.csv", newline="") as fh:
        rows = {r["joint"]: r for r in csv.DictReader(fh)}
    cols = ["qm_rad"] + [f"z{i}" for i in range(1, 16)]
    for finger in ("index", "middle", "ring", "little"):
        dip = np.array([float(rows[f"{finger}_dip"][c]) for c in cols])
        pip = np.array([float(rows[f"{finger}_pip"][c]) for c in cols])
        assert np.allclose(dip, 2.0 / 3.0 * pip, atol=1e-12, rtol=0)
    assert all(float(rows["middle_abd"][c]) == 0.0 for c in cols)


def test_santello_basis_shape_and_closing_direction(hand):
    basis = santello(15, hand)
    assert basis.S.shape == (15, 15) and basis.k == 15
    assert basis.joint_names == hand.joint_names
    # -z1 closes the whole hand: every MCP and PIP flexes.
    flex = [i for i, n in enumerate(hand.joint_names) if n.endswith(("_mcp", "_pip"))]
    assert np.all(basis.S[flex, 0] < 0)
    for k in range(1, 16):
        assert santello(k, hand).S.shape == (15, k)
    with pytest.raises(HandsimError, match="k must be an integer from 1 to 15, got 0"):
        santello(0, hand)
    with pytest.raises(HandsimError, match="got 16"):
        santello(16, hand)


def test_to_joints_to_synergy_roundtrip_and_clipping(hand, rng):
    basis = santello(4, hand)
    z = rng.normal(scale=0.2, size=(10, 4))
    q, clipped = basis.to_joints(z, clip=False)
    assert q.shape == (10, 15) and not clipped.any()
    assert np.allclose(basis.to_synergy(q), z, atol=1e-10)
    q_big, clipped_big = basis.to_joints(np.array([-10.0, 0, 0, 0]))
    assert clipped_big
    assert np.all(q_big >= hand.lower) and np.all(q_big <= hand.upper)
    q0, c0 = basis.to_joints(np.zeros(4))
    assert np.allclose(q0, basis.mean) and not c0
    with pytest.raises(HandsimError, match="z must have 4 synergy values"):
        basis.to_joints(np.zeros(3))
    with pytest.raises(HandsimError, match="finite"):
        basis.to_joints(np.array([0, np.nan, 0, 0]))


def test_underactuated_jacobian(hand):
    basis = santello(3, hand)
    q = basis.mean
    pos, _ = hand.keypoints(q)
    jac = hand.jacobian(q, hand.keypoint_links, pos)[:, :3].reshape(-1, 15)
    js = basis.jacobian(jac)
    assert js.shape == (21, 3)
    # A small synergy step moves the keypoints by J_S dz (first order).
    dz = np.array([1e-5, -2e-5, 3e-5])
    q2, _ = basis.to_joints(dz, clip=False)
    pos2, _ = hand.keypoints(q2)
    assert np.allclose((pos2 - pos).reshape(-1), js @ dz, atol=1e-9)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_roundtrip(tmp_path, hand, suffix):
    basis = santello(5, hand)
    path = basis.save(tmp_path / f"basis{suffix}")
    back = SynergyBasis.load(path)
    assert back.joint_names == basis.joint_names and back.name == "santello"
    assert np.array_equal(back.S, basis.S) and np.array_equal(back.mean, basis.mean)
    assert np.array_equal(load_basis(path, k=2).S, basis.S[:, :2])
    with pytest.raises(HandsimError, match=r"must end in \.npz or \.json"):
        basis.save(tmp_path / "basis.txt")
    (tmp_path / "broken.json").write_text('{"mean": [1, 2]}')
    with pytest.raises(HandsimError, match="malformed"):
        SynergyBasis.load(tmp_path / "broken.json")


def synthetic_postures(hand, rng, n=400, k=3):
    """Postures on a known k-D subspace around the mean, plus small noise."""
    basis = santello(15, hand)
    directions = np.linalg.qr(rng.normal(size=(15, k)))[0]
    scales = np.array([0.5, 0.3, 0.2][:k])
    z = rng.normal(size=(n, k)) * scales
    return basis.mean + z @ directions.T + rng.normal(scale=0.003, size=(n, 15)), directions


def test_fit_recovers_subspace_and_picks_k_by_variance(hand, rng):
    q, directions = synthetic_postures(hand, rng)
    basis = fit(q, hand=hand)
    assert basis.k == 3
    assert np.cumsum(basis.explained_variance_ratio)[-1] >= 0.95
    # Principal angles between the fitted and true subspaces are small.
    sv = np.linalg.svd(directions.T @ basis.S, compute_uv=False)
    assert sv.min() > 0.99
    assert fit(q, k=2, hand=hand).k == 2
    assert fit(q, variance=0.5, hand=hand).k == 1
    with pytest.raises(HandsimError, match="variance must be in"):
        fit(q, variance=1.5, hand=hand)


def test_fit_from_twenty_column_csv_and_missing_columns(tmp_path, hand, rng):
    q, _ = synthetic_postures(hand, rng, n=60)
    q_all = hand.expand(q)
    path = tmp_path / "postures.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(hand.all_joint_names)
        w.writerows(q_all.tolist())
    basis = fit(path, k=3, hand=hand)
    assert np.allclose(basis.mean, q.mean(axis=0))
    bad = tmp_path / "bad.csv"
    with open(bad, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(hand.joint_names[:-1])
        w.writerows(q[:, :-1].tolist())
    with pytest.raises(HandsimError, match=r"must have columns for joints \['little_pip'\]"):
        fit(bad, hand=hand)
    (tmp_path / "text.csv").write_text("thumb_1,thumb_2\nabc,1\n")
    with pytest.raises(HandsimError, match="non-numeric"):
        fit(tmp_path / "text.csv", hand=hand)
