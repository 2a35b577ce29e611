"""The hand: kinematic tree, coupling, limits, keypoints, batched FK and Jacobians.

A :class:`Hand` is a thin object over :mod:`handsim.kinematics`. It exposes the 15
independent joint coordinates (DIPs follow their PIPs through ``<mimic>`` coupling,
middle_abd is fixed at 0); all arrays are SI (rad, m).

>>> hand = load_hand("hand15")
>>> pos, normals = hand.keypoints(hand.pose("mean"))
>>> pos.shape
(7, 3)
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsim import kinematics
from handsim.assets import asset_dir
from handsim.errors import AssetError, HandsimError

#: The seven key parts of seed 004's simplified hand model, in this order.
KEYPOINT_NAMES = (
    "thumb_tip",
    "index_tip",
    "middle_tip",
    "ring_tip",
    "little_tip",
    "palm_centre",
    "palm_forward",
)


#: Batches up to this size use the level-by-level FK (low per-call overhead).
SMALL_BATCH = 64


@dataclass(frozen=True)
class Capsule:
    """A phalanx capsule: segment ``p0``-``p1`` in the link frame and its radius (m)."""

    link: str
    p0: np.ndarray  # (3,)
    p1: np.ndarray  # (3,)
    radius: float


class Hand:
    """A hand model loaded from a folder under ``urdf/``.

    Parameters
    ----------
    urdf_path : the URDF file; the folder's ``poses.toml`` supplies named poses.
    """

    def __init__(self, urdf_path: str | Path):
        self.urdf_path = Path(urdf_path)
        self.tree = kinematics.parse_urdf(self.urdf_path)
        self.name = self.tree.name

    # ------------------------------------------------------------------ joints
    @functools.cached_property
    def coupling(self) -> np.ndarray:
        """(20, 15) matrix C with q_all = C q (DIP rows = 2/3 of their PIP's column)."""
        all_names = self.tree.joint_names
        lower, upper = self.tree.lower, self.tree.upper
        mimic = {m.joint: m for m in self.tree.mimics}
        for m in self.tree.mimics:
            if m.offset != 0.0:
                raise AssetError(f"mimic offset must be 0, got {m.offset} on joint {m.joint}")
            if m.leader not in all_names:
                raise AssetError(f"mimic leader {m.leader!r} of {m.joint} is not a joint")
        independent = [n for i, n in enumerate(all_names) if n not in mimic and upper[i] > lower[i]]
        c = np.zeros((len(all_names), len(independent)))
        for i, n in enumerate(all_names):
            if n in mimic:
                c[i, independent.index(mimic[n].leader)] = mimic[n].multiplier
            elif n in independent:
                c[i, independent.index(n)] = 1.0
        return c

    @functools.cached_property
    def joint_names(self) -> tuple[str, ...]:
        """The independent joint coordinates (15 for hand15), in order."""
        names = self.tree.joint_names
        return tuple(
            names[np.flatnonzero(col)[0]] for col in self.coupling.T if np.count_nonzero(col) >= 1
        )

    @property
    def all_joint_names(self) -> tuple[str, ...]:
        """Every revolute joint of the URDF (20 for hand15), coupled ones included."""
        return self.tree.joint_names

    @property
    def n_dof(self) -> int:
        return len(self.joint_names)

    @functools.cached_property
    def _independent_index(self) -> np.ndarray:
        return np.array([self.tree.joint_names.index(n) for n in self.joint_names])

    @property
    def lower(self) -> np.ndarray:
        """(15,) lower joint limits (rad)."""
        return self.tree.lower[self._independent_index]

    @property
    def upper(self) -> np.ndarray:
        """(15,) upper joint limits (rad)."""
        return self.tree.upper[self._independent_index]

    def check_q(self, q: np.ndarray | Sequence[float], name: str = "q") -> np.ndarray:
        """Validate joint vectors: (15,) or (N, 15), finite. Returns a float (N, 15) copy."""
        arr = np.asarray(q, dtype=float)
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.n_dof:
            raise HandsimError(
                f"{name} must have {self.n_dof} joint values per posture (shape (15,) or "
                f"(N, 15)), got shape {np.shape(q)}"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise HandsimError(
                f"{name} must be finite, got {arr[tuple(bad)]} at joint {self.joint_names[bad[1]]}"
            )
        return arr

    def expand(self, q: np.ndarray) -> np.ndarray:
        """(…, 15) independent coordinates -> (…, 20) all joints (coupling applied)."""
        return np.asarray(q, dtype=float) @ self.coupling.T

    def reduce(self, q_all: np.ndarray) -> np.ndarray:
        """(…, 20) joint angles -> (…, 15) independent coordinates (DIP values dropped)."""
        return np.asarray(q_all, dtype=float)[..., self._independent_index]

    def clip(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clip to the joint limits; returns (clipped, mask of clipped entries)."""
        q = np.asarray(q, dtype=float)
        clipped = np.clip(q, self.lower, self.upper)
        return clipped, clipped != q

    # ------------------------------------------------------------------ poses
    @functools.cached_property
    def poses(self) -> dict[str, np.ndarray]:
        """Named poses from the model folder's ``poses.toml`` (name -> (15,))."""
        path = self.urdf_path.parent / "poses.toml"
        if not path.is_file():
            return {}
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise AssetError(f"{path} is not valid TOML: {exc}") from exc
        out = {}
        for name, table in data.get("poses", {}).items():
            missing = [j for j in self.joint_names if j not in table]
            if missing:
                raise AssetError(f"pose {name!r} in {path} lacks joints {missing}")
            out[name] = np.array([float(table[j]) for j in self.joint_names])
        return out

    def pose(self, name: str) -> np.ndarray:
        """A named pose (15,) (rad); unknown names raise naming the choices."""
        if name not in self.poses:
            raise HandsimError(f"pose must be one of {sorted(self.poses)}, got {name!r}")
        return self.poses[name].copy()

    # ------------------------------------------------------------------ links
    @property
    def link_names(self) -> tuple[str, ...]:
        return self.tree.link_names

    def link_index(self, link: str) -> int:
        try:
            return self.tree.link_index[link]
        except KeyError:
            raise HandsimError(f"link must be one of the hand's links, got {link!r}") from None

    @property
    def keypoint_names(self) -> tuple[str, ...]:
        return KEYPOINT_NAMES

    @functools.cached_property
    def _keypoint_index(self) -> np.ndarray:
        missing = [k for k in KEYPOINT_NAMES if k not in self.tree.link_index]
        if missing:
            raise AssetError(f"URDF {self.urdf_path} lacks keypoint frames {missing}")
        return np.array([self.tree.link_index[k] for k in KEYPOINT_NAMES])

    @functools.cached_property
    def keypoint_links(self) -> tuple[str, ...]:
        """The link carrying each keypoint (its parent in the URDF)."""
        return tuple(self.link_names[int(self.tree.parent[i])] for i in self._keypoint_index)

    @functools.cached_property
    def capsules(self) -> tuple[Capsule, ...]:
        """Phalanx capsules (collision geometry) in their link frames."""
        out = []
        for s in self.tree.shapes:
            if s.kind != "capsule":
                continue
            half = np.array([0.0, 0.0, s.length / 2])
            r, t = s.link_from_shape[:3, :3], s.link_from_shape[:3, 3]
            out.append(Capsule(s.link, t - r @ half, t + r @ half, s.radius))
        return tuple(out)

    @functools.cached_property
    def collision_exclusions(self) -> tuple[tuple[str, str], ...]:
        """Link pairs never checked for self-collision.

        Pairs at most two steps apart in the tree (parent-child, or through one link in
        between, e.g. the palm and a proximal phalanx joined through the zero-length
        abduction link): their capsules overlap at the knuckle by construction. The
        simulator and the planners' collision checks both use this list.
        """
        with_geometry = {s.link for s in self.tree.shapes}
        out = []
        names = self.link_names
        for i, name in enumerate(names):
            if name not in with_geometry:
                continue
            up = self.tree.ancestors(i)[1:3]
            out.extend((names[a], name) for a in up if names[a] in with_geometry)
        return tuple(out)

    @functools.cached_property
    def boxes(self) -> tuple[kinematics.Shape, ...]:
        """Box collision shapes (the palm)."""
        return tuple(s for s in self.tree.shapes if s.kind == "box")

    # ------------------------------------------------------------------ kinematics
    def _forward(self, q, world_from_palm, links=None):
        q2 = self.check_q(q)
        if world_from_palm is not None:
            world_from_palm = _check_pose(world_from_palm, q2.shape[0])
        q_all = self.expand(q2)
        if q2.shape[0] <= SMALL_BATCH:
            t = kinematics.forward_small(self.tree, q_all, world_from_palm)
            if links is not None:
                t = t[:, links]
            return t[..., :3, :3], t[..., :3, 3]
        if links is None:
            return kinematics.forward(self.tree, q_all, world_from_palm)
        return kinematics.forward_selected(self.tree, q_all, world_from_palm, links)

    def link_poses(self, q, world_from_palm: np.ndarray | None = None) -> np.ndarray:
        """world_from_link for every link: (N, L, 4, 4), or (L, 4, 4) for a single q (15,)."""
        rot, pos = self._forward(q, world_from_palm)
        out = np.zeros((*rot.shape[:2], 4, 4))
        out[..., :3, :3] = rot
        out[..., :3, 3] = pos
        out[..., 3, 3] = 1.0
        return out[0] if np.ndim(q) == 1 else out

    def keypoints(
        self, q, world_from_palm: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Keypoint positions and outward pad normals.

        Parameters
        ----------
        q : (15,) or (N, 15) joint coordinates (rad).
        world_from_palm : optional (4, 4) or (N, 4, 4).

        Returns
        -------
        positions, normals : (7, 3) each, or (N, 7, 3) for batched q.
        """
        rot, p = self._forward(q, world_from_palm, links=self._keypoint_index)
        n = rot[..., :, 2]
        if np.ndim(q) == 1:
            return p[0], n[0]
        return p, n

    def jacobian(
        self,
        q,
        links: Sequence[str],
        points: np.ndarray,
        world_from_palm: np.ndarray | None = None,
    ) -> np.ndarray:
        """Spatial Jacobians (n, 6, 15) of world points fixed to links.

        Rows 0:3 are the point's linear velocity and rows 3:6 the link's angular
        velocity (world frame) per unit rate of each independent coordinate; the DIP
        coupling is included (J_15 = J_20 C).
        """
        q2 = self.check_q(q)
        if q2.shape[0] != 1:
            raise HandsimError(f"q must be a single posture (15,), got shape {np.shape(q)}")
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(links) != len(points):
            raise HandsimError(
                f"links and points must match in length, got {len(links)} and {len(points)}"
            )
        idx = np.array([self.link_index(link) for link in links], dtype=int)
        rot, pos = self._forward(q2, world_from_palm)
        jac20 = kinematics.point_jacobians(self.tree, rot[0], pos[0], idx, points)
        return kinematics.apply_coupling(jac20, self.coupling)

    def jacobian_at(self, link_poses: np.ndarray, links, points: np.ndarray) -> np.ndarray:
        """:meth:`jacobian` from the link poses of one posture, for a caller that has
        them already (``link_poses(q, world_from_palm)``, (L, 4, 4)); ``links`` are
        link indices (n,). The same numbers as :meth:`jacobian`, without the forward
        pass."""
        poses = np.asarray(link_poses, dtype=float)
        if poses.shape != (len(self.link_names), 4, 4):
            raise HandsimError(
                f"link_poses must be ({len(self.link_names)}, 4, 4), got {poses.shape}"
            )
        links = np.asarray(links, dtype=int).reshape(-1)
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(links) != len(points):
            raise HandsimError(
                f"links and points must match in length, got {len(links)} and {len(points)}"
            )
        rot, pos = poses[:, :3, :3], poses[:, :3, 3]
        jac20 = kinematics.point_jacobians(self.tree, rot, pos, links, points)
        return kinematics.apply_coupling(jac20, self.coupling)

    def keypoint_jacobians(self, q, world_from_palm: np.ndarray | None = None) -> np.ndarray:
        """(7, 3, 15) linear Jacobians of the keypoints."""
        p, _ = self.keypoints(np.asarray(q, dtype=float).reshape(-1), world_from_palm)
        return self.jacobian(q, self.keypoint_links, p, world_from_palm)[:, :3]


def _check_pose(t: np.ndarray, n: int) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.shape not in ((4, 4), (n, 4, 4)):
        raise HandsimError(f"world_from_palm must be (4, 4) or ({n}, 4, 4), got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise HandsimError("world_from_palm must be finite")
    r = t[..., :3, :3]
    err = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max()
    if err > 1e-6:
        raise HandsimError(f"world_from_palm rotation must be orthonormal, error {err:.2e}")
    return t


#: The hand every command, planner and benchmark uses unless told otherwise.
DEFAULT_HAND = "hand15"


def available_hands() -> tuple[str, ...]:
    """Names of the shipped hand models (folders ``urdf/<name>/<name>.urdf``), sorted."""
    root = asset_dir("urdf")
    return tuple(sorted(p.name for p in root.iterdir() if (p / f"{p.name}.urdf").is_file()))


def check_hand_name(name: object, what: str = "hand") -> str:
    """``name`` if it names a shipped model, else a HandsimError naming the choices."""
    if not isinstance(name, str) or name not in available_hands():
        raise HandsimError(f"{what} must be one of {list(available_hands())}, got {name!r}")
    return name


def model_dir(name: str) -> Path:
    """The folder of a shipped hand model (``urdf/<name>``)."""
    return asset_dir("urdf") / check_hand_name(name)


@functools.lru_cache(maxsize=8)
def _load_cached(path: str) -> Hand:
    return Hand(path)


def load_hand(name_or_path: str | Path = DEFAULT_HAND) -> Hand:
    """Load a shipped hand by name (``"hand15"``, ``"hand15a"``) or any URDF file by path.

    Hands are cached per path; treat them as read-only.
    """
    p = Path(name_or_path)
    if p.suffix == ".urdf":
        if not p.is_file():
            raise AssetError(f"URDF file not found: {p}")
        return _load_cached(str(p.resolve()))
    return _load_cached(str(model_dir(str(name_or_path)) / f"{name_or_path}.urdf"))
