"""Grasp-type classification (seed 001): input checks, the network, votes, synergies,
splits, baselines and the CLI. The physics of the control is in
test_graspclass_control.py."""

from __future__ import annotations

import numpy as np
import pytest

from handsim.cli import main
from handsim.errors import HandsimError
from handsim.graspclass import data as D
from handsim.graspclass.cnn import (
    GraspTypeClassifier,
    SeedCNN,
    max_pool_2x2_same,
    max_pool_2x2_stride2,
    n_parameters,
)
from handsim.graspclass.jaxcpu import eqx, jax, jnp
from handsim.graspclass.models import MODELS, make_model, predict_trials
from handsim.graspclass.synergies import extract, r_squared
from handsim.motion.synth import TrajectoryGenerator
from handsim.motion.trials import Trial


def _frames(rng, n=300, types=(1, 10, 11)):
    """Three well separated postures (rad) plus 3° noise: any working classifier
    separates them."""
    centres = {t: rng.uniform(0.1, 1.2, 16) for t in types}
    y = rng.choice(types, n)
    x = np.array([centres[t] for t in y]) + rng.normal(0, np.radians(3), (n, 16))
    return x, y


@pytest.fixture(scope="module")
def small_trials():
    return TrajectoryGenerator(n_subjects=6, grasps=[1, 18, 22], seed=3).generate()


@pytest.fixture(scope="module")
def fitted():
    x, y = _frames(np.random.default_rng(0))
    return GraspTypeClassifier(iterations=200, seed=0).fit(x, y), x, y


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "frames, words",
    [
        (np.zeros((4, 15)), "(n, 16)"),
        (np.zeros((4, 20)), "got shape (4, 20)"),
        (np.full((2, 16), np.nan), "finite"),
        (np.full((3, 16), 45.0), "look like degrees"),
        (np.zeros((0, 16)), "at least one frame"),
    ],
)
def test_bad_frames_are_refused_with_a_clear_error(frames, words):
    with pytest.raises(HandsimError, match=None) as err:
        D.check_frames(frames)
    assert words in str(err.value)


def test_one_nan_is_located_and_a_valid_frame_passes():
    a = np.full((3, 16), 0.3)
    assert D.check_frames(a[0]).shape == (1, 16)
    a[2, 5] = np.nan
    with pytest.raises(HandsimError, match=r"frames\[2, 5\] \(index_pip\)"):
        D.check_frames(a)


def test_the_fitted_classifier_refuses_bad_frames(fitted):
    clf, x, _ = fitted
    for bad in (x[:, :15], np.degrees(x), np.where(np.eye(1, 16, 3, dtype=bool), np.nan, x[:1])):
        with pytest.raises(HandsimError):
            clf.predict(bad)
    with pytest.raises(HandsimError, match="not fitted"):
        GraspTypeClassifier().predict(x)


@pytest.mark.parametrize("name", ["logistic", "synergy-mlp"])
def test_baselines_refuse_bad_frames(name):
    x, y = _frames(np.random.default_rng(1), n=120)
    model = make_model(name, seed=0).fit(x, y)
    with pytest.raises(HandsimError, match="degrees"):
        model.predict_proba(np.degrees(x))


def test_bad_hyper_parameters_name_the_parameter():
    x, y = _frames(np.random.default_rng(2), n=50)
    with pytest.raises(HandsimError, match="multiple of eval_every"):
        GraspTypeClassifier(iterations=150, eval_every=100).fit(x, y)
    with pytest.raises(HandsimError, match="dropout"):
        GraspTypeClassifier(dropout=1.0).fit(x, y)
    with pytest.raises(HandsimError, match="at least two grasp types"):
        GraspTypeClassifier(iterations=100).fit(x, np.ones(50))


