"""manifest.json: config, seeds, versions, git commit, machine, start and end time."""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from handsim.pool import default_workers

MANIFEST = "manifest.json"
#: Every installed distribution whose version can change a result (the solvers cvxpy
#: calls, the libraries trimesh uses for queries), then those that only draw or schedule.
DEPENDENCIES = (
    "numpy",
    "scipy",
    "pybullet",
    "trimesh",
    "manifold3d",
    "rtree",
    "python-fcl",
    "cvxpy",
    "clarabel",
    "highspy",
    "osqp",
    "scs",
    "scikit-learn",
    "threadpoolctl",
    "networkx",
    "pillow",
    "matplotlib",
    "tqdm",
    "dask",
    "distributed",
)


def now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def versions() -> dict[str, str | None]:
    import handsim

    out: dict[str, str | None] = {
        "handsim": handsim.__version__,
        "python": platform.python_version(),
    }
    for name in DEPENDENCIES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit() -> dict[str, Any] | None:
    """HEAD of the checkout handsim runs from (None outside a git checkout)."""
    repo = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if head.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": head.stdout.strip(), "dirty": bool(dirty.stdout.strip())}


def machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": default_workers(),
        "platform": platform.platform(),
        "hostname": platform.node(),
    }


def read(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def write(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
