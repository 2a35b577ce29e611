"""Hand primitives, GMM/GMR and the mesh curvature of seed 003 (the library side)."""

from __future__ import annotations

import numpy as np
import pytest

from handsim.errors import HandsimError
from handsim.hand import load_hand
from handsim.motion.gmr import GMM, fit_gmm, gmr, reference, select_gmm
from handsim.motion.primitives import (
    components_for,
    fit_primitives,
    from_motions,
    from_trials,
    lowpass,
    movement_window,
    segment,
    subspace_cosines,
)
from handsim.motion.synth import TrajectoryGenerator
from handsim.motion.trials import from_hand15
from handsim.objects import load
from handsim.objects.curvature import shape_features


def test_lowpass_is_the_seeds_zero_phase_5hz_butterworth():
    t = np.arange(0, 4, 0.01)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = np.sin(2 * np.pi * 20.0 * t)
    out = lowpass(np.c_[slow, fast], 100.0)
    mid = slice(100, 300)
    assert np.abs(out[mid, 0] - slow[mid]).max() < 0.08  # 1 Hz passes, no phase lag
    assert np.abs(out[mid, 1]).max() < 0.02  # 20 Hz: second order twice, (5/20)^4
    with pytest.raises(HandsimError, match="cutoff_hz"):
        lowpass(np.c_[slow], 8.0)


def test_movement_window_and_segment_cut_a_known_ramp():
    t = np.arange(0, 3, 0.01)
    ramp = np.clip((t - 0.8) / 1.2, 0, 1)
    smooth = ramp**2 * (3 - 2 * ramp)  # smoothstep from 0.8 s to 2.0 s
    q = np.c_[smooth, -0.5 * smooth]
    start, end = movement_window(t, q)
    assert 0.8 <= start < 0.95 and 1.85 < end <= 2.0
    cut = segment(t, q, 0.8, 2.0, 100)
    assert cut.shape == (100, 2)
    assert cut[0, 0] == pytest.approx(0.0, abs=1e-9) and cut[-1, 0] == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(HandsimError, match="end > start"):
        segment(t, q, 2.0, 1.0)
    with pytest.raises(HandsimError, match="does not move"):
        movement_window(t, np.zeros((t.size, 2)))


def test_pca_recovers_a_known_two_dimensional_subspace():
    hand = load_hand("hand15")
    rng = np.random.default_rng(0)
    span = hand.upper - hand.lower
    basis = np.linalg.qr(rng.normal(size=(15, 2)))[0].T  # (2, 15) orthonormal in [0,1] units
    w = rng.normal(size=(4000, 2)) * [0.2, 0.1]
    u = 0.5 + w @ basis + rng.normal(scale=0.002, size=(4000, 15))
    q = hand.lower + span * u
    p = fit_primitives(q, k=2)
    assert p.explained > 0.99
    assert subspace_cosines(p, p).min() == pytest.approx(1.0)
    cos = np.linalg.svd(p.components @ basis.T, compute_uv=False)
    assert cos.min() > 0.999
    assert p.variance_ratio.sum() == pytest.approx(1.0)
    assert fit_primitives(q, share=0.99).k == 2 == components_for(p.variance_ratio, 0.99)
    # inputs and joints invert each other inside the subspace
    w2 = p.to_inputs(q[:10])
    assert np.allclose(p.to_inputs(p.to_joints(w2)), w2, atol=1e-9)


def test_primitive_one_opens_the_hand_on_real_movements():
    gen = TrajectoryGenerator(n_subjects=2, grasps=[1, 11, 13], seed=0)
    ts = from_motions(gen.motions(), gen.rate_hz)
    p = fit_primitives(ts.postures(), k=4)
    hand = load_hand("hand15")
    flex = [
        i
        for i, n in enumerate(hand.joint_names)
        if n.endswith(("_mcp", "_pip")) and not n.startswith("thumb")
    ]
    opened = p.to_joints(np.r_[p.sd[0], 0, 0, 0])
    mean = p.to_joints(np.zeros(4))
    assert opened[flex].sum() < mean[flex].sum()
    # the movements start open and end closed: w1 falls along the movement
    w = p.to_inputs(ts.q)
    assert np.mean(w[:, -1, 0] < w[:, 0, 0]) > 0.9


def test_motions_are_what_the_trials_read_out():
    gen = TrajectoryGenerator(n_subjects=1, grasps=[13], seed=4, noise_deg=0.0)
    motions = gen.subject_motions(1)
    trials = gen.subject_trials(1)
    assert len(motions) == len(trials) == 9
    for m, t in zip(motions, trials, strict=True):
        assert np.array_equal(from_hand15(m.q), t.angles)
        assert (m.onset_s, m.end_s) == (t.onset_s, t.end_s)
    # the HUST trials give the same trajectories up to the abduction they lack
    a = from_motions(motions, gen.rate_hz, noise_deg=0.0)
    b = from_trials(trials)
    hand = load_hand("hand15")
    keep = [i for i, n in enumerate(hand.joint_names) if not n.endswith("_abd")]
    assert np.abs(a.q[..., keep] - b.q[..., keep]).max() < 1e-9


