"""One self-contained HTML page of a benchmark run (``handsim report RUN_DIR``).

It reads what ``handsim bench`` wrote — manifest.json, summary.csv, trials.csv, the
PNG plots, grasps/*.json and demos/<object>/ — and embeds all of it (images as base64,
the 3-D view's meshes as GLB, three.js inline), so the file opens offline anywhere.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from handsim.bench.store import grasps_path
from handsim.errors import HandsimError
from handsim.grasp import Grasp, read_grasps

log = logging.getLogger(__name__)

REPORT = "report.html"
#: Grasps shown per (object, planner): the best ranks first, then seeds.
TOP = 3
#: trials.csv rows shown in the page's full table (the file has them all).
MAX_TRIAL_ROWS = 3000

#: (column, label, unit) of a grasp card; labels are trials.csv names.
CARD_METRICS = (
    ("epsilon_l1", "epsilon_l1", ""),
    ("epsilon_soc", "epsilon_soc", ""),
    ("gws_volume", "gws_volume", ""),
    ("n_contacts", "n_contacts", ""),
    ("min_grip_force_n", "min_grip_force_n", "N"),
    ("synergy_feasible", "synergy_feasible", ""),
    ("max_penetration_mm", "max_penetration_mm", "mm"),
    ("sim_max_disp_mm", "sim_max_disp_mm", "mm"),
    ("sim_max_rot_deg", "sim_max_rot_deg", "deg"),
    ("plan_time_s", "plan_time_s", "s"),
)

#: progress(done, total, what): called while the report is built (the CLI draws a bar).
Progress = Callable[[int, int, str], None]


def fmt(value: Any, digits: int = 3) -> str:
    """A table cell: '' for missing, floats to ``digits`` significant digits."""
    if value is None or value == "":
        return ""
    if isinstance(value, bool):
        return str(value)
    try:
        x = float(value)
    except (TypeError, ValueError):
        return str(value)
    if isinstance(value, str) and not any(c in value for c in ".eE") and x.is_integer():
        return value  # an integer column (counts, seeds, ranks)
    if not math.isfinite(x):
        return str(x)
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def _b64(path: Path) -> str:
    return base64.b64encode(path.read_bytes()).decode("ascii")


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def _resource(name: str) -> str:
    return resources.files("handsim.report").joinpath(name).read_text(encoding="utf-8")


@dataclass
class Run:
    """What a run directory holds (rows as read from the CSV files: strings)."""

    path: Path
    manifest: dict[str, Any]
    trials: list[dict[str, str]]
    summary_columns: list[str]
    summary: list[dict[str, str]]
    objects: list[str]
    planners: list[str]
    plots: list[Path] = field(default_factory=list)

    @property
    def scale(self) -> float:
        return float((self.manifest.get("config") or {}).get("scale", 1.0))

    @property
    def sim_on(self) -> bool:
        return (self.manifest.get("config") or {}).get("protocol", "disturb") != "none"


def read_run(run_dir: str | Path) -> Run:
    """The tables, manifest and plots of ``run_dir`` (a ``handsim bench`` output)."""
    from handsim.bench import manifest as manifest_io
    from handsim.bench import plots, summary, tables

    path = Path(run_dir)
    trials_path = path / tables.TRIALS
    if not trials_path.is_file():
        raise HandsimError(
            f"RUN_DIR must be a handsim bench output folder with {tables.TRIALS}, got {str(path)!r}"
        )
    trials = tables.read_trials(trials_path)
    meta = manifest_io.read(path / manifest_io.MANIFEST) or {}
    config = meta.get("config") or {}
    planners = [p["label"] for p in config.get("planners", [])]
    planners += [p for p in dict.fromkeys(r["planner"] for r in trials) if p not in planners]
    objects = list(config.get("objects", []))
    objects += [o for o in dict.fromkeys(r["object"] for r in trials) if o not in objects]
    if (path / "summary.csv").is_file():
        columns, rows = _read_csv(path / "summary.csv")
    else:  # an interrupted run: summarise what is there
        sim_on = config.get("protocol", "disturb") != "none"
        table = summary.summarise(trials, planners, objects, sim_on)
        columns = list(summary.SUMMARY_COLUMNS)
        rows = [{c: "" if r[c] is None else str(r[c]) for c in columns} for r in table]
    pngs = [path / name for name in plots.PLOTS if (path / name).is_file()]
    pngs += sorted(p for p in path.glob("*.png") if p not in pngs)
    return Run(path, meta, trials, columns, rows, objects, planners, pngs)


def _verdict(row: dict[str, str]) -> tuple[str, str]:
    """(css class, text) of a grasp's physics verdict."""
    status = row.get("sim_status", "")
    if status == "ok":
        if row.get("sim_success") == "True":
            return "good", "holds"
        return "bad", f"fails: {row.get('sim_reason') or 'no reason recorded'}"
    if status in ("rejected", "error"):
        return "bad", f"{status}: {row.get('sim_reason') or row.get('error') or ''}".rstrip(": ")
    return "none", "not simulated"


