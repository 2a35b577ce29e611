"""Hand primitives of seed 003 (Liu, Jiang, Fan and Dai 2021, "Learning Grasp
Configuration Through Object-Specific Hand Primitives"): grasp movements as
trajectories of a few synergy inputs.

The seed's preprocessing (its "Dimension Reduction" and "Gaussian Mixture Regression"
sections), step by step:

1. a second-order two-way low-pass Butterworth filter at 5 Hz on the joint angles
   (:func:`lowpass`);
2. each joint normalised to [0, 1] by its calibration range (the seed's glove
   calibration; for hand15 subjects the joint limits, :func:`normalise`);
3. the part before the movement starts and after the grasp is formed is removed and
   the rest resampled to 100 frames (:func:`segment`; synthetic trials know their
   onset and end, recorded ones are cut where the joint speed passes 5 % of its peak);
4. PCA of all postures (the 15 hand15 coordinates: the seed's 19 glove angles less the
   four DIPs), k components by explained variance, the seed's k = 4 for 87 %
   (:func:`fit_primitives`, scikit-learn's PCA).

Each posture is then q = q̄ + S w (:attr:`Primitives.basis`): S holds the k primitives
(scaled back to radians) and w the synergy inputs, so a movement is a trajectory w(φ)
over the movement phase φ in [0, 1].

Trajectories come from the synthetic generator in hand15 coordinates
(:func:`from_motions`: finger abduction included, which the HUST layout does not
measure, plus seed 000's ±5° uniform glove noise) or from any HUST-layout
:class:`~handsim.motion.trials.Trial` (:func:`from_trials`: abduction filled with q̄).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, filtfilt
from sklearn.decomposition import PCA

from handsim.errors import HandsimError
from handsim.hand import load_hand
from handsim.motion.synth import Motion
from handsim.motion.trials import Trial, to_hand15
from handsim.synergy import SynergyBasis

#: Butterworth low-pass of the seed: second order, two-way (filtfilt), 5 Hz.
FILTER_ORDER = 2
FILTER_HZ = 5.0
#: Frames per resampled movement (the seed's 100).
N_FRAMES = 100
#: Variance the seed's four primitives explain; the default rule for k.
SEED_VARIANCE = 0.87
#: A recorded movement starts and ends where the joint speed passes this share of
#: its peak (used only when a trial does not carry its onset and end).
SPEED_SHARE = 0.05


@dataclass(frozen=True)
class TrajectorySet:
    """Movements cut to their onset..end and resampled to F frames.

    subject, grasp_id, repetition : (N,) int; object : (N,) str.
    q : (N, F, 15) hand15 postures (rad), ``Hand.joint_names`` order.
    """

    subject: np.ndarray
    grasp_id: np.ndarray
    object: np.ndarray
    repetition: np.ndarray
    q: np.ndarray

    def __post_init__(self) -> None:
        q = np.asarray(self.q, float)
        if q.ndim != 3 or q.shape[2] != 15 or q.shape[1] < 2:
            raise HandsimError(f"q must be (N, F, 15) with F >= 2, got {q.shape}")
        for name in ("subject", "grasp_id", "object", "repetition"):
            if len(getattr(self, name)) != q.shape[0]:
                raise HandsimError(f"{name} must have {q.shape[0]} entries")
        object.__setattr__(self, "q", q)

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def phase(self) -> np.ndarray:
        """(F,) movement phase of each frame, 0 at the onset, 1 at the end."""
        return np.linspace(0.0, 1.0, self.q.shape[1])

    def select(self, mask: np.ndarray) -> TrajectorySet:
        m = np.asarray(mask)
        return TrajectorySet(
            self.subject[m], self.grasp_id[m], self.object[m], self.repetition[m], self.q[m]
        )

    def postures(self) -> np.ndarray:
        """(N·F, 15) every frame of every movement."""
        return self.q.reshape(-1, 15)


def lowpass(q: np.ndarray, rate_hz: float, cutoff_hz: float = FILTER_HZ) -> np.ndarray:
    """(T, J) angles through the seed's two-way second-order Butterworth low-pass."""
    if not 0.0 < cutoff_hz < 0.5 * rate_hz:
        raise HandsimError(f"cutoff_hz must be within (0, {0.5 * rate_hz}) Hz, got {cutoff_hz}")
    b, a = butter(FILTER_ORDER, cutoff_hz / (0.5 * rate_hz))
    pad = min(3 * max(len(a), len(b)), q.shape[0] - 1)
    return filtfilt(b, a, q, axis=0, padlen=pad)


