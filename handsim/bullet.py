"""Loading the hand into a PyBullet client, and off-screen rendering.

Every function takes the client id explicitly (``client``) and passes it as
``physicsClientId``; there is no module-level client.

PyBullet ignores ``<mimic>``: :func:`set_hand_posture` writes the coupled DIP angles
itself, and the simulator (handsim.sim) re-targets each DIP from its measured PIP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from handsim.hand import Hand
from handsim.quiet import quiet_stdout
from handsim.rotations import matrix_to_quat_xyzw


@dataclass(frozen=True)
class BulletHand:
    """A hand loaded in a client: body id and the PyBullet index of each joint/link."""

    client: int
    body: int
    joint_index: dict[str, int]  # revolute joint name -> PyBullet joint index
    link_index: dict[str, int]  # link name -> PyBullet link index (-1 = palm/base)


def load_hand_body(
    hand: Hand,
    client: int,
    world_from_palm: np.ndarray | None = None,
    q: np.ndarray | None = None,
    fixed_base: bool = False,
    self_collision: bool = True,
    merge_fixed_links: bool = False,
) -> BulletHand:
    """Load ``hand`` into ``client`` at ``world_from_palm`` with posture ``q`` (15,).

    ``merge_fixed_links`` folds the massless keypoint and fingertip frames into their
    parents (fewer bodies for the solver; those frames then have no link index).
    """
    t = np.eye(4) if world_from_palm is None else np.asarray(world_from_palm, dtype=float)
    flags = p.URDF_USE_INERTIA_FROM_FILE
    if merge_fixed_links:
        flags |= p.URDF_MERGE_FIXED_LINKS
    if self_collision:
        flags |= p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
    with quiet_stdout(merge_fixed_links):
        body = p.loadURDF(
            str(hand.urdf_path),
            basePosition=t[:3, 3].tolist(),
            baseOrientation=matrix_to_quat_xyzw(t[:3, :3]).tolist(),
            useFixedBase=fixed_base,
            flags=flags,
            physicsClientId=client,
        )
    joint_index: dict[str, int] = {}
    link_index: dict[str, int] = {p.getBodyInfo(body, physicsClientId=client)[0].decode(): -1}
    for i in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, i, physicsClientId=client)
        link_index[info[12].decode()] = i
        if info[2] == p.JOINT_REVOLUTE:
            joint_index[info[1].decode()] = i
    if self_collision:
        for a, b in hand.collision_exclusions:
            p.setCollisionFilterPair(
                body, body, link_index[a], link_index[b], 0, physicsClientId=client
            )
    bh = BulletHand(client, body, joint_index, link_index)
    set_hand_posture(hand, bh, hand.pose("mean") if q is None else q)
    return bh


def set_hand_posture(hand: Hand, bh: BulletHand, q: np.ndarray) -> None:
    """Reset every joint to ``q`` (15,), coupled DIPs included (teleport, no dynamics)."""
    q_all = hand.expand(hand.check_q(q)[0])
    for name, value in zip(hand.all_joint_names, q_all, strict=True):
        p.resetJointState(
            bh.body, bh.joint_index[name], float(value), 0.0, physicsClientId=bh.client
        )


def look_at_view(target, distance: float, yaw: float, pitch: float) -> list[float]:
    """View matrix of a camera orbiting ``target`` (degrees for yaw and pitch)."""
    return p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=list(map(float, target)),
        distance=float(distance),
        yaw=float(yaw),
        pitch=float(pitch),
        roll=0.0,
        upAxisIndex=2,
    )


def render_rgb(
    client: int,
    target,
    distance: float,
    size: tuple[int, int] = (640, 480),
    yaw: float = 45.0,
    pitch: float = -30.0,
    fov: float = 50.0,
) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 with TinyRenderer (CPU, works without a display)."""
    width, height = size
    view = look_at_view(target, distance, yaw, pitch)
    proj = p.computeProjectionMatrixFOV(fov=fov, aspect=width / height, nearVal=0.01, farVal=10.0)
    _, _, rgba, _, _ = p.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=p.ER_TINY_RENDERER,
        lightDirection=[0.4, -0.6, 1.0],
        shadow=0,
        physicsClientId=client,
    )
    img = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))
    return img[:, :, :3].copy()
