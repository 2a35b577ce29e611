"""The hand model: URDF vs DH kinematics, coupling, limits, keypoints, Jacobians."""

from __future__ import annotations

import itertools

import numpy as np
import pybullet as p
import pytest

from handsim import kinematics, urdf_build
from handsim.errors import AssetError, HandsimError
from handsim.hand import Hand, load_hand, model_dir

EXPECTED_ORDER = (
    "thumb_1", "thumb_2", "thumb_3", "thumb_4", "index_abd", "index_mcp", "index_pip",
    "middle_mcp", "middle_pip", "ring_abd", "ring_mcp", "ring_pip", "little_abd",
    "little_mcp", "little_pip",
)  # fmt: skip


def random_q(hand, rng, n):
    return rng.uniform(hand.lower, hand.upper, size=(n, hand.n_dof))


def test_joint_order_and_coupling(hand):
    assert hand.n_dof == 15
    assert hand.joint_names == EXPECTED_ORDER
    assert len(hand.all_joint_names) == 20
    c = hand.coupling
    for finger in ("index", "middle", "ring", "little"):
        dip = hand.all_joint_names.index(f"{finger}_dip")
        pip = hand.joint_names.index(f"{finger}_pip")
        assert c[dip, pip] == pytest.approx(2.0 / 3.0)
        assert np.count_nonzero(c[dip]) == 1
    middle_abd = hand.all_joint_names.index("middle_abd")
    assert not np.any(c[middle_abd])
    q = np.arange(15) / 10.0
    assert np.allclose(hand.reduce(hand.expand(q)), q)


def test_urdf_fk_equals_dh_fk(hand, rng):
    """Every DH frame (joint frames and fingertips) from the URDF tree to 1e-9."""
    rows = urdf_build.read_dh_table()
    tree = hand.tree
    for _ in range(20):
        q_all = rng.uniform(-1.5, 1.5, size=20)  # any angles, coupling not assumed
        rot, pos = kinematics.forward(tree, q_all[None, :])
        dh = urdf_build.dh_forward(rows, dict(zip(tree.joint_names, q_all, strict=True)))
        for finger in urdf_build.FINGERS:
            chain = [r for r in rows if r.finger == finger]
            # The URDF link of row i+1 has its origin at DH frame i; the dh_tip link is
            # the last DH frame. Compare origins and full rotations of the tip.
            for r, nxt in itertools.pairwise(chain):
                li = tree.link_index[f"{nxt.joint}_link"]
                assert np.allclose(pos[0, li], dh[r.joint][:3, 3], atol=1e-9)
                # z axes agree (URDF link frame = DH frame rotated about z by q + theta)
                assert np.allclose(rot[0, li][:, 2], dh[r.joint][:3, 2], atol=1e-9)
            tip = tree.link_index[f"{finger}_dh_tip"]
            assert np.allclose(pos[0, tip], dh[chain[-1].joint][:3, 3], atol=1e-9)
            assert np.allclose(rot[0, tip], dh[chain[-1].joint][:3, :3], atol=1e-9)


def test_fk_matches_pybullet(hand, rng):
    """Independent check: our numpy FK against PyBullet's link states."""
    from handsim.bullet import load_hand_body, set_hand_posture

    client = p.connect(p.DIRECT)
    try:
        bh = load_hand_body(hand, client, fixed_base=True)
        for q in random_q(hand, rng, 5):
            set_hand_posture(hand, bh, q)
            poses = hand.link_poses(q)
            for name in ("index_tip", "thumb_tip", "little_dh_tip", "ring_pip_link"):
                state = p.getLinkState(
                    bh.body, bh.link_index[name], computeForwardKinematics=1, physicsClientId=client
                )
                assert np.allclose(state[4], poses[hand.link_index(name), :3, 3], atol=1e-6)
    finally:
        p.disconnect(client)


def test_committed_urdf_and_poses_equal_fresh_build():
    folder = model_dir("hand15")
    assert (folder / "hand15.urdf").read_text() == urdf_build.build_urdf()
    import tomllib

    committed = tomllib.loads((folder / "poses.toml").read_text())["poses"]
    fresh = tomllib.loads(urdf_build.build_poses())["poses"]
    assert committed.keys() == fresh.keys()
    for name in committed:
        for joint, value in committed[name].items():
            assert value == pytest.approx(fresh[name][joint], abs=2e-3), (name, joint)


