"""Kinematic trees from URDF and batched forward kinematics / Jacobians in numpy.

Pure functions over arrays; :class:`handsim.hand.Hand` wraps them. The URDF reader is
hand-written (xml.etree) because it needs only links, joints, origins, axes, limits,
``<mimic>`` and capsule/box collision shapes; a general URDF library would add a
dependency for no gain.

Conventions: link poses are ``world_from_link`` (..., 4, 4); a joint's child link frame
is its joint frame (URDF), so a revolute joint rotates its child about the child's
``axis``.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handsim.errors import AssetError


@dataclass(frozen=True)
class Shape:
    """A collision shape of a link, in the link frame."""

    link: str
    kind: str  # "capsule" | "box" | "sphere" | "cylinder"
    link_from_shape: np.ndarray  # (4, 4)
    radius: float = 0.0  # m (capsule, sphere, cylinder)
    length: float = 0.0  # m, along the shape's z axis (capsule: cylinder part only)
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m (box)


@dataclass(frozen=True)
class Mimic:
    joint: str
    leader: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class KinematicTree:
    """A URDF tree flattened into arrays in topological order (root first).

    Attributes
    ----------
    link_names : (L,) link names; index 0 is the root.
    parent : (L,) int, index of the parent link, -1 for the root.
    parent_from_joint : (L, 4, 4) joint origin in the parent frame (identity for root).
    axis : (L, 3) joint axis in the child frame (zeros for fixed joints and the root).
    joint_of_link : (L,) int, index into ``joint_names`` of the movable joint that moves
        the link, -1 for fixed joints and the root.
    joint_names : (J,) movable (revolute/continuous) joint names in URDF order.
    lower, upper : (J,) joint limits (rad).
    mimics : the ``<mimic>`` tags.
    shapes : collision shapes.
    """

    name: str
    link_names: tuple[str, ...]
    parent: np.ndarray
    parent_from_joint: np.ndarray
    axis: np.ndarray
    joint_of_link: np.ndarray
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    mimics: tuple[Mimic, ...] = ()
    shapes: tuple[Shape, ...] = ()
    link_index: dict[str, int] = field(default_factory=dict)

    def ancestors(self, link: int) -> list[int]:
        """Indices of ``link`` and its ancestors, root last."""
        out = []
        while link >= 0:
            out.append(link)
            link = int(self.parent[link])
        return out

    @functools.cached_property
    def joint_links(self) -> np.ndarray:
        """(J,) int: the link each movable joint moves (the joint's child link)."""
        out = np.zeros(len(self.joint_names), dtype=int)
        for link, j in enumerate(self.joint_of_link):
            if j >= 0:
                out[j] = link
        return out

    @functools.cached_property
    def moved_by(self) -> np.ndarray:
        """(L, J) bool: whether joint j moves link l (j is on the path from l to the root)."""
        out = np.zeros((len(self.link_names), len(self.joint_names)), dtype=bool)
        for link in range(len(self.link_names)):
            for a in self.ancestors(link):
                if self.joint_of_link[a] >= 0:
                    out[link, self.joint_of_link[a]] = True
        return out


def _floats(text: str | None, n: int, what: str) -> np.ndarray:
    if text is None:
        return np.zeros(n)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError as exc:
        raise AssetError(f"{what} must be {n} numbers, got {text!r}") from exc
    if values.shape != (n,):
        raise AssetError(f"{what} must be {n} numbers, got {text!r}")
    return values


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _origin(elem: ET.Element | None, what: str) -> np.ndarray:
    t = np.eye(4)
    if elem is None:
        return t
    t[:3, :3] = rpy_matrix(*_floats(elem.get("rpy"), 3, f"{what} rpy"))
    t[:3, 3] = _floats(elem.get("xyz"), 3, f"{what} xyz")
    return t


def parse_urdf(path: str | Path) -> KinematicTree:
    """Read a URDF file into a :class:`KinematicTree`; raises AssetError when malformed.

    Long because it is one pass over the URDF's elements, each checked where read."""
    path = Path(path)
    if not path.is_file():
        raise AssetError(f"URDF file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise AssetError(f"URDF {path} is not valid XML: {exc}") from exc
    if root.tag != "robot":
        raise AssetError(f"URDF {path} must have a <robot> root element, got <{root.tag}>")
    links = [link.get("name") for link in root.findall("link")]
    if not links or any(not n for n in links):
        raise AssetError(f"URDF {path} has no named <link> elements")
    joints = root.findall("joint")
    children: dict[str, ET.Element] = {}
    for j in joints:
        child = j.find("child")
        parent = j.find("parent")
        if child is None or parent is None:
            raise AssetError(f"URDF {path}: joint {j.get('name')!r} lacks <parent> or <child>")
        children[child.get("link", "")] = j
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise AssetError(f"URDF {path} must have exactly one root link, found {roots}")

    by_parent: dict[str, list[ET.Element]] = {}
    for j in joints:
        by_parent.setdefault(j.find("parent").get("link", ""), []).append(j)  # type: ignore[union-attr]

    order: list[str] = []
    joint_elems: list[ET.Element | None] = []
    stack: list[tuple[str, ET.Element | None]] = [(roots[0], None)]
    while stack:
        name, je = stack.pop(0)
        order.append(name)
        joint_elems.append(je)
        for j in by_parent.get(name, []):
            stack.append((j.find("child").get("link", ""), j))  # type: ignore[union-attr]
    if len(order) != len(links):
        raise AssetError(f"URDF {path}: links not connected to the root: {set(links) - set(order)}")

    index = {n: i for i, n in enumerate(order)}
    n = len(order)
    parent = np.full(n, -1)
    parent_from_joint = np.tile(np.eye(4), (n, 1, 1))
    axis = np.zeros((n, 3))
    joint_of_link = np.full(n, -1)
    movable = [j.get("name", "") for j in joints if j.get("type") in ("revolute", "continuous")]
    joint_names: list[str] = list(movable)  # document order
    lower = np.zeros(len(movable))
    upper = np.zeros(len(movable))
    mimics: list[Mimic] = []
    for i, je in enumerate(joint_elems):
        if je is None:
            continue
        jname = je.get("name", "")
        parent[i] = index[je.find("parent").get("link", "")]  # type: ignore[union-attr]
        parent_from_joint[i] = _origin(je.find("origin"), f"joint {jname} origin")
        jtype = je.get("type")
        if jtype in ("revolute", "continuous"):
            ax = _floats(
                je.find("axis").get("xyz") if je.find("axis") is not None else "1 0 0",
                3,
                f"joint {jname} axis",
            )
            norm = np.linalg.norm(ax)
            if not norm > 0:
                raise AssetError(f"URDF {path}: joint {jname} has a zero axis")
            axis[i] = ax / norm
            k = movable.index(jname)
            joint_of_link[i] = k
            lim = je.find("limit")
            if jtype == "revolute":
                if lim is None:
                    raise AssetError(f"URDF {path}: revolute joint {jname} has no <limit>")
                lower[k] = float(lim.get("lower", "0"))
                upper[k] = float(lim.get("upper", "0"))
            else:
                lower[k], upper[k] = -math.inf, math.inf
            mim = je.find("mimic")
            if mim is not None:
                mimics.append(
                    Mimic(
                        jname,
                        mim.get("joint", ""),
                        float(mim.get("multiplier", "1")),
                        float(mim.get("offset", "0")),
                    )
                )
        elif jtype != "fixed":
            raise AssetError(f"URDF {path}: joint {jname} has unsupported type {jtype!r}")

    shapes: list[Shape] = []
    for link in root.findall("link"):
        lname = link.get("name", "")
        for col in link.findall("collision"):
            geom = col.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            g = geom[0]
            t = _origin(col.find("origin"), f"link {lname} collision origin")
            if g.tag == "capsule" or g.tag == "cylinder":
                shapes.append(
                    Shape(
                        lname,
                        g.tag,
                        t,
                        radius=float(g.get("radius", "0")),
                        length=float(g.get("length", "0")),
                    )
                )
            elif g.tag == "sphere":
                shapes.append(Shape(lname, "sphere", t, radius=float(g.get("radius", "0"))))
            elif g.tag == "box":
                size = tuple(_floats(g.get("size"), 3, f"link {lname} box size"))
                shapes.append(Shape(lname, "box", t, size=size))  # type: ignore[arg-type]

    return KinematicTree(
        name=root.get("name", path.stem),
        link_names=tuple(order),
        parent=parent,
        parent_from_joint=parent_from_joint,
        axis=axis,
        joint_of_link=joint_of_link,
        joint_names=tuple(joint_names),
        lower=lower,
        upper=upper,
        mimics=tuple(mimics),
        shapes=tuple(shapes),
        link_index=index,
    )


def axis_angle_matrices(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices about a unit ``axis`` (3,) for ``angles`` (N,) -> (N, 3, 3)."""
    c = np.cos(angles)[:, None, None]
    s = np.sin(angles)[:, None, None]
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1 - c) * (k @ k)


@dataclass(frozen=True)
class _Step:
    link: int
    parent: int
    origin_rot: np.ndarray  # (3, 3)
    origin_pos: np.ndarray  # (3,)
    joint: int  # movable joint index or -1
    z_axis: bool
    axis: np.ndarray
    release: tuple[int, ...]  # frames no longer needed after this step


_PLANS: dict[tuple[int, tuple[int, ...]], tuple[_Step, ...]] = {}


def _plan(tree: KinematicTree, links: tuple[int, ...]) -> tuple[_Step, ...]:
    """The topological steps that compute ``links`` (cached per tree and link set)."""
    key = (id(tree), links)
    plan = _PLANS.get(key)
    if plan is not None:
        return plan
    n_links = len(tree.link_names)
    needed = np.zeros(n_links, dtype=bool)
    for li in links:
        needed[tree.ancestors(int(li))] = True
    order = [i for i in range(1, n_links) if needed[i]]
    last_use = {}
    for i in order:
        last_use[int(tree.parent[i])] = i
    wanted = set(links)
    release_at: dict[int, list[int]] = {}
    for par, i in last_use.items():
        if par not in wanted:
            release_at.setdefault(i, []).append(par)
    z = np.array([0.0, 0.0, 1.0])
    plan = tuple(
        _Step(
            link=i,
            parent=int(tree.parent[i]),
            origin_rot=np.ascontiguousarray(tree.parent_from_joint[i][:3, :3]),
            origin_pos=np.ascontiguousarray(tree.parent_from_joint[i][:3, 3]),
            joint=int(tree.joint_of_link[i]),
            z_axis=bool(np.array_equal(tree.axis[i], z)),
            axis=tree.axis[i].copy(),
            release=tuple(release_at.get(i, ())),
        )
        for i in order
    )
    if len(_PLANS) > 256:
        _PLANS.clear()
    _PLANS[key] = plan
    return plan


@dataclass(frozen=True)
class _Levels:
    """The tree grouped by depth, with each joint's origin split so that
    origin @ Rz(q) = cos(q) Mc + sin(q) Ms + M0 (all (4, 4))."""

    #: per tree depth: (links, parents, joints (-1 fixed), Mc, Ms, M0)
    levels: tuple[tuple[np.ndarray, ...], ...]


_LEVELS: dict[int, _Levels] = {}


def _levels(tree: KinematicTree) -> _Levels:
    cached = _LEVELS.get(id(tree))
    if cached is not None:
        return cached
    if not np.all((tree.axis == 0).all(axis=1) | (tree.axis == [0, 0, 1]).all(axis=1)):
        raise ValueError("level FK needs every joint axis to be +z")
    depth = np.zeros(len(tree.link_names), dtype=int)
    for i in range(1, len(tree.link_names)):
        depth[i] = depth[tree.parent[i]] + 1
    levels = []
    for d in range(1, depth.max() + 1):
        links = np.flatnonzero(depth == d)
        o = tree.parent_from_joint[links]
        joints = tree.joint_of_link[links]
        mc = np.zeros_like(o)
        ms = np.zeros_like(o)
        m0 = np.zeros_like(o)
        moving = joints >= 0
        mc[moving, :, 0] = o[moving, :, 0]
        mc[moving, :, 1] = o[moving, :, 1]
        ms[moving, :, 0] = o[moving, :, 1]
        ms[moving, :, 1] = -o[moving, :, 0]
        m0[moving, :, 2:] = o[moving, :, 2:]
        m0[~moving] = o[~moving]
        levels.append((links, tree.parent[links], joints, mc, ms, m0))
    out = _Levels(tuple(levels))
    _LEVELS[id(tree)] = out
    return out


def forward_small(
    tree: KinematicTree, q: np.ndarray, world_from_root: np.ndarray | None = None
) -> np.ndarray:
    """world_from_link (N, L, 4, 4) of every link, level by level (fast for small N).

    One batched matmul per tree depth instead of one per link: the per-call overhead
    is what matters for the planners' single-posture queries.
    """
    n = q.shape[0]
    out = np.empty((n, len(tree.link_names), 4, 4))
    out[:, 0] = np.eye(4) if world_from_root is None else world_from_root
    for links, parents, joints, mc, ms, m0 in _levels(tree).levels:
        safe = np.where(joints >= 0, joints, 0)
        c = np.where(joints >= 0, np.cos(q[:, safe]), 0.0)[:, :, None, None]
        s = np.where(joints >= 0, np.sin(q[:, safe]), 0.0)[:, :, None, None]
        local = c * mc + s * ms + m0
        out[:, links] = out[:, parents] @ local
    return out


def forward_selected(
    tree: KinematicTree,
    q: np.ndarray,
    world_from_root: np.ndarray | None,
    links: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Batched forward kinematics of selected links only.

    Parameters
    ----------
    q : (N, J) movable-joint angles in ``tree.joint_names`` order.
    world_from_root : (N, 4, 4), (4, 4) or None (identity).
    links : (M,) link indices wanted.

    Returns
    -------
    rotations (N, M, 3, 3) and positions (N, M, 3) of the wanted links.

    Each step multiplies the parent rotation by the constant joint origin as one 2-D
    GEMM over the batch ((N*3, 3) @ (3, 3)) and applies the joint's Rz(q) by mixing
    two columns, so the cost is a few passes over (N, 3, 3) arrays per link; parent
    frames are released as soon as their last child is done.
    """
    n = q.shape[0]
    links_t = tuple(int(v) for v in np.asarray(links).reshape(-1))
    plan = _plan(tree, links_t)
    rot: dict[int, np.ndarray] = {}
    pos: dict[int, np.ndarray] = {}
    if world_from_root is None:
        rot[0] = np.broadcast_to(np.eye(3), (n, 3, 3))
        pos[0] = np.zeros((n, 3))
    else:
        w = np.broadcast_to(np.asarray(world_from_root, dtype=float), (n, 4, 4))
        rot[0] = np.ascontiguousarray(w[:, :3, :3])
        pos[0] = np.ascontiguousarray(w[:, :3, 3])
    cos_q = np.cos(q)
    sin_q = np.sin(q)
    for st in plan:
        r_parent = rot[st.parent]
        flat = r_parent.reshape(-1, 3)
        pos[st.link] = pos[st.parent] + (flat @ st.origin_pos).reshape(n, 3)
        x = (flat @ st.origin_rot).reshape(n, 3, 3)  # R_parent R_origin
        if st.joint >= 0:
            if st.z_axis:
                c = cos_q[:, st.joint, None]
                s = sin_q[:, st.joint, None]
                x0 = x[:, :, 0].copy()
                x1 = x[:, :, 1]
                x[:, :, 0] = c * x0 + s * x1
                x[:, :, 1] = c * x1 - s * x0
            else:
                x = x @ axis_angle_matrices(st.axis, q[:, st.joint])
        rot[st.link] = x
        for r in st.release:
            del rot[r], pos[r]
    out_rot = np.stack([rot[li] for li in links_t], axis=1) if links_t else np.empty((n, 0, 3, 3))
    out_pos = np.stack([pos[li] for li in links_t], axis=1) if links_t else np.empty((n, 0, 3))
    return out_rot, out_pos


def forward(
    tree: KinematicTree,
    q: np.ndarray,
    world_from_root: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Batched forward kinematics of every link.

    Parameters
    ----------
    q : (N, J) movable-joint angles in ``tree.joint_names`` order.
    world_from_root : (N, 4, 4), (4, 4) or None (identity).

    Returns
    -------
    rotations : (N, L, 3, 3) and positions : (N, L, 3), ``world_from_link``.
    """
    return forward_selected(tree, q, world_from_root, np.arange(len(tree.link_names)))


def point_jacobians(
    tree: KinematicTree,
    rot: np.ndarray,
    pos: np.ndarray,
    links: np.ndarray,
    points: np.ndarray,
) -> np.ndarray:
    """Spatial Jacobians of points fixed to links, w.r.t. the movable joints.

    Parameters
    ----------
    rot, pos : (L, 3, 3), (L, 3) link poses of one configuration (from :func:`forward`).
    links : (n,) link index of each point.
    points : (n, 3) points in the world frame.

    Returns
    -------
    (n, 6, J): rows 0:3 the point's linear velocity, rows 3:6 the link's angular
    velocity, per unit joint rate (column j is ``(w_j x (p - o_j), w_j)`` with the
    joint's world axis ``w_j`` and origin ``o_j`` when joint j moves the point's link,
    else 0). All points at once; the cross product is written out (``np.cross``'s axis
    handling costs more than the arithmetic for these small arrays; the same products
    and differences, so the same numbers).
    """
    links = np.asarray(links, dtype=int).reshape(-1)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    joint_link = tree.joint_links
    w = np.einsum("jab,jb->ja", rot[joint_link], tree.axis[joint_link])  # (J, 3)
    d = points[:, None, :] - pos[joint_link][None]  # (n, J, 3)
    moved = tree.moved_by[links][:, None, :]  # (n, 1, J)
    jac = np.zeros((len(links), 6, len(joint_link)))
    jac[:, 0] = w[:, 1] * d[..., 2] - w[:, 2] * d[..., 1]
    jac[:, 1] = w[:, 2] * d[..., 0] - w[:, 0] * d[..., 2]
    jac[:, 2] = w[:, 0] * d[..., 1] - w[:, 1] * d[..., 0]
    jac[:, 3:] = w.T
    return np.where(moved, jac, 0.0)


def apply_coupling(jac: np.ndarray, coupling: np.ndarray) -> np.ndarray:
    """``jac @ coupling`` over the last axis: per-joint columns (..., J) to the
    independent coordinates (..., K) of a coupling matrix (J, K), summed term by term.

    Each output column is its non-zero terms ``jac[..., j] * coupling[j, k]`` added in
    joint order, each product and sum rounded on its own. A coupling column has one or
    two non-zeros (a joint and its mimic), so this is what every summation order gives,
    and the same numbers whatever the BLAS: a matrix product may fuse the multiply
    and the add into one rounding (OpenBLAS on AVX2 does), and then differs in the last
    bit.
    """
    coupling = np.asarray(coupling, dtype=float)
    cols, rows = np.nonzero(coupling.T)  # the non-zeros, by column, then joint
    rank = np.zeros(len(cols), dtype=int)  # the term's place in its column's sum
    for i in range(1, len(cols)):
        if cols[i] == cols[i - 1]:
            rank[i] = rank[i - 1] + 1
    out = np.zeros((*jac.shape[:-1], coupling.shape[1]))
    for r in range(int(rank.max(initial=-1)) + 1):
        k, j = cols[rank == r], rows[rank == r]
        term = jac[..., j] * coupling[j, k]
        out[..., k] = term if r == 0 else out[..., k] + term
    return out