# ------------------------------------------------------------------ the network
def test_hand_written_pooling_equals_equinox_max_pool():
    h = jax.random.normal(jax.random.PRNGKey(0), (5, 4, 4))
    ref = eqx.nn.MaxPool2d(2, 2)(h)
    np.testing.assert_array_equal(max_pool_2x2_stride2(h), ref)
    h2 = h[:, :2, :2]
    ref2 = eqx.nn.MaxPool2d(2, 1, padding=((0, 1), (0, 1)))(h2)
    np.testing.assert_array_equal(max_pool_2x2_same(h2), ref2)


def test_the_seed_architecture_has_the_seed_layer_sizes():
    model = SeedCNN(3, key=jax.random.PRNGKey(0))
    conv1 = 2 * 2 * 1 * 32 + 32
    conv2 = 2 * 2 * 32 * 64 + 64
    fc1 = (64 * 2 * 2) * 1024 + 1024  # two poolings: 4x4 -> 2x2 -> 2x2
    fc2 = 1024 * 3 + 3
    assert n_parameters(model) == conv1 + conv2 + fc1 + fc2
    assert model(jnp.zeros(16)).shape == (3,)


def test_the_cnn_learns_separable_postures_and_records_its_curve(fitted):
    clf = fitted[0]
    xt, yt = _frames(np.random.default_rng(0), n=300)  # same centres, new noise
    assert np.mean(clf.predict(xt) == yt) > 0.95
    h = clf.history_
    assert list(h.iteration) == [100, 200]
    assert h.train_accuracy[-1] > 0.95 and h.loss[-1] < h.loss[0]
    p = clf.predict_proba(xt[:7])
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-5)


def test_same_seed_same_network_other_seed_another(fitted):
    clf, x, y = fitted
    again = GraspTypeClassifier(iterations=200, seed=0).fit(x, y)
    np.testing.assert_array_equal(again.predict_proba(x[:50]), clf.predict_proba(x[:50]))
    other = GraspTypeClassifier(iterations=200, seed=1).fit(x, y)
    assert not np.array_equal(other.predict_proba(x[:50]), clf.predict_proba(x[:50]))


# ------------------------------------------------------------------ trial votes
class _Fixed:
    """A model whose frame probabilities are the first two angles (for vote maths)."""

    classes_ = np.array([1, 10])

    def predict_proba(self, frames):
        return np.asarray(frames)[:, :2]


def _trial(probs_type10):
    n = len(probs_type10)
    a = np.zeros((n, 16))
    a[:, 1] = probs_type10
    a[:, 0] = 1 - a[:, 1]
    return Trial(1, "F", 1, "x", 1, np.arange(n) / 100.0, a, onset_s=0.0)


def test_soft_vote_averages_the_frame_probabilities_over_the_first_fraction():
    # first half votes type 1 (p10 = 0.2), second half type 10 (p10 = 0.9)
    t = _trial([0.2] * 5 + [0.9] * 5)
    whole = predict_trials(_Fixed(), [t])
    assert whole.predicted[0] == 10 and whole.confidence[0] == pytest.approx(0.55)
    half = predict_trials(_Fixed(), [t], fraction=0.5)
    assert half.predicted[0] == 1 and half.confidence[0] == pytest.approx(0.8)


def test_motion_frames_start_at_the_onset():
    t = Trial(1, "F", 1, "x", 1, np.arange(10) / 100.0, np.zeros((10, 16)), onset_s=0.035)
    assert len(D.motion_frames(t)) == 6  # frames at 0.04 .. 0.09 s
    moving = np.zeros((20, 16))
    moving[12:, 4] = np.radians(20)  # index MCP moves at frame 12, onset unknown
    assert D.movement_onset(Trial(1, "F", 1, "x", 1, np.arange(20) / 100.0, moving)) == 12


