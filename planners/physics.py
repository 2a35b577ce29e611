"""Physics in the loop: rank planned grasps by whether they hold in PyBullet.

The kinematic stages score a grasp on paper (force closure, ε); many such grasps
still drop the object in simulation (docs/planners.md, "Physics check"). A planner
with ``physics="disturb"`` (or ``"lift"``) hands its force-closure candidates, best
first, to :func:`physics_rank`, which validates them with :func:`handsim.sim.validate.validate`
until ``n_grasps`` hold or ``budget`` simulations were spent, attaches each
:class:`~handsim.sim.validate.SimResult` to its grasp (``Grasp.sim``) and puts the grasps that
held first. The simulation time is part of the planner's time.
"""

from __future__ import annotations

import logging
from dataclasses import replace

from handsim.errors import HandsimError

log = logging.getLogger(__name__)

#: Values of a planner's ``physics`` parameter.
PHYSICS_CHOICES = ("none", "disturb", "lift")


def check_physics(physics: str, budget: int) -> None:
    if physics not in PHYSICS_CHOICES:
        raise HandsimError(f"physics must be one of {list(PHYSICS_CHOICES)}, got {physics!r}")
    if not isinstance(budget, int) or budget < 1:
        raise HandsimError(f"physics_budget must be a positive integer, got {budget!r}")


def physics_rank(hand, obj, grasps: list, protocol: str, n_grasps: int, budget: int) -> list:
    """Validate ``grasps`` in order; return them with the ones that held first.

    At most ``budget`` grasps are simulated and validation stops once ``n_grasps``
    have held. Within each group (held, failed, not simulated) the input order —
    the planner's ranking — is kept. Each simulated grasp carries its result in
    ``Grasp.sim``. Deterministic: validation uses seed 0 and no pose noise.
    """
    from handsim.sim.validate import validate

    held, failed, rest = [], [], []
    for i, grasp in enumerate(grasps):
        if i >= budget or len(held) >= n_grasps:
            rest.append(grasp)
            continue
        result = validate(hand, obj, grasp, protocol=protocol, seed=0)
        checked = replace(grasp, sim=result)
        (held if result.success else failed).append(checked)
    log.info(
        "physics check (%s): %d of %d simulated grasps held",
        protocol,
        len(held),
        len(held) + len(failed),
    )
    return held + failed + rest
