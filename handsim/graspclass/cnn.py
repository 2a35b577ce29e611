"""Seed 001's CNN grasp-type classifier (JAX + Equinox + Optax, CPU).

Architecture (seed 001 §3 and its Fig. 2): a frame of the 16 HUST joint angles,
standardised per joint, reshaped row-major to 4 × 4 (the seed's Table 2 column order:
thumb rotation, abduction, MCP, IP; then index MCP, PIP, DIP; middle ...), then

- a 2 × 2 convolution with 32 feature maps ("same" padding: 4 × 4 × 32), ReLU,
  2 × 2 max-pooling with stride 2 (2 × 2 × 32);
- a 2 × 2 convolution with 64 feature maps (2 × 2 × 64), ReLU, 2 × 2 max-pooling with
  stride 1 ("same": 2 × 2 × 64);
- a fully connected layer of 1024 units, ReLU, dropout;
- a fully connected layer to one logit per grasp type, softmax.

The seed's text gives the first pooling's output as 4 × 4 × 32 "with a step size of
2 × 2"; a stride-2 pooling of a 4 × 4 map is 2 × 2, which is what we build.

Training (the seed names no optimiser): softmax cross-entropy, Adam, ``iterations``
mini-batches of ``batch_size`` frames drawn with replacement, a learning rate decayed
by a cosine schedule from ``learning_rate`` to zero, dropout ``dropout`` on the
1024-unit layer; the accuracy is recorded every ``eval_every`` iterations (the seed's
Fig. 3: 2,000 iterations, every 100). Same ``seed``, same network: the initial
weights, the batches and the dropout masks all come from ``jax.random.PRNGKey(seed)``
and XLA runs one thread (:mod:`handsim.graspclass.jaxcpu`).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from handsim.errors import HandsimError
from handsim.graspclass.data import check_frames
from handsim.graspclass.jaxcpu import eqx, jax, jnp, optax


def max_pool_2x2_stride2(h):
    """(C, 2m, 2n) -> (C, m, n): the 2 × 2 max-pooling of stride 2 (no padding)."""
    return jnp.maximum(
        jnp.maximum(h[:, ::2, ::2], h[:, 1::2, ::2]), jnp.maximum(h[:, ::2, 1::2], h[:, 1::2, 1::2])
    )


def max_pool_2x2_same(h):
    """(C, m, n) -> (C, m, n): the 2 × 2 max-pooling of stride 1, "same" padding (the
    window at the last row/column sees −inf beyond the edge, as TensorFlow's)."""
    p = jnp.pad(h, ((0, 0), (0, 1), (0, 1)), constant_values=-jnp.inf)
    return jnp.maximum(
        jnp.maximum(p[:, :-1, :-1], p[:, 1:, :-1]), jnp.maximum(p[:, :-1, 1:], p[:, 1:, 1:])
    )


class SeedCNN(eqx.Module):
    """The network of the module docstring; ``x`` (4, 4) -> logits (n_classes,).

    The max-pooling is written out as elementwise maxima of shifted slices
    (:func:`max_pool_2x2_stride2`, :func:`max_pool_2x2_same`; equal to
    ``eqx.nn.MaxPool2d`` — tested): XLA's reduce_window and its gradient
    (select_and_scatter) took 1.7–1.9 s each to compile and several ms per batch to
    run on this CPU, more than the whole rest of the network.
    """

    conv1: eqx.nn.Conv2d
    conv2: eqx.nn.Conv2d
    fc1: eqx.nn.Linear
    fc2: eqx.nn.Linear
    dropout: eqx.nn.Dropout

    def __init__(self, n_classes: int, features=(32, 64), hidden=1024, dropout=0.5, *, key):
        k1, k2, k3, k4 = jax.random.split(key, 4)
        f1, f2 = features
        self.conv1 = eqx.nn.Conv2d(1, f1, 2, padding="SAME", key=k1)
        self.conv2 = eqx.nn.Conv2d(f1, f2, 2, padding="SAME", key=k2)
        self.fc1 = eqx.nn.Linear(f2 * 2 * 2, hidden, key=k3)
        self.fc2 = eqx.nn.Linear(hidden, n_classes, key=k4)
        self.dropout = eqx.nn.Dropout(dropout)

    def __call__(self, x, key=None):
        h = max_pool_2x2_stride2(jax.nn.relu(self.conv1(x.reshape(1, 4, 4))))
        h = max_pool_2x2_same(jax.nn.relu(self.conv2(h)))
        h = jax.nn.relu(self.fc1(h.reshape(-1)))
        h = self.dropout(h, key=key, inference=key is None)
        return self.fc2(h)


def n_parameters(model) -> int:
    leaves = jax.tree_util.tree_leaves(eqx.filter(model, eqx.is_array))
    return int(sum(leaf.size for leaf in leaves))


@dataclass(frozen=True)
class History:
    """Accuracy during training, every ``eval_every`` iterations (the seed's Fig. 3).

    iteration : (m,); loss : (m,) mean training loss over the last ``eval_every``
    batches; train_accuracy, test_accuracy : (m,) fractions (test NaN without a test
    set); train_s : seconds spent training (evaluation excluded).
    """

    iteration: np.ndarray
    loss: np.ndarray
    train_accuracy: np.ndarray
    test_accuracy: np.ndarray
    train_s: float


def _loss(model, x, y, key):
    keys = jax.random.split(key, x.shape[0])
    logits = jax.vmap(model)(x, keys)
    return optax.softmax_cross_entropy_with_integer_labels(logits, y).mean()


@functools.lru_cache(maxsize=8)
def _chunk_fn(learning_rate: float, iterations: int, n_steps: int, batch_size: int):
    """(optimiser, run): Adam on a cosine schedule, and a jitted run of ``n_steps`` of
    its steps (lax.scan): (model, state, key, x, y) -> (model, state, mean loss).
    Cached, so that fits with the same schedule and shapes reuse XLA's compilation."""
    optimiser = optax.adam(optax.cosine_decay_schedule(learning_rate, iterations))

    @eqx.filter_jit
    def run(model, opt_state, key, x, y):
        params, static = eqx.partition(model, eqx.is_array)

        def step(carry, k):
            params, opt_state = carry
            kb, kd = jax.random.split(k)
            idx = jax.random.randint(kb, (batch_size,), 0, x.shape[0])
            m = eqx.combine(params, static)
            loss, grads = eqx.filter_value_and_grad(_loss)(m, x[idx], y[idx], kd)
            updates, opt_state = optimiser.update(grads, opt_state, params)
            params = eqx.apply_updates(params, updates)
            return (params, opt_state), loss

        keys = jax.random.split(key, n_steps)
        (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), keys)
        return eqx.combine(params, static), opt_state, losses.mean()

    return optimiser, run


