"""GIF demos of the best grasp per object (``demo = true``), rendered by handsim.sim.demo.

The best grasp of an object, over planners and seeds: physics success first, then
force closure, then the larger ε (L1), then sweep order. Its grasp is read back from
``grasps/<trial>.json`` and rendered in a separate process (a rendering crash loses
the demo, never the tables) into ``demos/<object>/demo.gif`` with its frames and
result.json.
"""

from __future__ import annotations

import concurrent.futures
import logging
import re
from pathlib import Path
from typing import Any

from handsim.bench.executor import PRELOAD
from handsim.pool import process_pool

log = logging.getLogger(__name__)

DEMOS_DIR = "demos"
SIZE = (640, 480)


def _float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("-inf")


def best_rows(rows: list[dict[str, Any]], objects) -> dict[str, dict[str, Any]]:
    """object spec -> its best grasp row (rows already in sweep order)."""
    best: dict[str, tuple] = {}
    for i, r in enumerate(rows):
        if int(r["rank"]) < 0 or r["status"] != "ok":
            continue
        score = (
            str(r.get("sim_success")) == "True",
            r.get("sim_status") not in ("rejected", "error"),  # a rejected pose shows nothing
            str(r.get("force_closure")) == "True",
            _float(r.get("epsilon_l1")),
            -i,
        )
        if r["object"] not in best or score > best[r["object"]][0]:
            best[r["object"]] = (score, r)
    return {o: best[o][1] for o in objects if o in best}


def object_slug(spec: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", spec).strip("_")[-100:]


def render_one(out_dir: str, row: dict[str, Any], scale: float, protocol: str) -> str:
    """Render one demo (runs in a worker process); returns the GIF path."""
    from handsim.bench.store import load_grasp
    from handsim.bench.trial import get_hand, get_object
    from handsim.sim.demo import run_demo

    out = Path(out_dir)
    key = (row["object"], row["planner"], int(row["seed"]))
    grasp = load_grasp(out, key, int(row["rank"]))
    folder = out / DEMOS_DIR / object_slug(row["object"])
    try:
        result = run_demo(
            get_hand(),
            get_object(row["object"], scale),
            grasp,
            folder,
            protocol=protocol,
            size=SIZE,
            seed=key[2],
            object_spec=row["object"],
        )
    except BaseException:
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
        raise
    return str(result.gif)


def write_demos(out_dir: Path, rows: list[dict[str, Any]], config, workers: int = 1) -> list[Path]:
    """Render the best grasp of every object that has one; returns the GIF paths."""
    best = best_rows(rows, config.objects)
    if not best:
        log.warning("demo: no object has a grasp to render")
        return []
    protocol = "disturb" if config.protocol == "none" else config.protocol
    out = []
    with process_pool(workers, PRELOAD) as pool:
        futures = {
            pool.submit(render_one, str(out_dir), row, config.scale, protocol): spec
            for spec, row in best.items()
        }
        for fut in concurrent.futures.as_completed(futures):
            try:
                out.append(Path(fut.result()))
            except Exception as exc:  # a demo is optional; say why it is missing
                log.warning("demo of %s failed: %s: %s", futures[fut], type(exc).__name__, exc)
    return sorted(out)
