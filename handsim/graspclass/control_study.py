"""``handsim graspclass control``: the classifier-driven grasps of group 1's held-out
trials under the physics protocol.

The CNN is trained on group 1's subject-disjoint training trials, the synergy basis
on their motion frames and each type's synergy posture on their final postures
(:mod:`handsim.graspclass.control`). Every test trial (subjects never trained on) is
predicted from the first ``fraction`` of its motion; the predicted type's posture is
executed on the object matching the trial's *true* type (the cube, sphere or rod) and
on the trial's own catalogue object, and the verdict recorded. The simulation is
deterministic, so each (posture, object) pair is simulated once and its verdict
shared by every trial that leads to it (the ``sim_key`` column says which).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handsim.bench.manifest import git_commit, machine, now, versions
from handsim.graspclass import control as ctl
from handsim.graspclass.cnn import GraspTypeClassifier
from handsim.graspclass.data import SEED_GROUPS, frame_set, load_dataset, select_types, split_trials
from handsim.graspclass.models import predict_trials
from handsim.graspclass.report import markdown_table, write_csv, write_manifest
from handsim.graspclass.synergies import extract
from handsim.hand import Hand, load_hand
from handsim.motion.trials import Trial
from handsim.objects import load
from handsim.sim import placement as pl
from handsim.sim import robust
from handsim.sim.config import SimConfig

log = logging.getLogger(__name__)

GROUP = "group 1"
#: Held-out executions per (posture, object), the palm perturbed (as the bench's).
HELDOUT_RUNS = 3


@dataclass(frozen=True)
class Controller:
    """What a trial's first frames drive: the fitted CNN and each type's posture."""

    classifier: GraspTypeClassifier
    postures: dict[int, np.ndarray]  # Feix number -> (15,) hand15 posture (rad)
    train: list[Trial]
    test: list[Trial]


def fit_controller(
    trials: Sequence[Trial], iterations: int = 2000, seed: int = 0, hand: Hand | None = None
) -> Controller:
    """Group 1's subject-disjoint split; the CNN, the basis and the postures of its
    training trials."""
    hand = hand or load_hand("hand15")
    sel = select_types(trials, SEED_GROUPS[GROUP])
    test_mask = split_trials(sel, "subject-disjoint", seed)
    train = [t for t, m in zip(sel, test_mask, strict=True) if not m]
    test = [t for t, m in zip(sel, test_mask, strict=True) if m]
    frames = frame_set(train)
    clf = GraspTypeClassifier(iterations=iterations, seed=seed).fit(frames.x, frames.y)
    postures = ctl.type_postures(hand, extract(frames), train)
    return Controller(clf, postures, train, test)


def _trial_objects(trial: Trial, which: str) -> list[tuple[str, str]]:
    out = []
    if which in ("primitives", "all"):
        out += ctl.objects_for(trial.grasp_id, "primitives")
    if which in ("catalogue", "all"):
        out.append((trial.object, f"ycb:{trial.object}"))
    return out


def run_trials(
    controller: Controller,
    trials: Sequence[Trial],
    objects: str = "all",
    fraction: float = 0.5,
    protocol: str = "disturb",
    hand: Hand | None = None,
    progress: Callable[[str], None] | None = None,
    preset: str = "strict",
    method: str = "search",
    heldout: int = HELDOUT_RUNS,
) -> list[dict]:
    """One row per (trial, object): prediction, confidence, the sim verdict of the
    posture placed by ``method`` (:func:`handsim.graspclass.control.execute`) and the
    rate at which it holds in ``heldout`` executions with the palm perturbed
    (:func:`handsim.sim.robust.perturbed_verdicts` on the grading seeds of the object:
    1 mm and 1° std per axis; NaN when the planned pose was not simulated)."""
    if objects not in ctl.OBJECT_SETS:
        raise ValueError(f"objects must be one of {ctl.OBJECT_SETS}, got {objects!r}")
    if method not in ctl.METHODS:
        raise ValueError(f"method must be one of {ctl.METHODS}, got {method!r}")
    heldout = robust.check_runs(heldout)
    hand = hand or load_hand("hand15")
    say = progress or log.info
    pred = predict_trials(controller.classifier, trials, fraction)
    cache: dict[tuple[int, str], object] = {}
    rows = []
    for t, g, c in zip(trials, pred.predicted, pred.confidence, strict=True):
        for name, spec in _trial_objects(t, objects):
            key = (int(g), spec)
            if key not in cache:
                t0 = time.perf_counter()
                posture = controller.postures[int(g)]
                grasp, r = ctl.execute(hand, spec, posture, protocol, preset=preset, method=method)
                rate = float("nan")
                if heldout and r.status == "ok":
                    runs = robust.perturbed_verdicts(
                        hand, load(spec), grasp, robust.grading_seeds(spec, 0, heldout),
                        protocol, SimConfig.preset(preset),
                    )  # fmt: skip
                    rate = robust.hold_rate(runs)
                cache[key] = grasp, r, rate
                say(f"type {g} posture on {name}: {'held' if r.success else 'failed'}, "
                    f"held out {rate:.2f} ({time.perf_counter() - t0:.0f} s)")  # fmt: skip
            grasp, r, rate = cache[key]
            rows.append(
                {
                    "subject": t.subject,
                    "grasp_id": t.grasp_id,
                    "object_of_trial": t.object,
                    "repetition": t.repetition,
                    "predicted": int(g),
                    "confidence": round(float(c), 4),
                    "correct": int(g) == t.grasp_id,
                    "object": name,
                    "kind": "primitive" if spec.startswith("primitive:") else "catalogue",
                    "sim_key": f"{int(g)}@{name}",
                    "held": bool(r.success),
                    "status": r.status,
                    "reason": r.reason,
                    "max_displacement_mm": round(
                        max(r.displacement_mm.values(), default=np.nan), 2
                    ),
                    "max_rotation_deg": round(max(r.rotation_deg.values(), default=np.nan), 2),
                    "n_contacts": r.n_contacts,
                    "heldout_success_rate": round(rate, 4),
                    "planned_contacts": 0 if grasp.contacts is None else len(grasp.contacts.links),
                    "force_closure": None if grasp.metrics is None else grasp.metrics.force_closure,
                    "epsilon_l1": None
                    if grasp.metrics is None
                    else round(grasp.metrics.epsilon_l1, 4),
                    "penetration_mm": None
                    if grasp.penetration is None
                    else round(1000 * grasp.penetration, 3),
                }
            )
    return rows


def _worst(values: dict) -> float:
    return round(max(values.values()), 2) if values else float("nan")


def summarise(rows: Sequence[dict]) -> list[dict]:
    """Held share per object kind, per object, and for the correct/wrong predictions."""
    out = []

    def add(label: str, sel: list[dict]) -> None:
        if sel:
            held = sum(r["held"] for r in sel)
            correct = 100 * np.mean([r["correct"] for r in sel])
            rates = np.nan_to_num([r["heldout_success_rate"] for r in sel], nan=0.0)
            out.append({"objects": label, "trials": len(sel), "held": held,
                        "held_pct": round(100 * held / len(sel), 1),
                        "heldout_pct": round(100 * float(np.mean(rates)), 1),
                        "correct_pct": round(correct, 1)})  # fmt: skip

    for kind in ("primitive", "catalogue"):
        mine = [r for r in rows if r["kind"] == kind]
        add(f"all {kind}s", mine)
        add(f"{kind}s, correct prediction", [r for r in mine if r["correct"]])
        add(f"{kind}s, wrong prediction", [r for r in mine if not r["correct"]])
        for name in dict.fromkeys(r["object"] for r in mine):
            add(name, [r for r in mine if r["object"] == name])
    return out


def run_control_study(
    out: str | Path,
    dataset: str = "synthetic",
    subjects: int | None = None,
    objects: str = "all",
    fraction: float = 0.5,
    protocol: str = "disturb",
    iterations: int = 2000,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    preset: str = "strict",
    method: str = "search",
    heldout: int = HELDOUT_RUNS,
) -> list[dict]:
    """Fit, predict, simulate; write trials.csv, summary.csv/.md, manifest."""
    heldout = robust.check_runs(heldout)  # before the minutes of training
    if method not in ctl.METHODS:
        raise ValueError(f"method must be one of {ctl.METHODS}, got {method!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started, t0 = now(), time.perf_counter()
    hand = load_hand("hand15")
    trials = load_dataset(dataset, subjects)
    controller = fit_controller(trials, iterations, seed, hand)
    rows = run_trials(
        controller, controller.test, objects, fraction, protocol, hand, progress, preset, method,
        heldout,
    )  # fmt: skip
    summary = summarise(rows)
    write_csv(rows, out / "trials.csv")
    write_csv(summary, out / "summary.csv")
    text = (
        f"# Classifier-driven grasps, {GROUP} ({protocol}, {preset}, placed by {method})\n\n"
        f"{len(controller.test)} held-out trials (subjects never trained on), predicted "
        f"from the first {100 * fraction:.0f} % "
        "of their motion; each predicted type's synergy posture executed on the object of "
        f"the trial's true type. `held`: at the planned pose; `heldout_pct`: the mean rate "
        f"over {heldout} executions with the palm perturbed (1 mm, 1° std per axis)."
        f"\n\n{markdown_table(summary)}\n"
    )
    (out / "summary.md").write_text(text)
    postures = {g: np.degrees(q).round(2).tolist() for g, q in controller.postures.items()}
    write_manifest(
        {"command": "handsim graspclass control", "dataset": dataset, "subjects": subjects,
         "objects": objects, "fraction": fraction, "protocol": protocol, "preset": preset,
         "seed": seed,
         "cnn": controller.classifier.get_params(), "postures_deg": postures,
         "method": method, "heldout_runs": heldout,
         "placements": {k: vars(v) for k, v in ctl.PLACEMENTS.items()}
         if method == "rule" else {"grid": pl.SEARCH_GRID, "tol_m": pl.SEARCH_TOL},
         "versions": versions(), "git": git_commit(), "machine": machine(),
         "started": started, "elapsed_s": round(time.perf_counter() - t0, 1)},
        out,
    )  # fmt: skip
    return summary
