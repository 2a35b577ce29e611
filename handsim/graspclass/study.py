"""``handsim graspclass evaluate``: classification, synergies and files in one call."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import handsim
from handsim.bench.manifest import git_commit, machine, now, versions
from handsim.graspclass import evaluate as ev
from handsim.graspclass import report
from handsim.graspclass.data import SPLITS, frame_set, select_types
from handsim.graspclass.jaxcpu import applied as xla_flags
from handsim.graspclass.jaxcpu import jax
from handsim.graspclass.models import MODELS
from handsim.graspclass.synergies import extract
from handsim.motion.trials import Trial
from handsim.numerics import info as numerics_info

log = logging.getLogger(__name__)


def evaluate_all(
    trials: Sequence[Trial],
    problems: dict[str, tuple[int, ...]],
    out: str | Path,
    splits: Sequence[str] = SPLITS,
    models: Sequence[str] = MODELS,
    seed: int = 0,
    stride: int = 5,
    cnn_params: dict | None = None,
    arguments: dict | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run :func:`handsim.graspclass.evaluate.run` and the synergy analysis (on every
    motion frame of the problems' types, every ``stride``-th) and write every file of
    :mod:`handsim.graspclass.report` into ``out``. Returns the summary rows and the
    synergy analysis."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started, t0 = now(), time.perf_counter()
    results = ev.run(trials, problems, splits, models, seed, stride, cnn_params, progress)
    types = sorted({t for ts in problems.values() for t in ts})
    analysis = extract(frame_set(select_types(trials, types), stride))
    paths = report.write_results(results, out)
    paths += report.write_synergies(analysis, out)
    subjects = sorted({t.subject for t in trials})
    header = (
        f"{len(trials)} trials of {len(subjects)} subjects; frames every {stride}th from the "
        f"movement onset; seed {seed}. Accuracies in %; `trial` = soft vote over the trial's "
        "motion frames (`first50`: its first 50 %). Synergies over every motion frame of "
        f"types {', '.join(map(str, types))}."
    )
    paths.append(report.write_summary_md(results, analysis, header, out))
    info = {
        "command": "handsim graspclass evaluate",
        "arguments": arguments or {},
        "problems": {k: list(v) for k, v in problems.items()},
        "splits": list(splits),
        "models": {r.model: r.params for r in results},
        "seed": seed,
        "stride": stride,
        "trials": len(trials),
        "subjects": subjects,
        "handsim": handsim.__version__,
        "versions": {**versions(), "jax": jax.__version__},
        "xla_flags_added": xla_flags,
        "numerics": numerics_info(),
        "git": git_commit(),
        "machine": machine(),
        "started": started,
        "elapsed_s": round(time.perf_counter() - t0, 1),
    }
    paths.append(report.write_manifest(info, out))
    log.info("wrote %d files to %s", len(paths), out)
    return {"summary": [r.row() for r in results], "synergies": analysis, "paths": paths}
