"""Locate the data shipped with handsim (hand models, object catalogue).

In an installed wheel the top-level folders ``urdf/`` and ``objects/`` live inside the
package as ``handsim._assets.urdf`` and ``handsim._assets.objects``; in a source
checkout run without installation they sit next to the ``handsim`` package. Both are
found through the package, never through the working directory.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from handsim.errors import AssetError

_FOLDERS = ("urdf", "objects")


def asset_dir(folder: str) -> Path:
    """Return the directory of a shipped data folder (``"urdf"`` or ``"objects"``)."""
    if folder not in _FOLDERS:
        raise AssetError(f"folder must be one of {_FOLDERS}, got {folder!r}")
    try:
        root = importlib.resources.files(f"handsim._assets.{folder}")
        path = Path(str(root))
        if path.is_dir():
            return path
    except ModuleNotFoundError:
        pass
    path = Path(__file__).resolve().parent.parent / folder
    if not path.is_dir():
        raise AssetError(f"handsim data folder {folder!r} not found (looked in {path})")
    return path
