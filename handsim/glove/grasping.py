"""The run behind ``handsim glove grasp``: the slip-grasp trials over the glove's
objects with the policy and both fixed-force baselines, their tables and plots, and a
GIF of the policy recovering a slipping object (docs/glove.md)."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from handsim.bullet import render_rgb
from handsim.errors import HandsimError
from handsim.glove.experiments import Progress, _plt, _tick
from handsim.glove.placements import load_grasps
from handsim.glove.slip import default_policies, run_trial, trial_plan
from handsim.glove.tables import markdown_table, write_csv
from handsim.objects import load

log = logging.getLogger(__name__)


class GifRecorder:
    """An observer for :func:`handsim.glove.slip.run_trial` that renders frames
    (TinyRenderer) every ``every`` steps, captioned with the stage and force target."""

    def __init__(self, size=(320, 240), every: int = 8, yaw: float = 40.0, pitch: float = -20.0):
        self.size, self.every, self.yaw, self.pitch = tuple(size), every, yaw, pitch
        self.frames: list = []

    def __call__(self, trace) -> None:
        if trace.step % self.every:
            return
        target = 0.5 * (trace.sim_obj.position() + trace.sim_hand.palm_pose()[:3, 3])
        img = render_rgb(trace.world.client, target, 0.45, self.size, self.yaw, self.pitch)
        im = Image.fromarray(img)
        force = max(trace.targets.values(), default=0.0)
        ImageDraw.Draw(im).text(
            (6, 6),
            f"{trace.stage}  target {force:.0f} N/finger  slips {trace.detections}",
            fill=(0, 0, 0),
        )
        self.frames.append(im)

    def save(self, path, frame_ms: int = 60) -> Path:
        if not self.frames:
            raise HandsimError("no frames were recorded")
        path = Path(path)
        self.frames[0].save(
            path, save_all=True, append_images=self.frames[1:], duration=frame_ms, loop=0
        )
        return path


def grasp(
    hand,
    out,
    grasps_path=None,
    trials: int = 15,
    objects: Sequence[str] | None = None,
    policies=None,
    gif: bool = True,
    config=None,
    progress: Progress = None,
) -> dict:
    """Slip-policy trials and both baselines → trials.csv, summary.csv/md, PNG, GIF.

    Long because the stages run in order in one place, sharing their state.
    """

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    provenance, objs = load_grasps(grasps_path)
    if objects is not None:
        wanted = set(objects)
        objs = [o for o in objs if o.spec in wanted or o.role in wanted]
        if not objs:
            raise HandsimError(f"objects {sorted(wanted)} are not in the grasps file")
    policies = policies or default_policies()
    plan = trial_plan(objs, trials)
    cache: dict = {}
    rows = []
    total = len(plan) * len(policies)
    for obj, g, seed in plan:
        body = cache.setdefault(obj.spec, load(obj.spec))
        for name, policy in policies.items():
            r = run_trial(hand, body, g, policy, seed=seed, config=config, label=name)
            rows.append({"role": obj.role, "grasp_type": obj.grasp_type, **r.to_row()})
            _tick(progress, len(rows), total)
    table = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    write_csv(out / "trials.csv", table)
    summary = []
    for name in policies:
        for obj in [*objs, None]:
            sel = [
                r
                for r in rows
                if r["policy"] == name and (obj is None or r["object_spec"] == obj.spec)
            ]
            if not sel:
                continue
            ok = [r for r in sel if r["success"]]
            summary.append(
                {
                    "policy": name,
                    "object": "all" if obj is None else obj.spec.replace("ycb:", ""),
                    "role": "" if obj is None else obj.role,
                    "trials": len(sel),
                    "success_rate": len(ok) / len(sel),
                    "final_force_n": float(np.mean([r["final_force_n"] for r in sel])),
                    "final_force_success_n": float(np.mean([r["final_force_n"] for r in ok]))
                    if ok
                    else float("nan"),
                    "detections": float(np.mean([r["n_detections"] for r in sel])),
                    "increments": float(np.mean([r["n_increments"] for r in sel])),
                    "sim_steps": float(np.mean([r["sim_steps"] for r in sel])),
                    "median_wall_s": float(np.median([r["wall_time_s"] for r in sel])),
                }
            )
    stable = {k: np.array([r[k] for r in summary]) for k in summary[0]}
    write_csv(out / "grasp_summary.csv", stable)
    plt = _plt()
    names = list(policies)
    labels = [o.role for o in objs]
    fig, ax = plt.subplots(figsize=(11, 4))
    width = 0.8 / len(names)
    for j, name in enumerate(names):
        rates = [
            next(r["success_rate"] for r in summary if r["policy"] == name and r["role"] == lab)
            for lab in labels
        ]
        ax.bar(np.arange(len(labels)) + j * width, rates, width, label=name)
    ax.set_xticks(np.arange(len(labels)) + width * (len(names) - 1) / 2)
    ax.set_xticklabels(labels, rotation=20)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.legend()
    ax.set_title(f"Slip-grasp trials: {trials} per object")
    fig.tight_layout()
    fig.savefig(out / "success.png", dpi=110)
    plt.close(fig)
    gif_path = None
    if gif:
        gif_path = _slip_gif(hand, rows, plan, policies, cache, out / "slip_policy.gif", config)
    cols = [
        "policy",
        "object",
        "role",
        "trials",
        "success_rate",
        "final_force_n",
        "final_force_success_n",
        "detections",
        "increments",
        "sim_steps",
        "median_wall_s",
    ]
    (out / "grasp.md").write_text(
        "# Slip-grasp policy and fixed-force baselines\n\n"
        + markdown_table(summary, cols, digits=2)
        + f"\nGrasps: {provenance.get('planner', '?')} planner "
        f"{provenance.get('params', {})}, seed {provenance.get('seed', '?')}, commit "
        f"{str(provenance.get('git_commit', '?'))[:12]}. "
        + ("" if gif_path is None else f"GIF: {gif_path.name}.")
        + "\n"
    )
    return {"summary": summary, "gif": gif_path, "rows": rows}


def _slip_gif(hand, rows, plan, policies, cache, path, config):
    """Render one trial where the policy detected slip, added force and held, preferring
    one the 3 N baseline dropped."""

    names = list(policies)
    policy_name, base_name = names[0], names[1]
    key = {(r["object_spec"], r["grasp_index"], r["seed"], r["policy"]): r for r in rows}
    best = None
    for obj, g, seed in plan:
        r = key.get((obj.spec, g.index, seed, policy_name))
        if r is None or not r["success"] or r["n_increments"] < 1:
            continue
        dropped = not key[(obj.spec, g.index, seed, base_name)]["success"]
        if best is None or (dropped and not best[3]):
            best = (obj, g, seed, dropped)
    if best is None:
        log.warning("no trial where the slip policy added force and held: no GIF")
        return None
    obj, g, seed, _ = best
    rec = GifRecorder()
    run_trial(
        hand,
        cache[obj.spec],
        g,
        policies[policy_name],
        seed=seed,
        config=config,
        observer=rec,
        label=policy_name,
    )
    return rec.save(path)
