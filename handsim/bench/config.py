"""Benchmark configs: the TOML schema, validation and the embedded default.

A config is validated completely before any work starts: unknown keys, planners that
do not exist or take no such parameter, object patterns that match nothing and
missing files all raise :class:`handsim.errors.HandsimError` naming the culprit.

Schema (every key but ``objects`` and ``planners`` is optional)::

    name = "ycb_like"          # label written to the manifest
    objects = ["ycb:*", "pybullet:duck", "meshes/*.obj"]   # see handsim.bench.specs
    scale = 1.0                # object scale factor
    grasps = 5                 # grasps asked of each planner per (object, seed)
    seeds = [0, 1, 2]          # or an int n meaning 0 … n-1
    protocol = "disturb"       # validation protocol: "disturb", "lift" or "none"
    hand = "hand15"            # hand model: a folder of urdf/ (hand15, hand15a)
    demo = false               # render a GIF of the best grasp per object
    timeout_s = 900            # a trial running longer becomes an error row (local pool)
    sim = { disturb_time = 2.0 }   # SimConfig fields of the validation (and of the
                               # "-physics" planners' own checks); default: SimConfig()
    heldout = { runs = 3, pose_noise_m = 0.001, pose_noise_rad = 0.01745 }
                               # the top grasp of each trial re-validated with the palm
                               # perturbed, seeds no planner selects with
                               # (handsim.sim.robust); runs = 0 turns it off

    [[planners]]
    name = "synergy"           # registry name, "<name>-physics" or "module:Class"
    label = "synergy"          # column value in the tables (default: name)
    params = {}                # keyword arguments of the planner
    quick_params = {}          # overrides applied by --quick

    [quick]                    # what --quick changes (defaults shown)
    objects = []               # default: one object per recipe (shape family), at most 6
    grasps = 2
    seeds = [0]
"""

from __future__ import annotations

import copy
import logging
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from handsim import pipeline
from handsim.bench.specs import expand_objects
from handsim.errors import HandsimError
from handsim.hand import DEFAULT_HAND, check_hand_name
from handsim.sim import robust
from handsim.sim.config import SimConfig

log = logging.getLogger(__name__)

PROTOCOLS = ("disturb", "lift", "none")
TOP_KEYS = {
    "name",
    "objects",
    "scale",
    "grasps",
    "seeds",
    "protocol",
    "hand",
    "demo",
    "timeout_s",
    "sim",
    "heldout",
    "planners",
    "quick",
}
PLANNER_KEYS = {"name", "label", "params", "quick_params"}
HELDOUT_KEYS = ("runs", "pose_noise_m", "pose_noise_rad")
#: The held-out grading of a config without a ``heldout`` table.
HELDOUT_DEFAULT = {
    "runs": 3,
    "pose_noise_m": robust.POSE_NOISE_M,
    "pose_noise_rad": robust.POSE_NOISE_RAD,
}
QUICK_KEYS = {"objects", "grasps", "seeds"}
QUICK_MAX_OBJECTS = 6

#: The embedded default (``handsim bench`` with no config): six shape families, the
#: four planners, the synergy planner also with physics in the loop, anneal on a short
#: budget (300 steps; GraspIt!'s default is 70,000).
DEFAULT: dict[str, Any] = {
    "name": "default-quick",
    "objects": [
        "ycb:005_tomato_soup_can",
        "ycb:004_sugar_box",
        "ycb:055_baseball",
        "ycb:011_banana",
        "ycb:025_mug",
        "ycb:006_mustard_bottle",
    ],
    "grasps": 3,
    "seeds": [0, 1, 2],  # three seeds: rates with their spread, not single 0/1 values
    "protocol": "disturb",
    "demo": True,
    "planners": [
        {"name": "synergy"},
        {"name": "synergy-physics"},  # handsim.pipeline.PhysicsRanked around it
        {"name": "energy"},
        {"name": "anneal", "params": {"steps": 300}},
        {"name": "primitives"},  # seed 003: descriptor -> GP -> movement, placement searched
    ],
}


