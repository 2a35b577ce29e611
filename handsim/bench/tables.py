"""trials.csv: the columns, the crash-safe appender, resume and the final sorted table.

Rows are appended in completion order while the sweep runs; each trial's rows go out
as one ``write`` followed by ``fsync``, so a killed run keeps every finished trial. A
kill can still cut the last write short: :func:`repair` drops a trailing partial line
and any trial whose rows are not all there (``n_grasps`` says how many it wrote). When
the sweep completes, the table is rewritten sorted by job order and rank (atomically,
through a temporary file), so the same config and seeds give the same file whatever the
completion order, timing columns aside.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from handsim.errors import HandsimError

#: trials.csv columns, in order. One row per (object, planner, seed, rank); a trial
#: without grasps writes one row with rank -1. Units in the names; times in seconds.
COLUMNS = (
    "object",
    "planner",
    "seed",
    "rank",
    "status",  # ok | no_grasp | error
    "error",  # the reason (no_grasp) or the exception (error), one line
    "n_grasps",  # grasps the planner returned in this trial (rows written = max(1, n))
    "object_family",
    "force_closure",
    "epsilon_l1",
    "epsilon_soc",
    "gws_volume",
    "closure_margin",
    "n_contacts",
    "max_penetration_mm",  # deepest hand-object penetration of the planned pose
    "min_grip_force_n",
    "synergy_feasible",
    "synergy_margin_n",
    "sim_status",  # ok | rejected | error | off
    "sim_success",
    "sim_reason",
    "sim_max_disp_mm",
    "sim_max_rot_deg",
    "sim_max_penetration_mm",
    "sim_n_contacts",
    "heldout_runs",  # perturbed re-validations of the top grasp (rank 0 only)
    "heldout_success_rate",  # the fraction of them that held (handsim.sim.robust)
    "plan_time_s",  # the whole plan() call of the trial (same on each of its rows)
    "eval_time_s",  # quality.evaluate of this grasp (0 when the planner filled metrics)
    "sim_time_s",  # wall time of sim.validate of this grasp
    "heldout_time_s",  # wall time of its held-out validations
)
TIMING_COLUMNS = ("plan_time_s", "eval_time_s", "sim_time_s", "heldout_time_s")
#: Columns a trials.csv written before the held-out grading lacks (still readable).
ADDED_COLUMNS = ("heldout_runs", "heldout_success_rate", "heldout_time_s")
KEY_COLUMNS = ("object", "planner", "seed")
TRIALS = "trials.csv"


def format_value(value: Any) -> str:
    """CSV text of a value: empty for None/NaN, repr for floats (exact round trip)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value).replace("\r", " ").replace("\n", " ")


def encode_rows(rows: Iterable[dict[str, Any]], header: bool = False) -> bytes:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if header:
        writer.writerow(COLUMNS)
    for row in rows:
        unknown = set(row) - set(COLUMNS)
        if unknown:
            raise HandsimError(f"trial row has unknown column(s) {sorted(unknown)}")
        writer.writerow([format_value(row.get(c)) for c in COLUMNS])
    return buf.getvalue().encode("utf-8")


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


class TrialsWriter:
    """Appends trials' rows to ``path``: one write + fsync per trial."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if os.fstat(self._fd).st_size == 0:
            self._commit(encode_rows([], header=True))

    def _commit(self, data: bytes) -> None:
        _write_all(self._fd, data)
        os.fsync(self._fd)

    def write_trial(self, rows: Sequence[dict[str, Any]]) -> None:
        self._commit(encode_rows(rows))

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> TrialsWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def parse_rows(text: str) -> list[dict[str, str]]:
    """Rows of a trials.csv text; the header must be :data:`COLUMNS` (or the earlier
    layout without :data:`ADDED_COLUMNS`, whose rows get them empty)."""
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    older = tuple(c for c in COLUMNS if c not in ADDED_COLUMNS)
    if tuple(header) not in (COLUMNS, older):
        raise HandsimError(
            f"trials.csv header does not match this handsim version's columns "
            f"(got {len(header)} columns: {header[:4]}...); use a new --out folder"
        )
    blank = dict.fromkeys(COLUMNS, "")
    n = len(header)
    return [{**blank, **dict(zip(header, r, strict=True))} for r in reader if len(r) == n]


def key_of(row: dict[str, Any]) -> tuple[str, str, int]:
    return (row["object"], row["planner"], int(row["seed"]))


def complete_trials(rows: list[dict[str, str]]) -> tuple[list[dict[str, str]], set]:
    """Keep the trials whose rows are all present (``max(1, n_grasps)`` distinct ranks)."""
    groups: dict[tuple, list[dict[str, str]]] = {}
    for row in rows:
        groups.setdefault(key_of(row), []).append(row)
    kept, done = [], set()
    for key, group in groups.items():
        expected = max(1, int(group[0]["n_grasps"] or 0))
        ranks = {r["rank"] for r in group}
        if len(group) == expected and len(ranks) == expected:
            kept.extend(group)
            done.add(key)
    return kept, done


def read_trials(path: str | Path) -> list[dict[str, str]]:
    """The complete rows of a trials.csv (partial last line and partial trials dropped)."""
    text = Path(path).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return complete_trials(parse_rows(text))[0]


@dataclass(frozen=True)
class Repaired:
    """What :func:`repair` kept and discarded of an interrupted run's trials.csv."""

    done: set  #: keys of the complete trials kept
    partial_line: bool  #: the file ended in the middle of a row (dropped)
    incomplete: tuple[tuple, ...]  #: keys of trials with only some of their rows (dropped)
    dropped_rows: int  #: complete rows dropped with those trials

    def describe(self) -> str:
        """One sentence for the log, or "" when nothing was discarded."""
        parts = []
        if self.partial_line:
            parts.append("a partly written last line")
        if self.incomplete:
            keys = ", ".join(f"{o} × {p} × seed {s}" for o, p, s in self.incomplete)
            parts.append(
                f"{self.dropped_rows} row(s) of {len(self.incomplete)} unfinished trial(s) ({keys})"
            )
        return " and ".join(parts)


def repair(path: str | Path) -> Repaired:
    """Before resuming: rewrite ``path`` keeping only complete trials."""
    path = Path(path)
    raw = path.read_text(encoding="utf-8")
    text = raw[: raw.rfind("\n") + 1] if raw and not raw.endswith("\n") else raw
    every = parse_rows(text)
    rows, done = complete_trials(every)
    incomplete = tuple(dict.fromkeys(key_of(r) for r in every if key_of(r) not in done))
    clean = encode_rows(rows, header=True)
    if clean != raw.encode("utf-8"):
        write_atomic(path, clean)
    return Repaired(done, text != raw, incomplete, len(every) - len(rows))


def write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def sort_rows(rows: list[dict[str, Any]], order: dict[tuple, int]) -> list[dict[str, Any]]:
    """Job order (``order[key]``; keys not in the sweep last, by key), then rank."""
    big = len(order)

    def sort_key(row):
        key = key_of(row)
        return (order.get(key, big), "" if key in order else key, int(row["rank"]))

    return sorted(rows, key=sort_key)


def write_sorted(path: str | Path, rows: list[dict[str, Any]], order: dict[tuple, int]) -> None:
    write_atomic(Path(path), encode_rows(sort_rows(rows, order), header=True))


def drop_timing(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the timing columns (what must be equal between runs)."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]
