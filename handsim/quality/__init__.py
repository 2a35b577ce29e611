"""Grasp analysis: grasp matrix, hand Jacobian and grasp-quality metrics (issue 8).

Conventions follow SynGrasp (see docs/quality.md): contacts ``c_i`` with inward unit
normals ``n_i``, the object reference point ``o`` (its centre of mass), the complete
grasp matrix ``G~ = [G~_1 ... G~_n]`` with ``G~_i = [[I, 0], [S(c_i - o), I]]``, the
selection matrix H of the contact models, ``G = (H G~^T)^T`` and ``J = H J~``.

Wrenches are *normalised*: torques are divided by a characteristic length ``L``
(default the object's largest radius about its centre of mass, as GraspIt! and
Dex-Net do), so a wrench ``(f, tau / L)`` has all six components in newtons. The
grasp matrix returned by :func:`grasp_matrix` with ``characteristic_length=L`` is
``G_L = diag(I_3, I_3 / L) G``. All metrics below use ``G_L``; the report states ``L``.

Metrics (formulas and units in each function's docstring), by module:

1. :func:`force_closure` -- LP on the linearised cones (HiGHS), ``closure``.
2. :func:`hull_metrics` -- Ferrari-Canny epsilon on the L1 grasp wrench space (qhull),
   ``hull``;
3. the same hull's volume (the GWS volume Q2 of the synergy-planning paper, seed 001).
4. :func:`epsilon_soc` -- exact second-order cones, cvxpy (Clarabel), ``conic``.
5. :func:`min_grip_force` -- smallest maximum normal force against gravity, ``conic``.
6. :func:`synergy_force_distribution` -- SynGrasp's quasi-static controllable
   internal forces and the best friction margin reachable with them, cvxpy,
   ``synergy_forces``.
7. :func:`kinematic_indices` -- sigma_min(G), isotropy, dtsc, mev, uot, ``indices``.

``wrench`` holds the grasp matrix and the primitive wrenches, ``report`` the
:class:`QualityReport` (no solver import), ``evaluation`` :func:`evaluate` and the
batch API. cvxpy problems are built once per contact layout and re-solved with new
parameter values (DPP); the cache is per process (rebuilt after a fork), so the
process-pool batch API :func:`evaluate_batch` is safe.

The names below are loaded on first use (PEP 562), so ``import handsim.quality.report``
imports no solver.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> the submodule that defines it
_EXPORTS = {
    "wrench": (
        "N_EDGES",
        "default_characteristic_length",
        "grasp_matrix",
        "grasp_matrix_complete",
        "hand_jacobian",
        "local_rotation",
        "primitive_wrenches",
        "synergy_jacobian",
        "wrench_directions",
    ),
    "report": (
        "GRIP_DIRECTIONS",
        "GRIP_DIRECTION_NAMES",
        "METRICS",
        "OK",
        "SOLVER",
        "KinematicIndices",
        "QualityReport",
        "SynergyForces",
    ),
    "closure": ("ClosureResult", "force_closure", "force_closure_wrenches"),
    "hull": ("HullResult", "hull_metrics"),
    "conic": (
        "FALLBACK_SOLVER",
        "GripResult",
        "SocEpsilonResult",
        "clear_compiled_problems",
        "epsilon_soc",
        "min_grip_force",
    ),
    "synergy_forces": (
        "CONTACT_STIFFNESS",
        "F_MAX",
        "F_MIN",
        "JOINT_STIFFNESS",
        "SYNERGY_STIFFNESS",
        "QuasistaticMaps",
        "quasistatic_maps",
        "synergy_force_distribution",
    ),
    "indices": ("kinematic_indices",),
    "evaluation": (
        "evaluate",
        "evaluate_batch",
        "evaluate_contacts",
        "evaluate_many",
        "grasp_inputs",
    ),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later look-ups (and monkeypatching) see a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
