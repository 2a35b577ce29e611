"""Jobs: one trial per (object, planner, seed), in a fixed order."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from handsim.bench.config import BenchConfig


@dataclass(frozen=True)
class Job:
    """Everything a worker needs to run one trial (plain, picklable data)."""

    index: int  #: position in the sweep (object-major, then planner, then seed)
    object: str
    planner: str  #: the planner's label
    target: str  #: registry name or "module:Class"
    params: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    n_grasps: int = 1
    protocol: str = "disturb"
    hand: str = "hand15"  #: the hand model (urdf/<hand>)
    scale: float = 1.0
    timeout_s: float | None = None
    sim: dict[str, Any] = field(default_factory=dict)  #: SimConfig fields of the sweep
    heldout: dict[str, Any] = field(default_factory=dict)  #: held-out grading (config)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.object, self.planner, self.seed)

    def describe(self) -> str:
        return f"{self.object} × {self.planner} × seed {self.seed}"


def make_jobs(config: BenchConfig) -> list[Job]:
    """The sweep's trials, object-major; the order also sorts the final trials.csv."""
    jobs = []
    for obj in config.objects:
        for planner in config.planners:
            for seed in config.seeds:
                jobs.append(
                    Job(
                        index=len(jobs),
                        object=obj,
                        planner=planner.label,
                        target=planner.target,
                        params=dict(planner.params),
                        seed=seed,
                        n_grasps=config.grasps,
                        protocol=config.protocol,
                        hand=config.hand,
                        scale=config.scale,
                        timeout_s=config.timeout_s,
                        sim=dict(config.sim),
                        heldout=dict(config.heldout),
                    )
                )
    return jobs
