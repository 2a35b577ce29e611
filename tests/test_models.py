"""Every model folder under urdf/ is complete and simulates sanely (Menagerie-style)."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from handsim.assets import asset_dir
from handsim.hand import load_hand

REQUIRED = ("README.md", "LICENSE", "CHANGELOG.md", "poses.toml", "thumbnail.png")


def model_folders():
    root = asset_dir("urdf")
    return sorted(d for d in root.iterdir() if d.is_dir() and not d.name.startswith("_"))


def test_the_models_are_the_generators():
    """Every model folder is written by `python -m handsim.urdf_build` and vice versa."""
    from handsim import urdf_build

    assert [d.name for d in model_folders()] == sorted(urdf_build.MODELS) == ["hand15", "hand15a"]


@pytest.mark.parametrize("folder", model_folders(), ids=lambda d: d.name)
def test_model_folder_has_required_files(folder):
    missing = [f for f in (*REQUIRED, f"{folder.name}.urdf") if not (folder / f).is_file()]
    assert not missing, f"{folder.name} lacks {missing}"
    readme = (folder / "README.md").read_text()
    for word in ("provenance", "scale", "limits", "licen"):
        assert word in readme.lower(), f"{folder.name}/README.md does not mention {word!r}"


@pytest.mark.parametrize("folder", model_folders(), ids=lambda d: d.name)
def test_model_smoke_in_pybullet(folder):
    """Step 0.1 s with seeded position-control noise: no NaN, limits held, and no
    self-contact at the open pose."""
    from handsim.bullet import load_hand_body

    hand = load_hand(folder.name)
    rng = np.random.default_rng(0)
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        bh = load_hand_body(hand, client, q=hand.pose("open"), fixed_base=True)
        p.performCollisionDetection(physicsClientId=client)
        self_contacts = p.getContactPoints(bh.body, bh.body, physicsClientId=client)
        assert self_contacts == () or len(self_contacts) == 0
        names = hand.all_joint_names
        idx = [bh.joint_index[n] for n in names]
        lower, upper = hand.tree.lower, hand.tree.upper
        target = hand.expand(hand.pose("open"))
        for step in range(24):  # 0.1 s at 240 Hz
            if step % 6 == 0:
                noise = rng.normal(scale=0.1, size=len(names))
                target = np.clip(hand.expand(hand.pose("open")) + noise, lower, upper)
            p.setJointMotorControlArray(
                bh.body,
                idx,
                p.POSITION_CONTROL,
                targetPositions=target.tolist(),
                forces=[0.5] * len(idx),
                physicsClientId=client,
            )
            p.stepSimulation(physicsClientId=client)
        states = p.getJointStates(bh.body, idx, physicsClientId=client)
        q = np.array([s[0] for s in states])
        assert np.all(np.isfinite(q))
        assert np.all(q >= lower - 0.02) and np.all(q <= upper + 0.02)
    finally:
        p.disconnect(client)