@dataclass(frozen=True)
class PlannerSpec:
    """One planner of a sweep: the label in the tables, the target and its parameters."""

    label: str
    target: str  #: registry name or "module:Class"
    params: dict[str, Any] = field(default_factory=dict)
    quick_params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "target": self.target,
            "params": dict(self.params),
            "quick_params": dict(self.quick_params),
        }


@dataclass(frozen=True)
class BenchConfig:
    """A validated benchmark config (see the module docstring for the TOML schema)."""

    name: str
    objects: tuple[str, ...]  #: expanded object specs, in order
    planners: tuple[PlannerSpec, ...]
    grasps: int = 5
    seeds: tuple[int, ...] = (0,)
    protocol: str = "disturb"
    hand: str = DEFAULT_HAND  #: the hand model (urdf/<hand>) every trial plans with
    demo: bool = False
    scale: float = 1.0
    timeout_s: float | None = None
    patterns: tuple[str, ...] = ()  #: the object patterns as written
    quick_objects: tuple[str, ...] = ()
    quick_grasps: int = 2
    quick_seeds: tuple[int, ...] = (0,)
    sim: dict[str, Any] = field(default_factory=dict)  #: SimConfig fields given
    heldout: dict[str, Any] = field(default_factory=lambda: dict(HELDOUT_DEFAULT))
    source: str = "<default>"
    is_quick: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict; the manifest stores it and ``--resume`` compares it."""
        return {
            "name": self.name,
            "source": self.source,
            "quick": self.is_quick,
            "patterns": list(self.patterns),
            "objects": list(self.objects),
            "planners": [p.to_dict() for p in self.planners],
            "sim": sim_config(self.sim).to_dict(),
            "heldout": dict(self.heldout),
            "grasps": self.grasps,
            "seeds": list(self.seeds),
            "protocol": self.protocol,
            "hand": self.hand,
            "demo": self.demo,
            "scale": self.scale,
            "timeout_s": self.timeout_s,
        }

    def sweep_dict(self) -> dict[str, Any]:
        """The part of :meth:`to_dict` that defines the rows (what resume must match)."""
        d = self.to_dict()
        for k in ("name", "source", "demo", "timeout_s", "patterns"):
            d.pop(k)
        for p in d["planners"]:
            p.pop("quick_params")
        return d


# ---------------------------------------------------------------- planners, sim
def sim_config(fields: dict[str, Any]) -> SimConfig:
    """The SimConfig of a config's ``sim`` table (unknown or bad fields raise)."""
    if not isinstance(fields, dict):
        raise HandsimError(f"sim must be a table of SimConfig fields, got {fields!r}")
    return SimConfig.from_dict(fields, where="sim")


def make_planner(target: str, params: dict[str, Any], sim: dict[str, Any] | None = None):
    """A planner from a registry name, ``"<name>-physics"`` or ``module:Class`` and its
    parameters (checked); a "-physics" planner validates with the ``sim`` fields."""
    if target.endswith(pipeline.PHYSICS_SUFFIX):
        return pipeline.get(target, sim=sim_config(sim or {}), **params)
    return pipeline.get(target, **params)


def _parse_planner(item: Any, index: int) -> PlannerSpec:
    where = f"planners[{index}]"
    if isinstance(item, str):
        item = {"name": item}
    if not isinstance(item, dict):
        raise HandsimError(f"{where} must be a table with a name, got {item!r}")
    unknown = sorted(set(item) - PLANNER_KEYS)
    if unknown:
        raise HandsimError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(PLANNER_KEYS)}")
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise HandsimError(f"{where}.name must be a planner name or 'module:Class', got {name!r}")
    params = item.get("params", {})
    quick_params = item.get("quick_params", {})
    for key, value in (("params", params), ("quick_params", quick_params)):
        if not isinstance(value, dict):
            raise HandsimError(f"{where}.{key} must be a table, got {value!r}")
    default_label = name.rsplit(":", 1)[-1].lower() if ":" in name else name
    label = item.get("label", default_label)
    if not isinstance(label, str) or not label or "," in label:
        raise HandsimError(
            f"{where}.label must be a non-empty string without commas, got {label!r}"
        )
    return PlannerSpec(
        label=label, target=name, params=dict(params), quick_params=dict(quick_params)
    )