def test_scale_limits_mass_and_geometry(hand):
    pos, _ = hand.keypoints(np.zeros(15).clip(hand.lower, hand.upper))
    tip = hand.link_poses(np.clip(np.zeros(15), hand.lower, hand.upper))
    middle_tip = tip[hand.link_index("middle_dh_tip"), :3, 3]
    # Straight middle finger (abd fixed, flexion at 0): hand length 185-190 mm.
    q = hand.pose("open")
    q[hand.joint_names.index("middle_mcp")] = 0.0
    q[hand.joint_names.index("middle_pip")] = 0.0
    length = hand.link_poses(q)[hand.link_index("middle_dh_tip"), 1, 3]
    assert 0.185 <= length <= 0.190
    assert middle_tip[1] > 0.15
    for cap in hand.capsules:
        assert 0.0075 <= cap.radius <= 0.011 or cap.link == "palm"
    palm = hand.boxes[0]
    assert 0.020 <= palm.size[2] <= 0.025
    mass = sum(float(m) for m in _masses(hand))
    assert 0.4 <= mass <= 0.6
    assert pos.shape == (7, 3)


def _masses(hand):
    import xml.etree.ElementTree as ET

    root = ET.parse(hand.urdf_path).getroot()
    return [float(m.get("value")) for m in root.iter("mass")]


def test_synergy_mean_and_poses_inside_limits(hand):
    from handsim.synergy import santello

    mean = santello(15, hand).mean
    assert np.all(mean >= hand.lower) and np.all(mean <= hand.upper)
    for name in ("open", "mean", "power", "pinch"):
        q = hand.pose(name)
        assert np.all(q >= hand.lower - 1e-9) and np.all(q <= hand.upper + 1e-9), name


def test_thumb_pad_faces_finger_pads(hand):
    pos, normals = hand.keypoints(hand.pose("mean"))
    d = pos[1] - pos[0]  # opposition with the index finger
    assert normals[0] @ d / np.linalg.norm(d) > 0.5
    assert normals[1] @ d / np.linalg.norm(d) < -0.5
    # Open hand: finger pads and palm keypoints face -z (palm side).
    _, n_open = hand.keypoints(hand.pose("open"))
    assert np.all(n_open[1:, 2] < -0.9)


def test_batched_fk_matches_single_and_wrist_pose(hand, rng):
    from scipy.spatial.transform import Rotation

    qs = random_q(hand, rng, 6)
    wrist = np.tile(np.eye(4), (6, 1, 1))
    wrist[:, :3, :3] = Rotation.random(6, random_state=1).as_matrix()
    wrist[:, :3, 3] = rng.normal(size=(6, 3))
    pb, nb = hand.keypoints(qs, wrist)
    for i in range(6):
        ps, ns = hand.keypoints(qs[i])
        assert np.allclose(pb[i], ps @ wrist[i, :3, :3].T + wrist[i, :3, 3], atol=1e-12)
        assert np.allclose(nb[i], ns @ wrist[i, :3, :3].T, atol=1e-12)


def test_jacobian_matches_finite_differences(hand, rng):
    from scipy.spatial.transform import Rotation

    wrist = np.eye(4)
    wrist[:3, :3] = Rotation.random(random_state=3).as_matrix()
    wrist[:3, 3] = [0.1, -0.2, 0.3]
    eps = 1e-6
    for q in random_q(hand, rng, 3):
        # Keypoints plus arbitrary points rigidly attached to links.
        links = [*list(hand.keypoint_links), "index_pip_link", "thumb_3_link", "palm"]
        poses = hand.link_poses(q, wrist)
        local = rng.normal(scale=0.02, size=(len(links), 3))
        idx = [hand.link_index(link) for link in links]
        pts = np.array(
            [poses[i, :3, :3] @ v + poses[i, :3, 3] for i, v in zip(idx, local, strict=True)]
        )
        jac = hand.jacobian(q, links, pts, wrist)
        assert jac.shape == (len(links), 6, 15)
        for j in range(15):
            dq = np.zeros(15)
            dq[j] = eps
            pp = hand.link_poses(q + dq, wrist)
            pm = hand.link_poses(q - dq, wrist)
            for k, (i, v) in enumerate(zip(idx, local, strict=True)):
                fd = (pp[i, :3, :3] @ v + pp[i, :3, 3]) - (pm[i, :3, :3] @ v + pm[i, :3, 3])
                assert np.allclose(jac[k, :3, j], fd / (2 * eps), atol=1e-7)
                dr = pp[i, :3, :3] @ pm[i, :3, :3].T
                omega = np.array([dr[2, 1] - dr[1, 2], dr[0, 2] - dr[2, 0], dr[1, 0] - dr[0, 1]])
                assert np.allclose(jac[k, 3:, j], omega / (4 * eps), atol=1e-6)
    kj = hand.keypoint_jacobians(q, wrist)
    assert kj.shape == (7, 3, 15)


def _loop_point_jacobians(tree, rot, pos, links, points):
    """The definition, one point and one joint at a time: column j is
    (w_j x (p - o_j), w_j) when joint j is on the point's path to the root."""
    jac = np.zeros((len(links), 6, len(tree.joint_names)))
    for k, (li, point) in enumerate(zip(links, points, strict=True)):
        for a in tree.ancestors(int(li)):
            j = tree.joint_of_link[a]
            if j < 0:
                continue
            w = rot[a] @ tree.axis[a]
            jac[k, :3, j] = np.cross(w, point - pos[a])
            jac[k, 3:, j] = w
    return jac


