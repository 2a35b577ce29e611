"""The journal of an unfinished build: one JSON line per finished task, beside the
output, so a crash or Ctrl-C loses nothing and the same command resumes from it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class Journal:
    """Finished tasks of a build whose settings are ``key`` (a JSON-able dict); tasks
    journalled under other settings are not reused.

    A task is a tuple of JSON scalars (e.g. (object, seed)); its rows any JSON value.
    """

    def __init__(self, path: Path, key: dict[str, Any]):
        self.path = Path(path)
        self.key = key

    def read(self) -> dict[tuple, Any]:
        done: dict[tuple, Any] = {}
        if not self.path.exists():
            return done
        for line in self.path.read_text().splitlines():
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:  # a line cut by the crash
                continue
            if entry.get("key") == self.key and "task" in entry:  # older layouts: run again
                done[tuple(entry["task"])] = entry["rows"]
        return done

    def add(self, task: tuple, rows: Any) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        entry = {"key": self.key, "task": list(task), "rows": rows}
        with self.path.open("a") as f:
            f.write(json.dumps(entry) + "\n")

    def finish(self) -> None:
        """The build is written: the journal goes."""
        self.path.unlink(missing_ok=True)
