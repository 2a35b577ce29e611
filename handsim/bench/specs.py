"""Expanding the object patterns of a benchmark config into object specs.

A pattern is one of

* ``ycb:<name>`` / ``ycb:<glob>`` — catalogue objects by YCB id, id number or name
  (``ycb:025_mug``, ``ycb:025``, ``ycb:mug``); a glob (``ycb:*``, ``ycb:0[0-1]*``)
  matches ids and names, in catalogue order;
* ``pybullet:<name>`` — a model shipped in ``pybullet_data`` that
  :func:`handsim.objects.load` knows (``pybullet:duck``, ``pybullet:*``);
  ``pybullet:random/000-099`` is the range of ``random_urdfs`` 000 … 099;
* a mesh file path or a glob of paths (relative paths are taken relative to the
  config file's folder).

Every pattern must name at least one existing object; the error names the pattern.
"""

from __future__ import annotations

import fnmatch
import glob
import re
from pathlib import Path

from handsim.errors import HandsimError

_GLOB_CHARS = re.compile(r"[*?\[]")
_RANGE = re.compile(r"^(?P<prefix>.*?)(?P<lo>\d+)-(?P<hi>\d+)$")


def is_glob(text: str) -> bool:
    return bool(_GLOB_CHARS.search(text))


def _catalogue():
    from handsim.objects import catalogue

    return catalogue


def expand_ycb(pattern: str) -> list[str]:
    """``ycb:<name or glob>`` -> ``["ycb:<ycb_id>", ...]``."""
    cat = _catalogue()
    body = pattern.split(":", 1)[1]
    if not is_glob(body):
        try:
            return [cat.find(body).spec]
        except HandsimError as exc:
            raise HandsimError(f"objects: {pattern!r}: {exc}") from None
    body_n = body.lower()
    out = [
        e.spec
        for e in cat.entries()
        if any(fnmatch.fnmatchcase(n, body_n) for n in (e.ycb_id, e.key, e.ycb_id.split("_")[0]))
    ]
    if not out:
        known = ", ".join(e.ycb_id for e in cat.entries())
        raise HandsimError(f"objects: glob {pattern!r} matches no catalogue object; known: {known}")
    return out


def pybullet_data_dir() -> Path:
    try:
        import pybullet_data
    except ImportError as exc:  # pragma: no cover - pybullet is a dependency
        raise HandsimError(
            "objects: pybullet: specs need pybullet_data (pip install pybullet)"
        ) from exc
    return Path(pybullet_data.getDataPath())


def pybullet_models() -> dict[str, str]:
    """``pybullet:<name>`` -> file in pybullet_data, as handsim.objects.load knows them."""
    try:
        from handsim.objects.loader import PYBULLET_OBJECTS
    except ImportError:  # pragma: no cover - the loader ships with handsim
        return {}
    return dict(PYBULLET_OBJECTS)


def pybullet_file(name: str) -> Path | None:
    """The pybullet_data file behind ``pybullet:<name>`` (None if there is none)."""
    root = pybullet_data_dir()
    m = re.fullmatch(r"random/(\d{1,3})", name)
    if m:
        nnn = f"{int(m.group(1)):03d}"
        path = root / "random_urdfs" / nnn / f"{nnn}.urdf"
    elif name in pybullet_models():
        path = root / pybullet_models()[name]
    else:
        return None
    return path if path.is_file() else None


def expand_pybullet(pattern: str) -> list[str]:
    """``pybullet:<name>``, ``pybullet:<glob>`` or ``pybullet:random/AAA-BBB`` -> specs."""
    body = pattern.split(":", 1)[1]
    m = _RANGE.match(body)
    if m:
        lo, hi = int(m["lo"]), int(m["hi"])
        if hi < lo:
            raise HandsimError(f"objects: range {pattern!r} must go up, got {lo} > {hi}")
        width = len(m["lo"])
        names = [f"{m['prefix']}{i:0{width}d}" for i in range(lo, hi + 1)]
    elif is_glob(body):
        names = sorted(n for n in pybullet_models() if fnmatch.fnmatchcase(n, body))
        if not names:
            raise HandsimError(
                f"objects: glob {pattern!r} matches no pybullet model; known: "
                f"{sorted(pybullet_models())} and random/000-999"
            )
    else:
        names = [body]
    for name in names:
        if pybullet_file(name) is None:
            raise HandsimError(
                f"objects: {pattern!r}: pybullet_data has no model {name!r}; known: "
                f"{sorted(pybullet_models())} and random/NNN (000-999)"
            )
    return [f"pybullet:{n}" for n in names]


def expand_paths(pattern: str, base_dir: Path) -> list[str]:
    path = Path(pattern).expanduser()
    if not path.is_absolute():
        path = base_dir / path
    if is_glob(pattern):
        out = sorted(p for p in glob.glob(str(path), recursive=True) if Path(p).is_file())
        if not out:
            raise HandsimError(f"objects: glob {pattern!r} matches no file (looked in {path})")
        return out
    if not path.is_file():
        raise HandsimError(f"objects: file {pattern!r} not found (looked for {path})")
    return [str(path)]


def expand_objects(patterns: list[str], base_dir: Path) -> tuple[str, ...]:
    """All object specs of ``patterns``, in order, duplicates dropped."""
    if isinstance(patterns, str) or not isinstance(patterns, list) or not patterns:
        raise HandsimError(f"objects must be a non-empty list of specs, got {patterns!r}")
    out: dict[str, None] = {}
    for pattern in patterns:
        if not isinstance(pattern, str) or not pattern.strip():
            raise HandsimError(f"objects: every entry must be a non-empty string, got {pattern!r}")
        pattern = pattern.strip()
        if pattern.startswith("ycb:"):
            specs = expand_ycb(pattern)
        elif pattern.startswith("pybullet:"):
            specs = expand_pybullet(pattern)
        else:
            specs = expand_paths(pattern, base_dir)
        out.update(dict.fromkeys(specs))
    return tuple(out)