def movement_window(
    time: np.ndarray, q: np.ndarray, share: float = SPEED_SHARE
) -> tuple[float, float]:
    """(start, end) times where the joint-space speed of ``q`` (T, J) first and last
    exceeds ``share`` of its peak."""
    speed = np.linalg.norm(np.gradient(q, time, axis=0), axis=1)
    moving = np.flatnonzero(speed >= share * speed.max())
    if speed.max() <= 0 or moving.size < 2:
        raise HandsimError("the trial does not move: no movement onset to cut at")
    return float(time[moving[0]]), float(time[moving[-1]])


def segment(
    time: np.ndarray, q: np.ndarray, start: float, end: float, n_frames: int = N_FRAMES
) -> np.ndarray:
    """(n_frames, J) ``q`` (T, J) between ``start`` and ``end`` (s), linearly resampled."""
    if not (np.isfinite(start) and np.isfinite(end) and end > start):
        raise HandsimError(f"movement window must have end > start, got {start}..{end} s")
    at = np.linspace(start, end, n_frames)
    return np.stack([np.interp(at, time, q[:, j]) for j in range(q.shape[1])], axis=1)


def _stack(rows: list[tuple[int, int, str, int, np.ndarray]]) -> TrajectorySet:
    if not rows:
        raise HandsimError("no movement to build trajectories from")
    return TrajectorySet(
        subject=np.array([r[0] for r in rows], dtype=int),
        grasp_id=np.array([r[1] for r in rows], dtype=int),
        object=np.array([r[2] for r in rows]),
        repetition=np.array([r[3] for r in rows], dtype=int),
        q=np.stack([r[4] for r in rows]),
    )


def from_motions(
    motions: Iterable[Motion],
    rate_hz: float,
    noise_deg: float = 5.0,
    seed: int = 0,
    n_frames: int = N_FRAMES,
) -> TrajectorySet:
    """Trajectories of synthetic movements (hand15 coordinates): each gets uniform
    glove noise U(±noise_deg) per joint and frame (seed 000's, drawn from
    ``default_rng([seed, subject, grasp, object index, repetition, 2])``), the
    low-pass, and is cut at its known onset and end."""
    hand = load_hand("hand15")
    amp = np.radians(noise_deg)
    rows = []
    for m in motions:
        rng = np.random.default_rng([seed, m.subject, m.grasp_id, m.object_index, m.repetition, 2])
        q = m.q + rng.uniform(-amp, amp, size=m.q.shape)
        q = np.clip(lowpass(q, rate_hz), hand.lower, hand.upper)
        rows.append(
            (
                m.subject,
                m.grasp_id,
                m.object,
                m.repetition,
                segment(m.time, q, m.onset_s, m.end_s, n_frames),
            )
        )
    return _stack(rows)


def from_trials(
    trials: Iterable[Trial], abduction: np.ndarray | None = None, n_frames: int = N_FRAMES
) -> TrajectorySet:
    """Trajectories of HUST-layout trials (recorded or synthetic): hand15 coordinates
    by :func:`~handsim.motion.trials.to_hand15` (finger abduction from ``abduction``,
    default q̄), the low-pass at the trial's own rate, cut at the trial's onset and end
    when known, else by :func:`movement_window`."""
    rows = []
    for tr in trials:
        rate = 1.0 / float(np.median(np.diff(tr.time)))
        q = lowpass(to_hand15(tr.angles, abduction), rate)
        if np.isfinite(tr.onset_s) and np.isfinite(tr.end_s):
            start, end = tr.onset_s, tr.end_s
        else:
            start, end = movement_window(tr.time, q)
        rows.append(
            (
                tr.subject,
                tr.grasp_id,
                tr.object,
                tr.repetition,
                segment(tr.time, q, start, end, n_frames),
            )
        )
    return _stack(rows)


