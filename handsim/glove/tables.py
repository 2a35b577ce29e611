"""Column tables (dict of equal-length numpy arrays) and their CSV form.

In memory every column is SI and its name ends with its unit (``motor_m``,
``theta_rad``, ``force_n``, ``time_s``). In CSV files, metres are written as
millimetres and radians as degrees, with the column renamed accordingly
(``motor_mm``, ``theta_deg``); :func:`read_csv` converts back. Text columns
(``split``) stay as they are.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from handsim.errors import HandsimError

Table = dict[str, np.ndarray]

#: in-memory suffix -> (CSV suffix, scale from SI to the CSV unit)
_EDGE_UNITS = {"_m": ("_mm", 1000.0), "_rad": ("_deg", 180.0 / np.pi), "_mps": ("_mmps", 1000.0)}


def _csv_name(name: str) -> tuple[str, float]:
    for suffix, (out, scale) in _EDGE_UNITS.items():
        if name.endswith(suffix):
            return name[: -len(suffix)] + out, scale
    return name, 1.0


def _si_name(name: str) -> tuple[str, float]:
    for suffix, (out, scale) in _EDGE_UNITS.items():
        if name.endswith(out):
            return name[: -len(out)] + suffix, 1.0 / scale
    return name, 1.0


def check_table(table: Mapping[str, np.ndarray], required=()) -> int:
    """Number of rows; raises when columns differ in length or a required one is missing."""
    missing = [c for c in required if c not in table]
    if missing:
        raise HandsimError(f"table is missing column(s) {missing}; has {sorted(table)}")
    lengths = {len(np.asarray(v)) for v in table.values()}
    if len(lengths) > 1:
        raise HandsimError(f"table columns must have equal lengths, got {sorted(lengths)}")
    return lengths.pop() if lengths else 0


def concat(tables) -> Table:
    """Row-wise concatenation of tables with the same columns."""
    tables = [t for t in tables if t]
    if not tables:
        return {}
    keys = list(tables[0])
    for t in tables[1:]:
        if list(t) != keys:
            raise HandsimError(f"tables must share columns, got {keys} and {list(t)}")
    return {k: np.concatenate([np.asarray(t[k]) for t in tables]) for k in keys}


def select(table: Mapping[str, np.ndarray], mask) -> Table:
    mask = np.asarray(mask)
    return {k: np.asarray(v)[mask] for k, v in table.items()}


def write_csv(path, table: Mapping[str, np.ndarray], digits: int = 6) -> Path:
    """Write with a header row; m -> mm and rad -> deg (renamed), floats to ``digits``."""
    n = check_table(table)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names, cols = [], []
    for name, values in table.items():
        out, scale = _csv_name(name)
        values = np.asarray(values)
        names.append(out)
        if values.dtype.kind == "f":
            cols.append([f"{v:.{digits}g}" for v in values * scale])
        elif values.dtype.kind in "iub":
            cols.append([str(int(v)) for v in values])
        else:
            cols.append([str(v) for v in values])
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for i in range(n):
            writer.writerow([c[i] for c in cols])
    return path


def read_csv(path) -> Table:
    """Read a table written by :func:`write_csv` back into SI columns."""
    path = Path(path)
    if not path.is_file():
        raise HandsimError(f"table file {str(path)!r} does not exist")
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise HandsimError(f"table file {str(path)!r} is empty")
    header, body = rows[0], rows[1:]
    out: Table = {}
    for j, name in enumerate(header):
        raw = [r[j] for r in body]
        si, scale = _si_name(name)
        try:
            values = np.array([float(v) for v in raw])
            if si == name and all(v.lstrip("-").isdigit() for v in raw) and raw:
                values = values.astype(int)
            else:
                values = values * scale
        except ValueError:
            values = np.array(raw)
        out[si] = values
    return out


def markdown_table(rows: list[dict], columns: list[str] | None = None, digits: int = 3) -> str:
    """A GitHub markdown table of dict rows (floats rounded to ``digits``)."""
    if not rows:
        return ""
    columns = columns or list(rows[0])

    def fmt(v):
        if isinstance(v, float | np.floating):
            return f"{v:.{digits}f}" if abs(v) < 1e4 else f"{v:.3g}"
        return str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"
