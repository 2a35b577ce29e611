"""Grasps as JSON: everything in a Grasp, arrays as lists, units in key names.

The schema extends the one ``handsim simulate`` reads (handsim.sim.grasp_io): the keys
``world_from_palm``, ``q``, ``z``, ``world_from_pregrasp``, ``object`` and ``planner``
are the same, so a file written by ``handsim plan --out`` can be simulated directly.
Added keys::

    "rank": 0,                          # 0 = best
    "status": "ok", "reason": "",
    "params": {...},                    # the planner's hyper-parameters
    "stage_times_s": {"pre_grasp": ..., "contact": ..., "force_closure": ...},
    "contacts": {"points": [...], "normals": [...], "links": [...], "keypoints": [...],
                 "mu": 0.6, "model": [...], "torsion": 0.002},   # m, inward normals
    "metrics": {...},                   # QualityReport.to_dict(): trials.csv names
    "trace": [{"stage": "pre_grasp", "world_from_palm": ..., "q": ..., "z": ...,
               "scores": {...}, "time_s": ...}, ...]
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from handsim.sim.grasp_io import grasp_to_dict as _sim_dict
from planners.grasp import Grasp


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def grasp_to_dict(grasp: Grasp, rank: int = 0) -> dict[str, Any]:
    """The JSON form of one grasp (see the module docstring)."""
    out = _sim_dict(grasp)
    out["rank"] = rank
    out["status"] = grasp.status
    out["reason"] = grasp.reason
    out["params"] = _jsonable(grasp.params)
    out["stage_times_s"] = _jsonable(grasp.stage_times)
    if grasp.contacts is not None:
        out["contacts"] = _jsonable(grasp.contacts.to_dict())
    if grasp.metrics is not None:
        out["metrics"] = _jsonable(grasp.metrics.to_dict())
    out["trace"] = [
        {
            "stage": r.stage,
            "world_from_palm": _jsonable(r.world_from_palm),
            "q": _jsonable(r.q),
            "z": _jsonable(r.z),
            "scores": _jsonable(r.scores),
            "time_s": r.time_s,
        }
        for r in grasp.trace
    ]
    return _jsonable(out)


def write_grasps(path: str | Path, grasps: list[Grasp]) -> Path:
    """Write grasps (best first) as a JSON list."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = [grasp_to_dict(g, rank) for rank, g in enumerate(grasps)]
    path.write_text(json.dumps(data, indent=1))
    return path