def _grasp_entries(run: Run, key: tuple[str, str, int]) -> dict[int, Grasp]:
    path = grasps_path(run.path, key)
    if not path.is_file():
        return {}
    try:
        return dict(enumerate(read_grasps(path)))
    except HandsimError as exc:
        log.warning("%s: unreadable grasps file (%s)", path, exc)
        return {}


def _demo(run: Run, obj: str, best: dict[str, dict[str, str]]) -> dict[str, Any] | None:
    from handsim.bench.demos import DEMOS_DIR, object_slug

    folder = run.path / DEMOS_DIR / object_slug(obj)
    gif = folder / "demo.gif"
    if not gif.is_file():
        return None
    sheet = folder / "contact_sheet.png"
    out: dict[str, Any] = {
        "gif": _b64(gif),
        "sheet": _b64(sheet) if sheet.is_file() else None,
        "caption": "best grasp of the run",
        "key": None,
        "grasp_id": None,
    }
    row = best.get(obj)
    if row is not None:
        out["caption"] = (
            f"best grasp of the run: {row['planner']}, seed {row['seed']}, rank {row['rank']}"
            f" — {_verdict(row)[1]}"
        )
        out["key"] = (row["planner"], row["seed"], row["rank"])
    return out


def collect(run: Run, top: int = TOP, progress: Progress | None = None) -> dict[str, Any]:
    """Everything the page shows, as plain data (the template renders it).

    Long because it gathers the page's sections in reading order."""
    from handsim.bench.demos import best_rows
    from handsim.hand import load_hand
    from handsim.objects import load
    from handsim.report import scene

    hand = load_hand((run.manifest.get("config") or {}).get("hand", "hand15"))
    best = best_rows(run.trials, run.objects)
    view: dict[str, Any] = {"hand_glb": scene.hand_glb(hand), "objects": {}, "grasps": {}}
    sections = []
    total = len(run.objects)
    for i, obj_spec in enumerate(run.objects):
        if progress:
            progress(i, total, obj_spec)
        mine = [r for r in run.trials if r["object"] == obj_spec]
        if not mine:
            continue
        obj, obj_error = None, ""
        try:
            obj = load(obj_spec, scale=run.scale)
            glb, faces = scene.object_glb(obj.mesh)
            view["objects"][obj_spec] = {"glb": glb, "faces": faces}
        except Exception as exc:  # the rest of the page still stands
            obj_error = f"no 3-D view: cannot load the object ({type(exc).__name__}: {exc})"
            log.warning("%s: %s", obj_spec, obj_error)
        demo = _demo(run, obj_spec, best)
        rows_out = []
        for planner in run.planners:
            rows = [r for r in mine if r["planner"] == planner]
            if not rows:
                continue
            grasp_rows = sorted(
                (r for r in rows if int(r["rank"]) >= 0),
                key=lambda r: (int(r["rank"]), int(r["seed"])),
            )
            cards = []
            for r in grasp_rows[:top]:
                card = _card(r)
                entries = _grasp_entries(run, (obj_spec, planner, int(r["seed"])))
                entry = entries.get(int(r["rank"]))
                if entry is not None and (obj is not None or entry.contacts is not None):
                    gid = f"g{len(view['grasps'])}"
                    view["grasps"][gid] = {
                        "object": obj_spec if obj is not None else None,
                        "label": f"{_short(obj_spec)} · {planner} · seed {r['seed']} · "
                        f"rank {r['rank']}",
                        "verdict": card["verdict"],
                        "force_closure": r.get("force_closure") == "True",
                        **scene.grasp_view(hand, entry, obj),
                    }
                    card["grasp_id"] = gid
                    if demo is not None and demo.get("key") == (planner, r["seed"], r["rank"]):
                        demo["grasp_id"] = gid
                elif entry is None:
                    card["note"] = "grasp not saved in grasps/"
                else:
                    card["note"] = obj_error
                cards.append(card)
            failed = [r for r in rows if int(r["rank"]) < 0]
            rows_out.append(
                {
                    "planner": planner,
                    "cards": cards,
                    "more": max(0, len(grasp_rows) - top),
                    "failed": [
                        {"seed": r["seed"], "status": r["status"], "error": r["error"]}
                        for r in failed
                    ],
                }
            )
        family = mine[0].get("object_family", "")
        sections.append(
            {
                "object": obj_spec,
                "short": _short(obj_spec),
                "anchor": f"obj-{i}",
                "family": family,
                "demo": demo,
                "rows": rows_out,
                "error": obj_error,
            }
        )
    if progress:
        progress(total, total, "page")
    first = next(
        (s["demo"]["grasp_id"] for s in sections if s["demo"] and s["demo"].get("grasp_id")),
        next(iter(view["grasps"]), None),
    )
    view["initial"] = first
    return {"sections": sections, "view": view}


