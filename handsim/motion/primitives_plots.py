"""Pictures of seed 003's analysis: the variance curve, each primitive's effect on the
hand (rendered at ±2σ, the seed's Fig. 5), a task's GMR reference with its variance
band and mixture components (Fig. 8A), and held-out GP predictions against the
truth. Plain arrays in, PNG files out (matplotlib's Agg backend, PyBullet's
TinyRenderer for the hand)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from handsim.hand import Hand
from handsim.motion.gmr import Reference
from handsim.motion.primitives import SEED_VARIANCE, Primitives
from handsim.render import render_hand, save_png

#: The one view of the ±2σ pictures (yaw, pitch in degrees): palm side, from above.
POSTURE_VIEW = ((180.0, 50.0),)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def variance_curve(
    pooled: Primitives, per_subject: Mapping[int, Primitives], path: str | Path, title: str = ""
) -> Path:
    """Cumulative explained variance vs. components: pooled (thick), each subject
    (thin), the seed's 87 % and k = 4."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    n = np.arange(1, pooled.variance_ratio.size + 1)
    for p in per_subject.values():
        ax.plot(n, 100 * np.cumsum(p.variance_ratio), color="0.7", lw=0.8)
    ax.plot(n, 100 * np.cumsum(pooled.variance_ratio), "o-", color="C0", lw=2, label="pooled")
    ax.axhline(100 * SEED_VARIANCE, color="C3", ls="--", lw=1, label="87 % (seed)")
    ax.axvline(4, color="C2", ls=":", lw=1, label="k = 4 (seed)")
    ax.set_xlabel("principal components")
    ax.set_ylabel("explained variance (%)")
    ax.set_ylim(0, 100)
    ax.set_xticks(n)
    ax.set_title(title or f"hand primitives ({len(per_subject)} subjects in grey)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def primitive_postures(
    hand: Hand, prims: Primitives, path: str | Path, size: tuple[int, int] = (220, 180)
) -> Path:
    """A grid of rendered hands: one row per primitive, columns −2σ, the mean posture,
    +2σ along it (σ its input's standard deviation over the fitted postures)."""
    from PIL import Image, ImageDraw

    sd = prims.sd
    cells = []
    for i in range(prims.k):
        row = []
        for factor in (-2.0, 0.0, 2.0):
            w = np.zeros(prims.k)
            w[i] = factor * sd[i]
            row.append(render_hand(hand, prims.to_joints(w), size, POSTURE_VIEW))
        cells.append(np.hstack(row))
    grid = np.vstack(cells)
    label_w = 70
    img = Image.new("RGB", (grid.shape[1] + label_w, grid.shape[0] + 24), "white")
    img.paste(Image.fromarray(grid), (label_w, 24))
    draw = ImageDraw.Draw(img)
    for j, text in enumerate(("-2 sd", "mean", "+2 sd")):
        draw.text((label_w + j * size[0] + size[0] // 2 - 15, 6), text, fill="black")
    for i in range(prims.k):
        share = 100 * prims.variance_ratio[i]
        draw.text(
            (6, 24 + i * size[1] + size[1] // 2 - 10), f"P{i + 1}\n{share:.0f} %", fill="black"
        )
    return save_png(np.asarray(img), path)


def reference_band(
    ref: Reference,
    sequences: np.ndarray,
    path: str | Path,
    title: str = "",
    sd_scale: float = 2.0,
) -> Path:
    """Fig. 8A: per synergy input, the subjects' movements (grey), the GMR mean, its
    ±2σ band and the mixture's components (2σ ellipses in the (φ, w) plane)."""
    from matplotlib.patches import Ellipse

    plt = _pyplot()
    k = ref.mean.shape[1]
    fig, axes = plt.subplots(1, k, figsize=(3.2 * k, 3.0), squeeze=False)
    sd = ref.sd
    for j, ax in enumerate(axes[0]):
        for s in sequences:
            ax.plot(ref.phase, s[:, j], color="0.75", lw=0.6)
        for n in range(ref.gmm.n_components):
            cov = ref.gmm.covariances[n][np.ix_([0, j + 1], [0, j + 1])]
            vals, vecs = np.linalg.eigh(cov)
            angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
            w, h = 2 * sd_scale * np.sqrt(np.maximum(vals[::-1], 0.0))
            centre = ref.gmm.means[n][[0, j + 1]]
            ax.add_patch(Ellipse(centre, w, h, angle=angle, fc="none", ec="C2", lw=1))
        ax.fill_between(
            ref.phase,
            ref.mean[:, j] - sd_scale * sd[:, j],
            ref.mean[:, j] + sd_scale * sd[:, j],
            color="C0",
            alpha=0.25,
            lw=0,
        )
        ax.plot(ref.phase, ref.mean[:, j], color="C0", lw=2)
        ax.set_xlabel("phase")
        ax.set_title(f"w{j + 1}")
    fig.suptitle(
        title or f"GMR reference ({ref.gmm.n_components} components, band ±{sd_scale:g} sd)"
    )
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def held_out(
    phase: np.ndarray,
    key_phases: np.ndarray,
    cases: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
    path: str | Path,
) -> Path:
    """Held-out objects: their own reference (line) and the GP's prediction at the
    key phases (dots) with its ±2σ band. ``cases``: (label, truth (T, k), mean (P, k),
    sd (P, k))."""
    plt = _pyplot()
    k = cases[0][1].shape[1]
    fig, axes = plt.subplots(len(cases), k, figsize=(3.0 * k, 2.4 * len(cases)), squeeze=False)
    for r, (label, truth, mean, sd) in enumerate(cases):
        for j in range(k):
            ax = axes[r, j]
            ax.plot(phase, truth[:, j], color="k", lw=1.5, label="own reference")
            ax.fill_between(
                key_phases,
                mean[:, j] - 2 * sd[:, j],
                mean[:, j] + 2 * sd[:, j],
                color="C1",
                alpha=0.3,
                lw=0,
            )
            ax.plot(key_phases, mean[:, j], "o", color="C1", ms=3, label="GP ±2 sd")
            ax.set_title(f"{label}: w{j + 1}", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
