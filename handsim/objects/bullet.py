"""PyBullet and GraspObjects: the one body builder, a rest pose, an off-screen render.

Every call takes the PyBullet client explicitly (no module-level client).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from handsim.errors import HandsimError
from handsim.objects.core import GraspObject
from handsim.rotations import matrix_to_quat_xyzw

#: Colour of simulated objects (RGBA): a saturated blue the skin-coloured hand never has.
OBJECT_RGBA = (0.15, 0.35, 0.85, 1.0)

#: Collision margin (m) of object shapes. Bullet's default for a convex mesh is 1 mm:
#: the body then collides 1 mm outside the mesh the planners and the analysis use
#: (measured with a probe sphere against the tomato soup can), so a grasp planned to
#: touch started 1 mm inside the object and penetration recovery pushed it away. Zero
#: makes PyBullet's surface the mesh's surface.
OBJECT_COLLISION_MARGIN = 0.0


def create_body(
    obj: GraspObject,
    client: int,
    world_from_object: np.ndarray | None = None,
    rgba: tuple[float, float, float, float] = OBJECT_RGBA,
) -> int:
    """Create ``obj`` as a dynamic body at ``world_from_object`` (default: the origin);
    returns the body id. PyBullet's own sphere, box or cylinder for a primitive, else
    the convex decomposition. The body frame is the object frame (origin at the centre
    of mass); mass and principal inertia are set explicitly, never left to PyBullet's
    mesh estimate. Friction is the caller's (``World.add_object``).
    """
    mass = float(obj.mass)
    if not (np.isfinite(mass) and mass > 0):
        raise HandsimError(f"object mass must be > 0 kg, got {mass!r}")
    inertia = np.asarray(obj.inertia, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(inertia)):
        raise HandsimError("object inertia must be finite")
    eigvals, eigvecs = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if eigvals.min() <= 0:
        raise HandsimError(f"object inertia must be positive definite, eigenvalues {eigvals}")
    if np.linalg.det(eigvecs) < 0:
        eigvecs[:, 0] *= -1
    com = np.asarray(getattr(obj, "center_mass", np.zeros(3)), dtype=float).reshape(3)

    shape = _shape_args(obj)
    col = p.createCollisionShape(**shape, physicsClientId=client)
    vis = p.createVisualShape(**_visual_args(shape), rgbaColor=rgba, physicsClientId=client)
    if col < 0:
        raise HandsimError(f"PyBullet could not create a collision shape for {obj.spec}")
    t = np.eye(4) if world_from_object is None else np.asarray(world_from_object, dtype=float)
    body = p.createMultiBody(
        baseMass=mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=t[:3, 3].tolist(),
        baseOrientation=matrix_to_quat_xyzw(t[:3, :3]).tolist(),
        baseInertialFramePosition=com.tolist(),
        baseInertialFrameOrientation=matrix_to_quat_xyzw(eigvecs).tolist(),
        physicsClientId=client,
    )
    p.changeDynamics(
        body,
        -1,
        mass=mass,
        localInertiaDiagonal=eigvals.tolist(),
        physicsClientId=client,
    )
    if obj.primitive is None or obj.primitive[0] != "sphere":  # a sphere's margin is its radius
        p.changeDynamics(body, -1, collisionMargin=OBJECT_COLLISION_MARGIN, physicsClientId=client)
    return body


def _shape_args(obj: GraspObject) -> dict:
    """createCollisionShape/createVisualShape arguments of ``obj``'s geometry."""
    if obj.primitive is None:
        return {"shapeType": p.GEOM_MESH, "fileName": str(obj.decomposition_path)}
    kind, dims = obj.primitive
    if kind == "sphere":
        return {"shapeType": p.GEOM_SPHERE, "radius": dims[0]}
    if kind == "box":
        return {"shapeType": p.GEOM_BOX, "halfExtents": [0.5 * d for d in dims]}
    return {"shapeType": p.GEOM_CYLINDER, "radius": dims[0], "height": dims[1]}


def _visual_args(shape: dict) -> dict:
    """createVisualShape names a cylinder's height ``length`` (createCollisionShape:
    ``height``); passing ``height`` raised a TypeError for every cylinder primitive."""
    if "height" not in shape:
        return shape
    out = dict(shape)
    out["length"] = out.pop("height")
    return out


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
