"""Off-screen pictures of the hand (PyBullet TinyRenderer; no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from handsim.bullet import load_hand_body, render_rgb
from handsim.hand import Hand

#: Default views (yaw, pitch) in degrees: palm side, thumb side, finger tips.
HAND_VIEWS = ((180.0, 50.0), (-60.0, 20.0), (-120.0, -30.0))


def render_hand(
    hand: Hand,
    q: np.ndarray,
    size: tuple[int, int] = (480, 360),
    views: tuple[tuple[float, float], ...] = HAND_VIEWS,
) -> np.ndarray:
    """Render the hand at posture ``q`` (15,) from several views side by side.

    Returns an RGB image (H, W * len(views), 3) uint8. The camera is framed on the
    hand's link origins.
    """
    width, height = size
    if not (16 <= width <= 1280 and 16 <= height <= 960):
        raise ValueError(f"size must be within 16x16..1280x960, got {width}x{height}")
    client = p.connect(p.DIRECT)
    try:
        load_hand_body(hand, client, q=q, fixed_base=True)
        pts = hand.link_poses(q)[:, :3, 3]
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        radius = float(np.linalg.norm(pts - centre, axis=1).max()) + 0.02
        images = [
            render_rgb(client, centre, 2.4 * radius, size, yaw=yaw, pitch=pitch)
            for yaw, pitch in views
        ]
    finally:
        p.disconnect(client)
    return np.hstack(images)


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB uint8 image as PNG, creating the folder."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path