@eqx.filter_jit
def _logits(model, x):
    return jax.vmap(model)(x)


class GraspTypeClassifier:
    """Seed 001's CNN as an estimator (see the module docstring).

    Parameters
    ----------
    iterations, batch_size, learning_rate, dropout : the training schedule.
    features, hidden : feature maps of the two convolutions; units of the dense layer.
    eval_every : iterations between two accuracy records (:attr:`history_`).
    seed : all randomness (weights, batches, dropout).

    After :meth:`fit`: ``classes_`` (Feix numbers), ``history_`` (:class:`History`),
    ``mean_``, ``scale_`` (the per-joint standardisation, rad).
    """

    def __init__(
        self,
        *,
        iterations: int = 2000,
        batch_size: int = 64,
        learning_rate: float = 2e-3,
        dropout: float = 0.5,
        features: tuple[int, int] = (32, 64),
        hidden: int = 1024,
        eval_every: int = 100,
        seed: int = 0,
    ):
        self.iterations = iterations
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.dropout = dropout
        self.features = features
        self.hidden = hidden
        self.eval_every = eval_every
        self.seed = seed

    def get_params(self) -> dict:
        return {
            "iterations": self.iterations,
            "batch_size": self.batch_size,
            "learning_rate": self.learning_rate,
            "dropout": self.dropout,
            "features": tuple(self.features),
            "hidden": self.hidden,
            "eval_every": self.eval_every,
            "seed": self.seed,
        }

    def _check_params(self) -> None:
        for name in ("iterations", "batch_size", "eval_every", "hidden"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 1:
                raise HandsimError(f"{name} must be an integer >= 1, got {v!r}")
        if self.iterations % self.eval_every:
            raise HandsimError(
                f"iterations ({self.iterations}) must be a multiple of eval_every "
                f"({self.eval_every})"
            )
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise HandsimError(f"learning_rate must be > 0, got {self.learning_rate!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise HandsimError(f"dropout must be within [0, 1), got {self.dropout!r}")
        if len(self.features) != 2 or min(self.features) < 1:
            raise HandsimError(f"features must be two counts >= 1, got {self.features!r}")

    def fit(self, frames, labels, test_frames=None, test_labels=None) -> GraspTypeClassifier:
        """Train on ``frames`` (n, 16) rad with ``labels`` (n,) Feix numbers; the
        optional test set only feeds :attr:`history_` (nothing is selected on it)."""
        self._check_params()
        x = check_frames(frames)
        y = np.asarray(labels)
        if y.shape != (x.shape[0],):
            raise HandsimError(f"labels must be ({x.shape[0]},), got shape {y.shape}")
        self.classes_ = np.unique(y)
        if self.classes_.size < 2:
            raise HandsimError(f"labels must hold at least two grasp types, got {self.classes_}")
        self.mean_ = x.mean(axis=0)
        self.scale_ = np.maximum(x.std(axis=0), 1e-6)
        xs = jnp.asarray(self._standardise(x))
        yi = jnp.asarray(np.searchsorted(self.classes_, y))
        test = None
        if test_frames is not None:
            xt, yt = check_frames(test_frames, "test_frames"), np.asarray(test_labels)
            known = np.isin(yt, self.classes_)
            test = (
                jnp.asarray(self._standardise(xt[known])),
                np.searchsorted(self.classes_, yt[known]),
            )
        key = jax.random.PRNGKey(self.seed)
        key, k_init = jax.random.split(key)
        model = SeedCNN(self.classes_.size, self.features, self.hidden, self.dropout, key=k_init)
        optimiser, run = _chunk_fn(
            float(self.learning_rate),
            int(self.iterations),
            int(self.eval_every),
            int(self.batch_size),
        )
        opt_state = optimiser.init(eqx.filter(model, eqx.is_array))
        monitor = np.random.default_rng(self.seed).choice(len(y), min(len(y), 4000), replace=False)
        rows, train_s = [], 0.0
        for it in range(self.eval_every, self.iterations + 1, self.eval_every):
            key, k = jax.random.split(key)
            t0 = time.perf_counter()
            model, opt_state, loss = run(model, opt_state, k, xs, yi)
            loss = float(loss)  # waits for the chunk
            train_s += time.perf_counter() - t0
            acc = float(np.mean(self._argmax(model, xs[monitor]) == np.asarray(yi)[monitor]))
            acc_t = (
                np.nan if test is None else float(np.mean(self._argmax(model, test[0]) == test[1]))
            )
            rows.append((it, loss, acc, acc_t))
        self.model_ = model
        r = np.array(rows, dtype=float)
        self.history_ = History(r[:, 0].astype(int), r[:, 1], r[:, 2], r[:, 3], train_s)
        return self

    def _standardise(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.mean_) / self.scale_).astype(np.float32)

    @staticmethod
    def _argmax(model, xs) -> np.ndarray:
        return np.asarray(jnp.argmax(_batched_logits(model, xs), axis=1))

    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise HandsimError("the classifier is not fitted yet: call fit(frames, labels)")

    def predict_proba(self, frames) -> np.ndarray:
        """(n, n_classes) softmax probabilities, columns in :attr:`classes_` order."""
        self._check_fitted()
        x = jnp.asarray(self._standardise(check_frames(frames)))
        return np.asarray(jax.nn.softmax(_batched_logits(self.model_, x), axis=1), dtype=float)

    def predict(self, frames) -> np.ndarray:
        """(n,) Feix numbers."""
        proba = self.predict_proba(frames)
        return self.classes_[np.argmax(proba, axis=1)]


#: Inference batches are padded to these sizes so that XLA compiles a few shapes only.
_BUCKETS = (1, 8, 64, 512, 4096)


def _batched_logits(model, xs):
    n = xs.shape[0]
    out = []
    for start in range(0, n, _BUCKETS[-1]):
        part = xs[start : start + _BUCKETS[-1]]
        m = part.shape[0]
        size = next(b for b in _BUCKETS if b >= m)
        if size != m:
            part = jnp.concatenate([part, jnp.zeros((size - m, part.shape[1]), part.dtype)])
        out.append(_logits(model, part)[:m])
    return jnp.concatenate(out) if len(out) > 1 else out[0]
