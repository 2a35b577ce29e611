"""PyBullet helpers: a body from a GraspObject's decomposition, and an off-screen render.

Every call takes the ``physics_client`` explicitly (no module-level client).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from handsim.objects.core import GraspObject


def create_body(
    obj: GraspObject,
    physics_client: int,
    position: tuple[float, float, float] = (0.0, 0.0, 0.0),
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
    rgba: tuple[float, float, float, float] = (0.8, 0.6, 0.3, 1.0),
) -> int:
    """A rigid body with the object's convex decomposition, mass, inertia and friction.

    The body frame is the object frame (origin at the centre of mass); the inertial
    frame is rotated onto the principal axes. Returns the body id.
    """
    import pybullet as p

    path = str(obj.decomposition_path)
    col = p.createCollisionShape(p.GEOM_MESH, fileName=path, physicsClientId=physics_client)
    vis = p.createVisualShape(
        p.GEOM_MESH, fileName=path, rgbaColor=rgba, physicsClientId=physics_client
    )
    moments, axes = obj.principal_inertia
    quat = Rotation.from_matrix(axes).as_quat()  # x, y, z, w
    body = p.createMultiBody(
        baseMass=obj.mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=position,
        baseOrientation=orientation,
        baseInertialFramePosition=[0.0, 0.0, 0.0],
        baseInertialFrameOrientation=quat.tolist(),
        physicsClientId=physics_client,
    )
    p.changeDynamics(
        body,
        -1,
        lateralFriction=obj.friction,
        localInertiaDiagonal=moments.tolist(),
        collisionMargin=COLLISION_MARGIN,
        physicsClientId=physics_client,
    )
    return body


#: Collision margin of object bodies (m); Bullet's default would float objects ~1 mm.
COLLISION_MARGIN = 0.0


def rest_pose(obj: GraspObject) -> np.ndarray:
    """4x4 pose resting the object on the plane z = 0: the stable pose of its convex
    hull with the largest support polygon (the most robust one)."""
    import trimesh
    from scipy.spatial import ConvexHull

    hull = obj.mesh.convex_hull
    poses, _ = trimesh.poses.compute_stable_poses(hull, center_mass=np.zeros(3))
    best, best_area = poses[0], -1.0
    for pose in poses:
        v = trimesh.transform_points(hull.vertices, pose)
        foot = v[v[:, 2] < v[:, 2].min() + 1e-6, :2]
        try:
            area = ConvexHull(foot).volume if len(foot) >= 3 else 0.0
        except Exception:  # collinear support points
            area = 0.0
        if area > best_area:
            best, best_area = pose, area
    return np.asarray(best)


def render_png(obj: GraspObject, out: Path, size: tuple[int, int] = (480, 360)) -> Path:
    """Off-screen render (PyBullet DIRECT, TinyRenderer) of ``obj`` saved as PNG."""
    import pybullet as p
    from PIL import Image

    cid = p.connect(p.DIRECT)
    try:
        create_body(obj, cid)
        r = obj.characteristic_length
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[0, 0, 0],
            distance=3.2 * r,
            yaw=35,
            pitch=-25,
            roll=0,
            upAxisIndex=2,
            physicsClientId=cid,
        )
        proj = p.computeProjectionMatrixFOV(
            fov=45, aspect=size[0] / size[1], nearVal=0.01 * r, farVal=20 * r, physicsClientId=cid
        )
        _, _, rgba, _, _ = p.getCameraImage(
            size[0], size[1], view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid
        )
    finally:
        p.disconnect(cid)
    img = np.asarray(rgba, dtype=np.uint8).reshape(size[1], size[0], 4)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img[:, :, :3]).save(out)
    return out