def _short(spec: str) -> str:
    return spec.split(":", 1)[-1].rsplit("/", 1)[-1]


def _card(r: dict[str, str]) -> dict[str, Any]:
    cls, text = _verdict(r)
    fc = r.get("force_closure")
    metrics = [
        (label, fmt(r.get(col)), unit)
        for col, label, unit in CARD_METRICS
        if r.get(col) not in ("", None)
    ]
    return {
        "rank": r["rank"],
        "seed": r["seed"],
        "status": r["status"],
        "error": r.get("error", ""),
        "force_closure": {"True": "yes", "False": "no"}.get(fc, "–"),
        "fc_class": {"True": "good", "False": "bad"}.get(fc, "none"),
        "verdict": text,
        "verdict_class": cls,
        "metrics": metrics,
        "grasp_id": None,
        "note": "",
    }


def _table(columns: list[str], rows: list[dict[str, str]]) -> dict[str, Any]:
    numeric = {
        c
        for c in columns
        if all(_is_number(r.get(c, "")) for r in rows) and any(r.get(c) for r in rows)
    }
    return {
        "columns": columns,
        "numeric": numeric,
        "rows": [[(r.get(c, ""), fmt(r.get(c, ""))) for c in columns] for r in rows],
    }


def _is_number(v: str) -> bool:
    if v in ("", None):
        return True
    try:
        float(v)
        return True
    except ValueError:
        return False


def _manifest_facts(meta: dict[str, Any]) -> list[tuple[str, str]]:
    config = meta.get("config") or {}
    git = meta.get("git") or {}
    planners = ", ".join(
        p["label"] + (f" ({json.dumps(p['params'])})" if p.get("params") else "")
        for p in config.get("planners", [])
    )
    runs = meta.get("runs") or []
    duration = sum(r.get("duration_s") or 0 for r in runs)
    facts = [
        ("config", f"{config.get('name', '?')} ({config.get('source', '?')})"),
        ("status", str(meta.get("status", "unknown"))),
        ("objects", str(len(config.get("objects", [])))),
        ("planners", planners),
        ("grasps per trial", str(config.get("grasps", ""))),
        ("seeds", ", ".join(map(str, config.get("seeds", [])))),
        ("protocol", str(config.get("protocol", ""))),
        ("trials", str(meta.get("n_jobs", ""))),
        ("rows", json.dumps(meta.get("rows_by_status", {}))),
        ("started", str(meta.get("started", ""))),
        ("ended", str(meta.get("ended", ""))),
        ("wall time", f"{duration:.0f} s" if duration else ""),
        ("executor", str(meta.get("executor", ""))),
        ("git", f"{git.get('commit', '')[:12]}{' (dirty)' if git.get('dirty') else ''}"),
        ("handsim", str((meta.get("versions") or {}).get("handsim", ""))),
        ("machine", ", ".join(f"{k} {v}" for k, v in (meta.get("machine") or {}).items())),
    ]
    return [(k, v) for k, v in facts if v]


def render(run: Run, data: dict[str, Any]) -> str:
    """The page as one string."""
    import jinja2

    from handsim.report import scene

    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    template = env.from_string(_resource("report.html.j2"))
    overall = [r for r in run.summary if r.get("object") == "ALL"]
    per_object = [r for r in run.summary if r.get("object") != "ALL"]
    trial_columns = list(run.trials[0]) if run.trials else []
    view_json = json.dumps(data["view"], separators=(",", ":")).replace("</", "<\\/")
    title = (run.manifest.get("config") or {}).get("name") or run.path.name
    return template.render(
        title=f"handsim report: {title}",
        run_dir=str(run.path),
        generated=time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        facts=_manifest_facts(run.manifest),
        manifest_json=json.dumps(run.manifest, indent=1),
        overall=_table(run.summary_columns, overall),
        per_object=_table(run.summary_columns, per_object),
        trials=_table(trial_columns, run.trials[:MAX_TRIAL_ROWS]),
        trials_total=len(run.trials),
        plots=[{"name": p.name, "data": _b64(p)} for p in run.plots],
        sections=data["sections"],
        css=_resource("report.css"),
        three_js=scene.three_js(),
        viewer_js=_resource("viewer.js"),
        view_json=view_json,
        escape=html.escape,
    )


def write_report(
    run_dir: str | Path,
    out: str | Path | None = None,
    top: int = TOP,
    progress: Progress | None = None,
) -> Path:
    """Write the report of ``run_dir`` to ``out`` (default ``RUN_DIR/report.html``)."""
    if not isinstance(top, int) or top < 1:
        raise HandsimError(f"top must be an integer >= 1, got {top!r}")
    run = read_run(run_dir)
    path = Path(out) if out is not None else run.path / REPORT
    page = render(run, collect(run, top, progress))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(path)
    log.info("report: %s (%.1f MB)", path, path.stat().st_size / 1e6)
    return path