def test_generator_pairs_use_their_own_table_and_seeds(tmp_path):
    from handsim.motion.postures import build_table, load_table

    path = build_table(tmp_path / "t.csv", scales=(1.0,), pairs=[(13, "062_dice")], command="test")
    table = load_table(str(path))
    assert list(table.q) == [(13, "062_dice")]
    assert "1 (grasp, catalogue object) pairs" in path.read_text().splitlines()[0]
    gen = TrajectoryGenerator(n_subjects=1, seed=0, pairs=[(13, "062_dice")], table=str(path))
    motions = gen.subject_motions(1)
    assert [(m.grasp_id, m.object, m.object_index) for m in motions] == [(13, "062_dice", 3)] * 3
    assert gen.get_params()["pairs"] == [[13, "062_dice"]]
    with pytest.raises(HandsimError, match="not both"):
        build_table(tmp_path / "u.csv", grasps=(13,), pairs=[(13, "062_dice")])


# ---------------------------------------------------------------------- GMR
def test_gmr_of_one_gaussian_is_linear_regression():
    mean = np.array([0.5, 1.0, -2.0])
    a = np.array([[0.04, 0.02, -0.01], [0.02, 0.09, 0.0], [-0.01, 0.0, 0.25]])
    gmm = GMM(np.ones(1), mean[None], a[None])
    t = np.array([0.1, 0.5, 0.9])
    mu, cov = gmr(gmm, t)
    slope = a[1:, 0] / a[0, 0]
    assert np.allclose(mu, mean[1:] + (t[:, None] - 0.5) * slope)
    schur = a[1:, 1:] - np.outer(a[1:, 0], a[0, 1:]) / a[0, 0]
    assert np.allclose(cov, schur)
    assert np.allclose(gmr(gmm, t, "seed")[1], schur)  # β = 1: the seed's form agrees


def test_gmr_mixture_covariance_is_that_of_the_conditional_mixture():
    rng = np.random.default_rng(1)
    gmm = GMM(
        np.array([0.5, 0.5]),
        np.array([[0.4, 1.0], [0.6, -1.0]]),
        np.array([[[0.02, 0.0], [0.0, 0.04]], [[0.02, 0.0], [0.0, 0.01]]]),
    )
    mu, cov = gmr(gmm, np.array([0.5]))
    # at t = 0.5 both components are equally responsible: w ~ ½N(1, .04) + ½N(-1, .01)
    samples = np.r_[rng.normal(1.0, 0.2, 200_000), rng.normal(-1.0, 0.1, 200_000)]
    assert mu[0, 0] == pytest.approx(samples.mean(), abs=0.01)
    assert cov[0, 0, 0] == pytest.approx(samples.var(), rel=0.01)
    seed_cov = gmr(gmm, np.array([0.5]), "seed")[1]
    assert seed_cov[0, 0, 0] == pytest.approx(0.25 * 0.04 + 0.25 * 0.01)
    with pytest.raises(HandsimError, match="covariance"):
        gmr(gmm, np.array([0.5]), "other")


def test_bic_finds_two_separated_clusters_and_gmr_follows_a_curve():
    rng = np.random.default_rng(2)
    data = np.r_[rng.normal([0.2, 0.0], 0.03, (300, 2)), rng.normal([0.8, 1.0], 0.03, (300, 2))]
    gmm, bic = select_gmm(data, max_components=4)
    assert gmm.n_components == 2 and bic.size == 4 and np.argmin(bic) == 1
    assert fit_gmm(data, 2)[0].means[0, 0] < fit_gmm(data, 2)[0].means[1, 0]  # phase order
    phase = np.linspace(0, 1, 100)
    curve = np.c_[np.sin(np.pi * phase), phase**2]
    seqs = curve[None] + rng.normal(scale=0.02, size=(10, 100, 2))
    ref = reference(seqs, phase, n_components=None, max_components=4)
    assert np.sqrt(np.mean((ref.mean - curve) ** 2)) < 0.03
    assert ref.sd.shape == (100, 2) and np.all(ref.sd > 0)
    fixed = reference(seqs, phase, n_components=3)
    assert fixed.gmm.n_components == 3 and fixed.bic.size == 0


# ---------------------------------------------------------------------- curvature
@pytest.mark.parametrize(
    ("spec", "expected", "category"),
    [
        ("primitive:sphere:0.03", 1.0, 1),
        ("primitive:cylinder:0.02,0.15", 0.5, 3),
        ("primitive:box:0.05,0.05,0.05", 0.0, 2),
    ],
)
def test_curvature_of_a_sphere_a_cylinder_and_a_cube(spec, expected, category):
    obj = load(spec)
    f = shape_features(obj.mesh, obj.descriptor)
    assert f.curvature == pytest.approx(expected, abs=0.06)
    assert f.category == category
    assert f.a >= f.b >= f.h > 0 and f.vector.shape == (6,)
