"""Energy-minimisation grasp synthesis (seed 004, 2fc37c319db1f706).

Learning stage (:func:`train_model`): from annotated grasps (planners.dataset) learn

* per key part p a feature-compatibility regressor V_p (a 30-tree random forest on
  the local features of planners.features, trained on
  V_p^i(c_j) = exp(−g(c_j, m_p^i)² / τ²) with g the geodesic distance and τ such
  that V = 0.4 at 2 cm), and the unassigned statistics M_unassigned / M;
* a pose prior: k-means into L clusters over the pose vectors (15 joint angles and
  the wrist tilt, i.e. the wrist rotation with the yaw about the up axis removed),
  one Gaussian per dimension and cluster, plus the 3-finger symmetry Gaussians of
  |θ_ring/little − θ_middle| (eq. 4).

Energy (eq. 1): E = w_dist E_dist + w_feat E_feat + w_pose E_pose + w_stab E_stab
+ w_isect E_isect with the terms of eqs. (2)–(6), each a function below.

Inference (§3.3, :class:`EnergyPlanner`): candidate contacts per part (E_feat below
the unassigned cost), poses sampled from the prior, every anchor (a part on one of
its candidates) × rotations about the up axis aligning the part positions to the
surface, a greedy lower bound of E_feat + E_pose read from 1 cm voxel grids, the best
alignments solved for θ (wrist and joints) minimising E_dist + E_pose by damped
Gauss–Newton until the energy stops decreasing, then the full energy ranks them.

The model is a plain ``.npz`` (forests as node arrays, prior as arrays, metadata as
JSON), see docs/energy.md. A default model trained from synergy-planner grasps ships
in ``planners/data/``.

Modules: ``model`` (key parts, forests, prior, model file), ``training``
(:func:`train_model`), ``terms`` (the energy terms), ``align`` (grids and greedy
bounds), ``solve`` (the θ solve), ``planner`` (:class:`EnergyPlanner`).
"""

from __future__ import annotations

from planners.energy.model import (
    DEFAULT_MODEL,
    GROUP_FINGERS,
    GROUP_OPPOSED,
    MODEL_FORMAT,
    PARTS,
    SIGMA_FLOOR,
    SYMMETRY_PAIRS,
    TAU,
    TILT_NAMES,
    V_FLOOR,
    EnergyModel,
    Forest,
    PosePrior,
    default_model_path,
    pose_vector,
    resolve_model,
    rot_z,
    split_yaw,
)
from planners.energy.planner import EnergyPlanner
from planners.energy.solve import CLEARANCE_WEIGHT, skew, solve_theta
from planners.energy.terms import (
    UP,
    bones_of,
    e_dist,
    e_feat,
    e_isect,
    e_stab,
    feature_cost,
    force_directions,
)
from planners.energy.training import train_model

__all__ = [
    "CLEARANCE_WEIGHT",
    "DEFAULT_MODEL",
    "GROUP_FINGERS",
    "GROUP_OPPOSED",
    "MODEL_FORMAT",
    "PARTS",
    "SIGMA_FLOOR",
    "SYMMETRY_PAIRS",
    "TAU",
    "TILT_NAMES",
    "UP",
    "V_FLOOR",
    "EnergyModel",
    "EnergyPlanner",
    "Forest",
    "PosePrior",
    "bones_of",
    "default_model_path",
    "e_dist",
    "e_feat",
    "e_isect",
    "e_stab",
    "feature_cost",
    "force_directions",
    "pose_vector",
    "resolve_model",
    "rot_z",
    "skew",
    "solve_theta",
    "split_yaw",
    "train_model",
]
