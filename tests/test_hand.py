"""The hand models: URDF vs DH kinematics, coupling, limits, keypoints, Jacobians.

Tests that take ``model`` run on every model the generator writes (hand15, hand15a);
those that take ``hand`` check hand15's own numbers.
"""

from __future__ import annotations

import itertools

import numpy as np
import pybullet as p
import pytest

from handsim import hand_poses, kinematics, urdf_build
from handsim.errors import AssetError, HandsimError
from handsim.hand import Hand, load_hand, model_dir

EXPECTED_ORDER = (
    "thumb_1", "thumb_2", "thumb_3", "thumb_4", "index_abd", "index_mcp", "index_pip",
    "middle_mcp", "middle_pip", "ring_abd", "ring_mcp", "ring_pip", "little_abd",
    "little_mcp", "little_pip",
)  # fmt: skip


@pytest.fixture(params=sorted(urdf_build.MODELS), scope="module")
def model(request):
    return load_hand(request.param)


def random_q(hand, rng, n):
    return rng.uniform(hand.lower, hand.upper, size=(n, hand.n_dof))


def test_joint_order_and_coupling(model):
    hand = model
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


def test_urdf_fk_equals_dh_fk(model, rng):
    """Every DH frame (joint frames and fingertips) from the URDF tree to 1e-9."""
    rows = urdf_build.model_rows(model.name)
    tree = model.tree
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


def test_fk_matches_pybullet(model, rng):
    """Independent check: our numpy FK against PyBullet's link states."""
    from handsim.bullet import load_hand_body, set_hand_posture

    hand = model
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


@pytest.mark.parametrize("name", sorted(urdf_build.MODELS))
def test_committed_urdf_and_poses_equal_fresh_build(name, tmp_path):
    """`python -m handsim.urdf_build` reproduces every model folder: the URDF byte for
    byte; poses.toml is kept when every value is within POSE_TOL of the fresh solve,
    the pinch pose when it solves the pinch problem as well as the fresh one
    (the pinch pose's last printed digit moves with the BLAS build), and then the
    regenerated folder equals the committed one byte for byte."""
    import tomllib

    folder = model_dir(name)
    assert (folder / f"{name}.urdf").read_text() == urdf_build.build_urdf(name)
    committed = tomllib.loads((folder / "poses.toml").read_text())["poses"]
    fresh = tomllib.loads(urdf_build.build_poses(name))["poses"]
    assert committed.keys() == fresh.keys()
    for pose in committed:
        if pose == "pinch":  # many near-equal solutions: the committed one solves it as well
            urdf = folder / f"{name}.urdf"
            assert hand_poses.pinch_cost(urdf, committed[pose]) <= (
                hand_poses.pinch_cost(urdf, fresh[pose]) + hand_poses.PINCH_COST_TOL
            )
            continue
        for joint, value in committed[pose].items():
            assert value == pytest.approx(fresh[pose][joint], abs=hand_poses.POSE_TOL), (
                pose,
                joint,
            )
    out = tmp_path / name
    for f in ("poses.toml", f"{name}.urdf"):
        out.mkdir(exist_ok=True)
        (out / f).write_bytes((folder / f).read_bytes())
    (out / f"{name}.urdf").write_text("stale")
    urdf_build.write_model(name, out)
    for f in ("poses.toml", f"{name}.urdf"):
        assert (out / f).read_bytes() == (folder / f).read_bytes(), f


def test_scale_limits_mass_and_geometry(model):
    hand = model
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


def test_synergy_mean_and_poses_inside_limits(model):
    from handsim.synergy import santello

    hand = model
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


def test_pinch_pose_puts_the_pads_face_to_face(model):
    """Every model's pinch pose: thumb and index pads 20 mm apart, facing (at the mean
    posture hand15a's longer thumb reaches past the index pad, so hand15's check above
    is hand15's own)."""
    pos, normals = model.keypoints(model.pose("pinch"))
    d = pos[1] - pos[0]
    assert np.linalg.norm(d) == pytest.approx(0.02, abs=2e-3)
    assert normals[0] @ d / np.linalg.norm(d) > 0.9
    assert normals[1] @ d / np.linalg.norm(d) < -0.9
    _, n_open = model.keypoints(model.pose("open"))
    assert np.all(n_open[1:, 2] < -0.9)


def test_model_names_are_their_folders():
    from handsim.hand import available_hands

    assert available_hands() == ("hand15", "hand15a")
    for name in available_hands():
        assert load_hand(name).name == name
        assert urdf_build.urdf_path(name) == model_dir(name) / f"{name}.urdf"


def test_thumb_segment_lengths():
    """hand15: SynGrasp's 25 + 15 + 10 mm at the 1.13 scale (56.5 mm); hand15a:
    Buchholz et al. (1992) 0.251 / 0.196 / 0.158 of the 186.45 mm hand length."""
    rows = urdf_build.model_rows("hand15")
    length = urdf_build.hand_length(rows)
    assert length == pytest.approx(0.18645, abs=1e-9)
    h15 = np.array(urdf_build.thumb_lengths("hand15"))
    assert h15 == pytest.approx(np.array([25.0, 15.0, 10.0]) * 1.13e-3, abs=1e-12)
    h15a = np.array(urdf_build.thumb_lengths("hand15a"))
    assert h15a == pytest.approx(np.array([0.251, 0.196, 0.158]) * length, abs=1e-12)
    assert 1e3 * h15a == pytest.approx([46.80, 36.54, 29.46], abs=0.01)
    assert 1e3 * h15a.sum() == pytest.approx(112.8, abs=0.05)
    little = sum(r.a for r in rows if r.finger == "little")
    assert h15.sum() < little < h15a.sum()  # 56.5 < 70.1 < 112.8 mm


def test_hand15a_is_hand15_with_another_thumb():
    """Same joints, names, axes, limits, coupling, keypoints, masses and geometry but
    the three thumb segments (their joint offsets, capsules and inertias, and the frames
    carried at the thumb's tip)."""
    import xml.etree.ElementTree as ET

    def elements(name):
        root = ET.parse(model_dir(name) / f"{name}.urdf").getroot()
        return {(e.tag, e.get("name")): ET.tostring(e) for e in root if e.get("name")}

    a, b = elements("hand15"), elements("hand15a")
    assert a.keys() == b.keys()
    changed = {key[1] for key in a if a[key] != b[key]}
    assert changed == {
        "thumb_2_link", "thumb_3_link", "thumb_4_link",  # capsules and inertias
        "thumb_3", "thumb_4", "thumb_dh_tip_joint", "thumb_tip_joint",  # offsets
    }  # fmt: skip
    h15, h15a = load_hand("hand15"), load_hand("hand15a")
    assert h15.joint_names == h15a.joint_names
    assert np.array_equal(h15.coupling, h15a.coupling)
    assert np.array_equal(h15.lower, h15a.lower) and np.array_equal(h15.upper, h15a.upper)
    for pose in ("open", "mean", "power"):  # the same rule gives the same postures
        assert np.array_equal(h15.pose(pose), h15a.pose(pose))
    # Joint axes agree at any posture (the thumb's rotate with the same angles).
    q = h15.pose("mean")
    ta, tb = h15.link_poses(q), h15a.link_poses(q)
    for name in h15.link_names:
        i = h15.link_index(name)
        assert np.allclose(ta[i, :3, :3], tb[i, :3, :3], atol=1e-12), name


def test_batched_fk_matches_single_and_wrist_pose(model, rng):
    hand = model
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


def test_jacobian_matches_finite_differences(model, rng):
    from scipy.spatial.transform import Rotation

    hand = model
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
