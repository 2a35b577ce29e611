"""handsim: grasp planning, analysis and physics validation for a synergy-driven hand.

The public entry points are re-exported here lazily so that ``import handsim`` stays
cheap (no PyBullet, cvxpy or trimesh import until a feature is used).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "Hand": "handsim.hand",
    "load_hand": "handsim.hand",
    "SynergyBasis": "handsim.synergy",
}

__all__ = ["Hand", "SynergyBasis", "__version__", "load_hand"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'handsim' has no attribute {name!r}")
