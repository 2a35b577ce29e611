"""Constants shared across modules: one place for friction and tolerances."""

from __future__ import annotations

from dataclasses import dataclass

#: Coulomb friction coefficient used by default by the grasp analysis *and* the
#: simulator, so that a grasp judged on paper is simulated with the same friction.
DEFAULT_MU: float = 0.6

#: Standard gravity (m/s^2).
GRAVITY: float = 9.80665


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances (SI units)."""

    contact_distance: float = 1e-3  #: a keypoint or link closer than this touches (m)
    max_penetration: float = 1e-3  #: accepted penetration of a planned grasp (m)
    coupling_rtol: float = 1e-9  #: DIP = 2/3 PIP checks in the data files
    rank_tol: float = 1e-9  #: singular values below this count as zero


TOL = Tolerances()