def test_vectorised_point_jacobians_are_the_loop_to_the_bit(hand, rng):
    from scipy.spatial.transform import Rotation

    n_links = len(hand.link_names)
    for seed in range(20):
        wrist = np.eye(4)
        wrist[:3, :3] = Rotation.random(random_state=seed).as_matrix()
        wrist[:3, 3] = rng.normal(scale=0.1, size=3)
        poses = hand.link_poses(random_q(hand, rng, 1)[0], wrist)
        rot, pos = poses[:, :3, :3], poses[:, :3, 3]
        links = rng.integers(0, n_links, size=12)
        pts = rng.normal(scale=0.1, size=(12, 3))
        pts[:4] = pos[links[:4]]  # zero lever arms
        fast = kinematics.point_jacobians(hand.tree, rot, pos, links, pts)
        slow = _loop_point_jacobians(hand.tree, rot, pos, links, pts)
        np.testing.assert_array_equal(fast, slow)
        assert np.array_equal(np.signbit(fast), np.signbit(slow))


def test_coupling_is_summed_term_by_term(hand, rng):
    """J_15 = J_20 C, each entry its non-zero terms added in joint order with every
    product rounded: the same numbers on every BLAS (a fused multiply-add in a matrix
    product rounds once), and within an ulp of the matrix product."""
    jac20 = rng.normal(size=(9, 6, len(hand.all_joint_names)))
    coupled = kinematics.apply_coupling(jac20, hand.coupling)
    expected = np.zeros(coupled.shape)
    for k in range(hand.coupling.shape[1]):
        for j in np.flatnonzero(hand.coupling[:, k]):
            expected[..., k] = expected[..., k] + jac20[..., j] * hand.coupling[j, k]
    np.testing.assert_array_equal(coupled, expected)
    np.testing.assert_allclose(coupled, jac20 @ hand.coupling, rtol=1e-15, atol=1e-15)


def test_jacobian_at_is_jacobian_from_link_poses(hand, rng):
    wrist = np.eye(4)
    wrist[:3, 3] = [0.02, 0.0, -0.1]
    q = random_q(hand, rng, 1)[0]
    links = [*hand.keypoint_links, "ring_dip_link", "palm"]
    pts = rng.normal(scale=0.05, size=(len(links), 3))
    idx = [hand.link_index(link) for link in links]
    at = hand.jacobian_at(hand.link_poses(q, wrist), idx, pts)
    np.testing.assert_array_equal(at, hand.jacobian(q, links, pts, wrist))
    with pytest.raises(HandsimError, match="link_poses"):
        hand.jacobian_at(np.eye(4), idx, pts)
    with pytest.raises(HandsimError, match="match in length"):
        hand.jacobian_at(hand.link_poses(q), idx[:-1], pts)


def test_bad_joint_vectors_are_rejected(hand):
    with pytest.raises(HandsimError, match=r"15 joint values.*got shape \(14,\)"):
        hand.keypoints(np.zeros(14))
    q = np.zeros(15)
    q[3] = np.nan
    with pytest.raises(HandsimError, match="finite.*thumb_4"):
        hand.keypoints(q)
    with pytest.raises(HandsimError, match="pose must be one of .* got 'fist'"):
        hand.pose("fist")
    with pytest.raises(HandsimError, match="world_from_palm"):
        hand.keypoints(np.zeros(15), np.eye(3))
    with pytest.raises(HandsimError, match="hand must be one of"):
        load_hand("hand99")


def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(AssetError, match="not found"):
        load_hand(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'></robot>")
    with pytest.raises(AssetError, match="not valid XML"):
        Hand(bad)
    two_roots = tmp_path / "two.urdf"
    two_roots.write_text("<robot name='x'><link name='a'/><link name='b'/></robot>")
    with pytest.raises(AssetError, match="exactly one root"):
        Hand(two_roots)
    no_limit = tmp_path / "nolimit.urdf"
    no_limit.write_text(
        "<robot name='x'><link name='a'/><link name='b'/>"
        "<joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint></robot>"
    )
    with pytest.raises(AssetError, match="no <limit>"):
        Hand(no_limit)


def test_small_batch_fk_equals_large_batch_fk(hand, rng):
    q_all = hand.expand(random_q(hand, rng, 5))
    rot, pos = kinematics.forward(hand.tree, q_all)
    t = kinematics.forward_small(hand.tree, q_all)
    assert np.allclose(t[..., :3, :3], rot, atol=1e-12)
    assert np.allclose(t[..., :3, 3], pos, atol=1e-12)
