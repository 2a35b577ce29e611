"""The glove trials' objects and their planned hand placements (a cached fixture with
provenance, ``handsim/glove/data/grasps.json``, built by
``benchmarks/build_glove_grasps.py``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from handsim.errors import HandsimError

GLOVE_OBJECTS = (
    ("ycb:006_mustard_bottle", "bottle", "cylinder"),
    ("ycb:005_tomato_soup_can", "jar", "cylinder"),
    ("ycb:007_tuna_fish_can", "tape", "tip"),
    ("ycb:009_gelatin_box", "small box", "tip"),
    ("ycb:058_golf_ball", "small ball", "tip"),
    ("ycb:043_phillips_screwdriver", "screwdriver", "tripod"),
    ("ycb:040_large_marker", "pen", "tripod"),
    ("ycb:008_pudding_box", "flat box", "lateral"),
    ("ycb:025_mug", "bowl", "lateral"),
    ("ycb:056_tennis_ball", "ball", "sphere"),
)


# --- planned grasps (the cached fixture) -----------------------------------------------


@dataclass(frozen=True)
class PlacedGrasp:
    """A planned hand placement (object frame, COM at the origin; m, rad)."""

    object_from_palm: np.ndarray
    q: np.ndarray
    object_from_pregrasp: np.ndarray | None = None
    q_pregrasp: np.ndarray | None = None
    contact_links: tuple[str, ...] = ()
    object_spec: str = ""
    index: int = 0
    planner_lift_success: bool | None = None  # the planner's own position-control lift check


@dataclass(frozen=True)
class GloveObject:
    spec: str
    role: str
    grasp_type: str
    grasps: tuple[PlacedGrasp, ...]


def default_grasps_path() -> Path:
    return Path(str(resources.files("handsim.glove") / "data" / "grasps.json"))


def load_grasps(path=None) -> tuple[dict, list[GloveObject]]:
    """(provenance, objects) from a grasps file of benchmarks/build_glove_grasps.py."""
    path = Path(path) if path is not None else default_grasps_path()
    if not path.is_file():
        raise HandsimError(
            f"glove grasps file {str(path)!r} does not exist "
            "(build it with python benchmarks/build_glove_grasps.py)"
        )
    data = json.loads(path.read_text())
    out = []
    for entry in data.get("objects", []):
        grasps = []
        for i, g in enumerate(entry["grasps"]):
            pre = g.get("object_from_pregrasp")
            qp = g.get("q_pregrasp")
            grasps.append(
                PlacedGrasp(
                    np.asarray(g["object_from_palm"], float),
                    np.asarray(g["q"], float),
                    None if pre is None else np.asarray(pre, float),
                    None if qp is None else np.asarray(qp, float),
                    tuple(g.get("contact_links", ())),
                    entry["object"],
                    i,
                    g.get("planner_lift_success"),
                )
            )
        out.append(GloveObject(entry["object"], entry["role"], entry["grasp_type"], tuple(grasps)))
    return data.get("provenance", {}), out
