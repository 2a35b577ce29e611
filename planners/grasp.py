"""The ``Grasp`` record every planner returns and every evaluator consumes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class StageRecord:
    """One stage of a planner's trace (e.g. pre-grasp, contact, force closure)."""

    stage: str
    world_from_palm: np.ndarray  # (4, 4)
    q: np.ndarray  # (15,) rad
    z: np.ndarray  # (k,)
    scores: dict[str, float] = field(default_factory=dict)
    time_s: float = 0.0


@dataclass(frozen=True)
class Grasp:
    """A planned grasp.

    Attributes
    ----------
    world_from_palm : (4, 4) wrist (palm) pose in the object's frame (the object sits
        at the world origin with its centre of mass there).
    q : (15,) joint coordinates (rad) of the planned (adaptively closed) posture.
    z : (k,) synergy inputs commanded at the end of closing; the posture q lies
        short of q̄ + S z where links met the object (underactuation).
    world_from_pregrasp : (4, 4) pose to start the approach from (no contact), or
        None to back off along the palm normal.
    q_pregrasp : (15,) hand posture at the pre-grasp (rad), or None for the open pose.
    contacts : a :class:`handsim.contacts.Contacts` or None.
    metrics : a :class:`handsim.quality.QualityReport` or None.
    trace : stage records, in order.
    status / reason : "ok", or why no grasp was found.
    sim : the :class:`handsim.sim.validate.SimResult` of a physics check the planner ran
        (``physics`` parameter of the synergy planner), or None.
    """

    world_from_palm: np.ndarray
    q: np.ndarray
    z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    world_from_pregrasp: np.ndarray | None = None
    q_pregrasp: np.ndarray | None = None
    contacts: Any = None
    metrics: Any = None
    trace: tuple[StageRecord, ...] = ()
    planner: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    stage_times: dict[str, float] = field(default_factory=dict)
    status: str = "ok"
    reason: str = ""
    object_spec: str = ""
    sim: Any = None
