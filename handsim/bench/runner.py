"""The sweep: jobs → executor → trials.csv (appended, crash-safe) → tables, plots, manifest."""

from __future__ import annotations

import hashlib
import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from handsim import numerics
from handsim.bench import manifest, plots, summary, tables
from handsim.bench.config import BenchConfig
from handsim.bench.demos import write_demos
from handsim.bench.executor import DaskExecutor, LocalPool
from handsim.bench.jobs import Job, make_jobs
from handsim.bench.store import save_grasps
from handsim.errors import HandsimError
from handsim.report import write_report

log = logging.getLogger(__name__)

Progress = Callable[[int, int, Job | None, list[dict[str, Any]] | None], None]


@dataclass
class BenchResult:
    """Where the outputs went and what happened."""

    out_dir: Path
    n_jobs: int
    n_run: int  #: trials run now (the rest were finished by an earlier run)
    n_rows: int
    status: dict[str, int]  #: rows per status
    duration_s: float
    files: dict[str, Path] = field(default_factory=dict)
    summary: list[dict[str, Any]] = field(default_factory=list)


def _executor(workers: int | None, scheduler: str | None):
    if scheduler:
        if workers is not None:
            log.info("--workers is ignored with --scheduler (the cluster decides)")
        ex = DaskExecutor(scheduler)
        ex.check()
        return ex
    return LocalPool(workers)


def prepare_objects(config: BenchConfig) -> dict[str, dict[str, Any]]:
    """Load every object once in this process and make sure its decomposition exists
    (when the sweep simulates): one process computes a missing one, saying so on stderr
    (``GraspObject.decomposition_path``), before the workers start. Returns what the
    manifest records per object (mesh and decomposition hashes, their source)."""
    from handsim.objects import load

    out: dict[str, dict[str, Any]] = {}
    for spec in config.objects:
        try:
            obj = load(spec, scale=config.scale)
        except Exception as exc:  # the trial will report it as an error row
            out[spec] = {"error": " ".join(str(exc).split())}
            continue
        entry: dict[str, Any] = {"mesh_sha256": obj.mesh_hash}
        if config.protocol != "none":
            status = obj.decomposition_status()
            path = obj.decomposition_path
            entry.update(
                decomposition=status.reason if status.ready else "computed",
                decomposition_sha256=hashlib.sha256(path.read_bytes()).hexdigest(),
                decomposition_fidelity=obj.decomposition_fidelity.as_dict(),
            )
        out[spec] = entry
    return out


def run_bench(
    config: BenchConfig,
    out_dir: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Progress | None = None,
) -> BenchResult:
    """Run ``config``'s sweep into ``out_dir`` (see docs/bench.md for the outputs).

    ``resume`` continues a run in ``out_dir``: finished (object, planner, seed) trials
    are kept and skipped; the config must define the same sweep. Without it an
    existing trials.csv is an error (nothing is overwritten).
    """
    t_start = time.perf_counter()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise HandsimError(f"--out must be a folder, got the file {str(out)!r}")
    jobs = make_jobs(config)
    previous = _check_resume(config, out, resume)
    executor = _executor(workers, scheduler)
    out.mkdir(parents=True, exist_ok=True)
    todo, resumed = _resume_state(jobs, out / tables.TRIALS, previous)
    meta = _start_manifest(config, out, jobs, executor, previous, resumed)
    _sweep(jobs, todo, out, meta, executor, progress)
    rows, files, table = _write_outputs(config, out, jobs, workers, scheduler)
    status = Counter(r["status"] for r in rows)
    duration = time.perf_counter() - t_start
    meta.update(
        status="complete", ended=manifest.now(), n_rows=len(rows), rows_by_status=dict(status)
    )
    meta["runs"][-1].update(ended=meta["ended"], trials_run=len(todo), duration_s=duration)
    _finish_manifest(out, meta, files)
    try:  # the report is a view of the files above; a failure costs only the page
        files["report"] = write_report(out)
        _finish_manifest(out, meta, files)
    except Exception as exc:
        log.warning("report failed: %s: %s", type(exc).__name__, exc)
    return BenchResult(
        out_dir=out,
        n_jobs=len(jobs),
        n_run=len(todo),
        n_rows=len(rows),
        status=dict(status),
        duration_s=duration,
        files=files,
        summary=table,
    )


def _check_resume(config: BenchConfig, out: Path, resume: bool) -> dict[str, Any] | None:
    """The previous run's manifest when resuming (None for a new run); raises if an
    existing run would be overwritten or was another sweep."""
    trials_path = out / tables.TRIALS
    has_rows = trials_path.is_file() and trials_path.stat().st_size > 0
    if has_rows and not resume:
        raise HandsimError(
            f"{str(trials_path)!r} already exists: pass --resume to continue that run, "
            "or choose another --out"
        )
    if not has_rows:
        return None
    previous = manifest.read(out / manifest.MANIFEST) or {}
    if previous.get("sweep") not in (None, config.sweep_dict()):
        raise HandsimError(
            f"--resume: {str(out)!r} was started with a different sweep (objects, planners, "
            "parameters, grasps, seeds or protocol differ); use another --out"
        )
    return previous