# ---------------------------------------------------------------------- primitives
@dataclass(frozen=True)
class Primitives:
    """Hand primitives: PCA of normalised postures.

    lower, upper : (15,) the calibration range each joint is normalised by (rad).
    centre : (15,) mean normalised posture ū.
    components : (k, 15) the primitives in normalised units (orthonormal rows); the
        sign of primitive 1 makes +w1 open the hand (the project's convention: −z1
        closes), every other's largest loading positive.
    variance : (15,) variance of the normalised postures along every principal axis.
    variance_ratio : (15,) its share of the total: the full curve, not only the k kept.
    n_samples : postures fitted.
    """

    lower: np.ndarray
    upper: np.ndarray
    centre: np.ndarray
    components: np.ndarray
    variance: np.ndarray
    variance_ratio: np.ndarray
    n_samples: int

    @property
    def k(self) -> int:
        return self.components.shape[0]

    @property
    def explained(self) -> float:
        """Share of the variance the k primitives explain."""
        return float(self.variance_ratio[: self.k].sum())

    @property
    def sd(self) -> np.ndarray:
        """(k,) standard deviation of each synergy input over the fitted postures."""
        return np.sqrt(self.variance[: self.k])

    @property
    def basis(self) -> SynergyBasis:
        """q = q̄ + S w in radians (q̄ = lower + range·ū, S = range · componentsᵀ),
        clipped to the hand's joint limits."""
        hand = load_hand("hand15")
        span = self.upper - self.lower
        return SynergyBasis(
            self.lower + span * self.centre,
            span[:, None] * self.components.T,
            hand.joint_names,
            hand.lower,
            hand.upper,
            self.variance_ratio[: self.k],
            "primitives",
        )

    def to_inputs(self, q: np.ndarray) -> np.ndarray:
        """Synergy inputs w (..., k) of postures q (..., 15) (rad): the PCA projection."""
        u = (np.asarray(q, float) - self.lower) / (self.upper - self.lower)
        return (u - self.centre) @ self.components.T

    def to_joints(self, w: np.ndarray) -> np.ndarray:
        """Postures (..., 15) (rad) of synergy inputs w (..., k), clipped to the limits."""
        b = self.basis
        q = b.mean + np.asarray(w, float) @ b.S.T
        return np.clip(q, b.lower, b.upper)

    def truncate(self, k: int) -> Primitives:
        if not 1 <= k <= self.components.shape[0]:
            raise HandsimError(f"k must be from 1 to {self.components.shape[0]}, got {k}")
        return Primitives(
            self.lower,
            self.upper,
            self.centre,
            self.components[:k],
            self.variance,
            self.variance_ratio,
            self.n_samples,
        )


def normalise(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Postures (..., 15) mapped to [0, 1] by the calibration range per joint."""
    return (np.asarray(q, float) - lower) / (upper - lower)


def components_for(variance_ratio: np.ndarray, share: float) -> int:
    """The fewest components whose cumulative variance share reaches ``share``."""
    return int(np.searchsorted(np.cumsum(variance_ratio), share - 1e-12) + 1)


def _orient(components: np.ndarray, joint_names: Sequence[str]) -> np.ndarray:
    out = components.copy()
    flex = [i for i, n in enumerate(joint_names) if n.endswith(("_mcp", "_pip"))]
    flex = [i for i in flex if not joint_names[i].startswith("thumb")]
    if out[0, flex].sum() > 0:  # +w1 opens the hand
        out[0] *= -1
    for i in range(1, out.shape[0]):
        if out[i, np.argmax(np.abs(out[i]))] < 0:
            out[i] *= -1
    return out


def fit_primitives(
    q: np.ndarray,
    k: int | None = None,
    share: float = SEED_VARIANCE,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
) -> Primitives:
    """PCA of postures q (N, 15) (rad), normalised by ``lower``/``upper`` (default the
    hand15 joint limits); ``k`` components, or the fewest that explain ``share``."""
    hand = load_hand("hand15")
    q = np.asarray(q, float)
    if q.ndim != 2 or q.shape[1] != 15 or q.shape[0] < 16:
        raise HandsimError(f"postures must be (N, 15) with N >= 16, got {q.shape}")
    lower = hand.lower if lower is None else np.asarray(lower, float)
    upper = hand.upper if upper is None else np.asarray(upper, float)
    pca = PCA(n_components=15, svd_solver="full").fit(normalise(q, lower, upper))
    ratio = pca.explained_variance_ratio_
    if k is None:
        k = components_for(ratio, share)
    if not 1 <= k <= 15:
        raise HandsimError(f"k must be from 1 to 15, got {k}")
    return Primitives(
        lower=lower,
        upper=upper,
        centre=pca.mean_,
        components=_orient(pca.components_[:k], hand.joint_names),
        variance=pca.explained_variance_,
        variance_ratio=ratio,
        n_samples=q.shape[0],
    )


def fit_per_subject(ts: TrajectorySet, k: int = 4) -> dict[int, Primitives]:
    """Subject -> the primitives of that subject's movements alone."""
    return {
        int(s): fit_primitives(ts.select(ts.subject == s).postures(), k)
        for s in np.unique(ts.subject)
    }


def subspace_cosines(a: Primitives, b: Primitives) -> np.ndarray:
    """(k,) cosines of the principal angles between two primitive subspaces (1 = the
    same directions)."""
    return np.linalg.svd(a.components @ b.components.T, compute_uv=False)