def _check_planners(specs: list[PlannerSpec], sim: dict[str, Any]) -> None:
    """Build every planner once (``__init__`` does no work; parameters are checked)."""
    for spec in specs:
        for params in (spec.params, {**spec.params, **spec.quick_params}):
            make_planner(spec.target, dict(params), sim)
    labels = [s.label for s in specs]
    dupes = sorted({x for x in labels if labels.count(x) > 1})
    if dupes:
        raise HandsimError(f"planners: labels must be unique, got {dupes} twice; set label = ...")


def parse_heldout(value: Any) -> dict[str, Any]:
    """The ``heldout`` table, completed from :data:`HELDOUT_DEFAULT` and checked."""
    if not isinstance(value, dict):
        raise HandsimError(f"heldout must be a table {list(HELDOUT_KEYS)}, got {value!r}")
    unknown = sorted(set(value) - set(HELDOUT_KEYS))
    if unknown:
        raise HandsimError(f"heldout: unknown key(s) {unknown}; allowed: {list(HELDOUT_KEYS)}")
    out = {**HELDOUT_DEFAULT, **value}
    runs = out["runs"]
    if isinstance(runs, bool) or not isinstance(runs, int):
        raise HandsimError(f"heldout.runs must be an integer, got {runs!r}")
    try:
        robust.check_runs(runs)
    except HandsimError as exc:
        raise HandsimError(f"heldout.runs: {exc}") from None
    for key in ("pose_noise_m", "pose_noise_rad"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v < math.inf:
            raise HandsimError(f"heldout.{key} must be a number >= 0, got {v!r}")
        out[key] = float(v)
    if runs and out["pose_noise_m"] == 0 and out["pose_noise_rad"] == 0:
        raise HandsimError(
            "heldout: with no pose noise every held-out run repeats the graded verdict; "
            "give pose_noise_m or pose_noise_rad, or runs = 0"
        )
    return out


# ---------------------------------------------------------------- scalars
def _int(name: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise HandsimError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _seeds(name: str, value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(_int(name, value)))
    if not isinstance(value, list) or not value:
        raise HandsimError(f"{name} must be a non-empty list of integers or a count, got {value!r}")
    seeds = tuple(_int(f"{name}[{i}]", v, low=0) for i, v in enumerate(value))
    if len(set(seeds)) != len(seeds):
        raise HandsimError(f"{name} must not repeat a seed, got {list(seeds)}")
    return seeds


def parse_config(
    data: dict[str, Any], base_dir: Path | str = ".", source: str = "<dict>"
) -> BenchConfig:
    """Validate a config given as a dict (the parsed TOML)."""
    if not isinstance(data, dict):
        raise HandsimError(f"config must be a table, got {type(data).__name__}")
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise HandsimError(f"config: unknown key(s) {unknown}; allowed: {sorted(TOP_KEYS)}")
    base_dir = Path(base_dir)
    if "objects" not in data:
        raise HandsimError("config: 'objects' is required (a list of object specs or globs)")
    if "planners" not in data:
        raise HandsimError("config: 'planners' is required (a list of [[planners]] tables)")
    protocol = data.get("protocol", "disturb")
    if protocol not in PROTOCOLS:
        raise HandsimError(f"protocol must be one of {list(PROTOCOLS)}, got {protocol!r}")
    hand = check_hand_name(data.get("hand", DEFAULT_HAND))
    sim = dict(data.get("sim", {})) if isinstance(data.get("sim", {}), dict) else data["sim"]
    sim_config(sim)
    heldout = parse_heldout(data.get("heldout", {}))
    scale = data.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not scale > 0:
        raise HandsimError(f"scale must be a positive number, got {scale!r}")
    timeout = data.get("timeout_s")
    if timeout is not None and (
        isinstance(timeout, bool) or not isinstance(timeout, int | float) or not timeout > 0
    ):
        raise HandsimError(f"timeout_s must be a positive number of seconds, got {timeout!r}")
    demo = data.get("demo", False)
    if not isinstance(demo, bool):
        raise HandsimError(f"demo must be true or false, got {demo!r}")
    name = data.get("name", Path(source).stem if source.endswith(".toml") else "bench")
    if not isinstance(name, str):
        raise HandsimError(f"name must be a string, got {name!r}")
    planners_raw = data["planners"]
    if not isinstance(planners_raw, list) or not planners_raw:
        raise HandsimError(f"planners must be a non-empty list of tables, got {planners_raw!r}")
    quick_raw = data.get("quick", {})
    if not isinstance(quick_raw, dict):
        raise HandsimError(f"quick must be a table, got {quick_raw!r}")
    unknown = sorted(set(quick_raw) - QUICK_KEYS)
    if unknown:
        raise HandsimError(f"quick: unknown key(s) {unknown}; allowed: {sorted(QUICK_KEYS)}")

    # cheap checks first, then the ones that import planners and read catalogues
    grasps = _int("grasps", data.get("grasps", 5))
    seeds = _seeds("seeds", data.get("seeds", [0]))
    quick_grasps = _int("quick.grasps", quick_raw.get("grasps", min(2, grasps)))
    quick_seeds = _seeds("quick.seeds", quick_raw.get("seeds", list(seeds[:1])))
    specs = [_parse_planner(item, i) for i, item in enumerate(planners_raw)]
    patterns = data["objects"]
    objects = expand_objects(patterns, base_dir)
    quick_objects = (
        expand_objects(quick_raw["objects"], base_dir) if quick_raw.get("objects") else ()
    )
    _check_planners(specs, sim)
    return BenchConfig(
        name=name,
        objects=objects,
        planners=tuple(specs),
        grasps=grasps,
        seeds=seeds,
        protocol=protocol,
        hand=hand,
        demo=demo,
        scale=float(scale),
        timeout_s=None if timeout is None else float(timeout),
        patterns=tuple(patterns),
        quick_objects=tuple(quick_objects),
        quick_grasps=quick_grasps,
        quick_seeds=quick_seeds,
        sim=sim,
        heldout=heldout,
        source=source,
    )


def load_config(path: str | Path) -> BenchConfig:
    """Read and validate a TOML config file."""
    path = Path(path)
    if not path.is_file():
        raise HandsimError(f"config file {str(path)!r} not found")
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise HandsimError(f"config {str(path)!r} is not valid TOML: {exc}") from None
    return parse_config(data, base_dir=path.resolve().parent, source=str(path))


def default_config() -> BenchConfig:
    """The embedded quick comparison (:data:`DEFAULT`)."""
    return parse_config(copy.deepcopy(DEFAULT), source="<default>")


def _family(spec: str) -> str:
    if spec.startswith("ycb:"):
        from handsim.objects import catalogue

        return catalogue.find(spec.split(":", 1)[1]).recipe
    if spec.startswith("pybullet:random/"):
        return "pybullet:random"
    return spec


def quick(config: BenchConfig) -> BenchConfig:
    """The ``--quick`` version: fewer objects, grasps and seeds, planners' quick_params."""
    if config.is_quick:
        return config
    if config.quick_objects:
        objects = config.quick_objects
    else:
        seen: dict[str, str] = {}
        for spec in config.objects:
            seen.setdefault(_family(spec), spec)
        objects = tuple(seen.values())[:QUICK_MAX_OBJECTS]
    planners = tuple(
        replace(p, params={**p.params, **p.quick_params}, quick_params={}) for p in config.planners
    )
    return replace(
        config,
        objects=objects,
        planners=planners,
        grasps=config.quick_grasps,
        seeds=config.quick_seeds,
        is_quick=True,
    )
