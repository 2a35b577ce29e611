"""``handsim graspclass demo``: one GIF per object of a classifier-driven grasp, the
predicted type and its confidence drawn on every frame.

For each group-1 type, the first held-out trial (subject-disjoint split) is predicted
from the first ``fraction`` of its motion; the predicted type's synergy posture is
executed on the objects of the trial's true type (:mod:`handsim.graspclass.control`)
and rendered with :class:`handsim.sim.demo.FrameRecorder` (TinyRenderer).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from handsim.graspclass import control as ctl
from handsim.graspclass.control_study import fit_controller
from handsim.graspclass.data import load_dataset
from handsim.graspclass.models import predict_trials
from handsim.hand import load_hand
from handsim.motion.taxonomy import GRASP_NAMES
from handsim.sim.demo import FrameRecorder


def annotate(frame: np.ndarray, lines: list[str], ok: bool | None = None) -> Image.Image:
    """The frame with ``lines`` of text in a box at the top left; the last line green
    (held) or red (failed) when ``ok`` is given."""
    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    width = max(draw.textlength(s) for s in lines)
    draw.rectangle([2, 2, 10 + width, 6 + 12 * len(lines)], fill=(255, 255, 255))
    for i, s in enumerate(lines):
        last = i == len(lines) - 1 and ok is not None
        colour = ((0, 130, 0) if ok else (200, 0, 0)) if last else (0, 0, 0)
        draw.text((6, 4 + 12 * i), s, fill=colour)
    return img


def run_demo(
    out: str | Path,
    dataset: str = "synthetic",
    subjects: int | None = None,
    objects: str = "primitives",
    fraction: float = 0.5,
    iterations: int = 2000,
    size: tuple[int, int] = (320, 240),
    seed: int = 0,
) -> list[Path]:
    """Write ``<type>_<object>.gif`` per group-1 type and object; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    hand = load_hand("hand15")
    controller = fit_controller(load_dataset(dataset, subjects), iterations, seed, hand)
    paths = []
    for g in sorted(controller.postures):
        trial = next(t for t in controller.test if t.grasp_id == g)
        p = predict_trials(controller.classifier, [trial], fraction)
        pred, conf = int(p.predicted[0]), float(p.confidence[0])
        names = [(n, s) for n, s in ctl.objects_for(g, objects)]
        for name, spec in names:
            rec = FrameRecorder(size=size, every=0.05, max_per_stage=6)
            _, result = ctl.execute(hand, spec, controller.postures[pred], observer=rec)
            verdict = "held" if result.success else f"failed: {result.reason[:40]}"
            head = [
                f"subject {trial.subject}, true type {g} {GRASP_NAMES[g]}",
                f"predicted {pred} {GRASP_NAMES[pred]} ({100 * conf:.0f} %) "
                f"from {100 * fraction:.0f} % of the motion",
            ]
            frames = [
                annotate(f, [*head, f"{stage}", verdict], result.success) for stage, f in rec.frames
            ]
            path = out / f"type{g}_{name}.gif"
            frames[0].save(path, save_all=True, append_images=frames[1:], duration=90, loop=0)
            paths.append(path)
    return paths