def _resume_state(
    jobs: list[Job], trials_path: Path, previous: dict[str, Any] | None
) -> tuple[list[Job], dict[str, Any]]:
    """The jobs still to run and, when resuming, what was kept and discarded (said on
    stderr and recorded in the manifest)."""
    if previous is None:
        return list(jobs), {}
    repaired = tables.repair(trials_path)
    todo = [j for j in jobs if j.key not in repaired.done]
    n_done = len(jobs) - len(todo)
    resumed = {
        "previous_status": previous.get("status"),
        "kept_trials": n_done,
        "discarded": repaired.describe(),
        "rerun_trials": len(todo),
    }
    how = {
        "running": "the previous run stopped without finishing (killed?)",
        "interrupted": "the previous run was interrupted",
    }.get(resumed["previous_status"], "continuing an earlier run")
    message = f"resume: {how}; kept {n_done} finished trial(s), running {len(todo)}"
    if resumed["discarded"]:
        message += f"; discarded {resumed['discarded']}, which run again"
    log.warning(message)
    return todo, resumed


def _start_manifest(config, out, jobs, executor, previous, resumed) -> dict[str, Any]:
    earlier = previous or {}
    meta: dict[str, Any] = {
        "handsim_bench": 1,
        "status": "running",
        "config": config.to_dict(),
        "sweep": config.sweep_dict(),
        "seeds": list(config.seeds),
        "n_jobs": len(jobs),
        "executor": executor.describe(),
        "versions": manifest.versions(),
        "numerics": {"main": numerics.info(), "workers": []},
        "objects": prepare_objects(config),
        "git": manifest.git_commit(),
        "machine": manifest.machine(),
        "started": earlier.get("started", manifest.now()),
        "runs": [
            *earlier.get("runs", []),
            {"started": manifest.now(), **({"resume": resumed} if resumed else {})},
        ],
        "ended": None,
    }
    manifest.write(out / manifest.MANIFEST, meta)
    return meta


def _sweep(jobs, todo, out: Path, meta: dict[str, Any], executor, progress) -> None:
    """Run ``todo``, appending each trial's rows as it finishes (crash-safe)."""
    n_done = len(jobs) - len(todo)
    if progress:
        progress(n_done, len(jobs), None, None)
    counter = [n_done]
    worker_numerics: list[dict[str, Any]] = meta["numerics"]["workers"]

    with tables.TrialsWriter(out / tables.TRIALS) as writer:

        def on_result(job: Job, result: dict[str, Any]) -> None:
            try:
                save_grasps(out, job.key, result.get("grasps") or [])
            except OSError as exc:
                log.warning("%s: cannot save grasps: %s", job.describe(), exc)
            writer.write_trial(result["rows"])
            seen = result.get("numerics")
            if seen and seen not in worker_numerics:
                worker_numerics.append(seen)
                if not seen.get("pinned"):
                    log.warning(
                        "a worker runs with its machine's own BLAS/NumPy kernels (%s): "
                        "its results may differ in the last bits on another CPU",
                        seen.get("blas"),
                    )
            counter[0] += 1
            if progress:
                progress(counter[0], len(jobs), job, result["rows"])

        try:
            executor.run(todo, on_result)
        except BaseException:
            meta["status"] = "interrupted"
            meta["runs"][-1]["ended"] = manifest.now()
            manifest.write(out / manifest.MANIFEST, meta)
            raise


def _write_outputs(config, out: Path, jobs, workers, scheduler):
    """trials.csv sorted, the summaries, plots and demos: (rows, files, summary)."""
    trials_path = out / tables.TRIALS
    order = {j.key: j.index for j in jobs}
    rows = tables.sort_rows(tables.read_trials(trials_path), order)
    tables.write_sorted(trials_path, rows, order)
    planners = [p.label for p in config.planners]
    sim_on = config.protocol != "none"
    table = summary.summarise(rows, planners, config.objects, sim_on)
    files = {
        "trials": trials_path,
        "summary_csv": out / "summary.csv",
        "summary_md": out / "summary.md",
        "manifest": out / manifest.MANIFEST,
    }
    summary.write_csv(files["summary_csv"], table)
    notes = [
        f"config: {config.source} ({len(config.objects)} objects × {len(planners)} planners × "
        f"{len(config.seeds)} seeds, {config.grasps} grasps each, protocol {config.protocol})",
        f"trials.csv: {len(rows)} rows; medians over grasps, success rates over trials",
    ]
    summary.write_markdown(files["summary_md"], table, f"handsim bench: {config.name}", notes)
    try:
        for path in plots.write_plots(out, rows, table, planners, sim_on):
            files[path.stem] = path
    except Exception as exc:  # plots are a view; the tables are the result
        log.warning("plots failed: %s", exc)
    if config.demo:
        n_workers = workers or (1 if scheduler else LocalPool().workers)
        for path in write_demos(out, rows, config, workers=n_workers):
            files[f"demo {path.parent.name}"] = path
    return rows, files, table


def _finish_manifest(out: Path, meta: dict[str, Any], files: dict[str, Path]) -> None:
    meta["files"] = sorted(str(p.relative_to(out)) for p in files.values())
    manifest.write(out / manifest.MANIFEST, meta)