# ------------------------------------------------------------------ synergies
def test_synergy_reconstruction_is_exact_with_every_component_and_r2_is_the_seeds():
    rng = np.random.default_rng(4)
    latent = rng.normal(size=(400, 3)) @ rng.normal(size=(3, 16)) * 0.05
    x = 0.5 + latent + rng.normal(0, 0.005, (400, 16))
    fs = D.FrameSet(x, np.repeat([1, 2], 200), np.zeros(400, int), np.zeros(400, int))
    a = extract(fs)
    assert a.ratio.sum() == pytest.approx(1.0)
    assert a.first3 > 0.99 and a.n_95 <= 3
    np.testing.assert_allclose(a.project(x, 16), x, atol=1e-10)
    assert np.all(a.r2_joint[2] > 0.95) and np.all(np.diff(a.r2_joint.mean(axis=1)) >= -1e-12)
    assert a.r2_type.shape == (2, 5, 16)
    q_rec = x + 0.01
    manual = 1 - ((x - q_rec) ** 2).sum(0) / ((x - x.mean(0)) ** 2).sum(0)
    np.testing.assert_allclose(r_squared(x, q_rec), manual)


# ------------------------------------------------------------------ splits, problems
def test_subject_disjoint_split_keeps_test_subjects_out_of_training(small_trials):
    test = D.split_trials(small_trials, "subject-disjoint")
    train_subjects = {t.subject for t, m in zip(small_trials, test, strict=True) if not m}
    test_subjects = {t.subject for t, m in zip(small_trials, test, strict=True) if m}
    assert test_subjects == {3, 6} and not (train_subjects & test_subjects)
    pooled = D.split_trials(small_trials, "pooled", seed=0)
    assert pooled.sum() == round(len(small_trials) / 3)
    np.testing.assert_array_equal(pooled, D.split_trials(small_trials, "pooled", seed=0))
    with pytest.raises(HandsimError, match="split must be one of"):
        D.split_trials(small_trials, "random")


def test_problems_and_datasets_parse_or_say_why():
    assert list(D.problems("seed")) == ["group 1", "group 2", "group 3"]
    assert D.problems("all")[D.ALL_TYPES] == tuple(range(1, 34))
    with pytest.raises(HandsimError, match="groups must be"):
        D.problems("four")
    with pytest.raises(HandsimError, match="built-in name"):
        D.load_dataset("no-such-dataset")


@pytest.mark.parametrize("name", [m for m in MODELS if m != "cnn"])
def test_every_baseline_learns_the_separable_postures(name):
    x, y = _frames(np.random.default_rng(5), n=400)
    model = make_model(name, seed=0).fit(x[:300], y[:300])
    assert np.mean(model.predict(x[300:]) == y[300:]) > 0.9


def test_cli_errors_are_one_line_and_exit_2(capsys):
    assert main(["graspclass", "evaluate", "synthetic", "--groups", "x", "--out", "/tmp/x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "groups must be" in err[0]
    assert main(["graspclass", "evaluate", "synthetic", "--models", "svm", "--out", "/tmp/x"]) == 2
    assert "--models must be" in capsys.readouterr().err


@pytest.mark.slow
def test_evaluate_writes_every_table_and_plot(tmp_path, capsys):
    code = main(
        ["graspclass", "evaluate", "synthetic", "--subjects", "6", "--iterations", "100",
         "--models", "cnn,logistic", "--out", str(tmp_path)]
    )  # fmt: skip
    assert code == 0
    names = {p.name for p in tmp_path.iterdir()}
    for f in ("summary.csv", "summary.md", "curves.csv", "curves.png", "confusion.csv",
              "phase.csv", "synergy_variance.csv", "synergy_r2_joint.csv",
              "synergy_r2_type.csv", "synergy_r2.png", "manifest.json",
              "confusion_group1_pooled.png", "confusion_group3_subject-disjoint.png"):  # fmt: skip
        assert f in names, f
    rows = (tmp_path / "summary.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 3 * 2 * 2  # header + groups x splits x models
    assert "CNN frames" in capsys.readouterr().out
