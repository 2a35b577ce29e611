"""Power wraps of both hand models: how far around the object the hand closes, and
whether the wrap holds (not a test).

    python benchmarks/bench_wraps.py [--hands hand15 hand15a] [--out benchmarks/results/wraps]

For each hand and each object of :data:`handsim.sim.wrap.REFERENCE_WRAPS` (cylinders
of 55, 66, 75 and 80 mm diameter, the sugar box, the mustard bottle) ``power_wrap``
builds the hand-written power wrap (palm on the object, fingers closed by the
SGcloseHand rule, the thumb posture searched; rules in the module docstring) and
measures its opening (the largest angle around the axis between neighbouring
contacts) at the planned pose with PyBullet's closest points, and again in the
simulation at the end of closing. The wrap is then validated with the ``disturb``
protocol under the lenient preset (1 s pushes, motion from the closed grasp, 0.3 rad
squeeze) and the strict one (the default: 2 s pushes, motion from the planned pose,
fingers press). Writes ``wraps.csv`` and
``wraps.md`` (the tables of the README and urdf/hand15a/README.md) into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

from handsim.hand import load_hand
from handsim.objects import load
from handsim.sim.config import SimConfig
from handsim.sim.wrap import REFERENCE_WRAPS, power_wrap, simulated_wrap

COLUMNS = (
    "hand",
    "object",
    "spec",
    "phi_deg",
    "offset_mm",
    "opening_deg",
    "sim_opening_deg",
    "palm_contact",
    "thumb_contact",
    "holds_lenient",
    "max_disp_mm_lenient",
    "max_rot_deg_lenient",
    "holds_strict",
    "max_disp_mm_strict",
    "max_rot_deg_strict",
    "max_penetration_mm",
    "sim_contact_links",
    "build_s",
)


def run(hand_name: str, label: str, spec: str, axis, normal) -> dict:
    hand = load_hand(hand_name)
    obj = load(spec)
    t0 = time.perf_counter()
    wrap = power_wrap(hand, obj, axis, normal)
    build = time.perf_counter() - t0
    row = {
        "hand": hand_name,
        "object": label,
        "spec": spec,
        "phi_deg": wrap.phi_deg,
        "offset_mm": round(1000 * wrap.offset, 1),
        "opening_deg": round(wrap.opening_deg, 1),
        "palm_contact": wrap.palm_contact,
        "thumb_contact": wrap.thumb_contact,
        "build_s": round(build, 1),
    }
    for tag in ("lenient", "strict"):
        cfg = SimConfig.preset(tag)
        sim, opening, links = simulated_wrap(hand, obj, wrap, axis, normal, config=cfg)
        row[f"holds_{tag}"] = sim.success
        row[f"max_disp_mm_{tag}"] = round(max(sim.displacement_mm.values(), default=math.nan), 1)
        row[f"max_rot_deg_{tag}"] = round(max(sim.rotation_deg.values(), default=math.nan), 1)
        if tag == "strict":
            row["sim_opening_deg"] = round(opening, 1)
            row["sim_contact_links"] = " ".join(links)
            row["max_penetration_mm"] = round(sim.max_penetration_mm, 1)
    return row


def markdown(rows: list[dict]) -> str:
    hands = sorted({r["hand"] for r in rows})
    labels = list(dict.fromkeys(r["object"] for r in rows))
    by = {(r["hand"], r["object"]): r for r in rows}
    head = "| object | " + " | ".join(
        f"{h} opening (sim) | {h} holds lenient / strict (strict max mm, deg)" for h in hands
    )
    out = [head + " |", "| --- |" + " ---: | --- |" * len(hands)]
    for label in labels:
        cells = []
        for h in hands:
            r = by.get((h, label))
            if r is None:
                cells += ["-", "-"]
                continue
            cells.append(f"{r['opening_deg']:.0f}° ({r['sim_opening_deg']:.0f}°)")
            cells.append(
                f"{'yes' if r['holds_lenient'] else 'no'} / {'yes' if r['holds_strict'] else 'no'} "
                f"({r['max_disp_mm_strict']:.1f} mm, {r['max_rot_deg_strict']:.1f}°)"
            )
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--hands", nargs="+", default=["hand15", "hand15a"])
    ap.add_argument("--objects", nargs="+", default=None, help="labels of REFERENCE_WRAPS to run")
    ap.add_argument("--out", default="benchmarks/results/wraps")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for hand_name in args.hands:
        for label, spec, axis, normal in REFERENCE_WRAPS:
            if args.objects and label not in args.objects:
                continue
            row = run(hand_name, label, spec, axis, normal)
            rows.append(row)
            print(" ".join(f"{k}={row.get(k)}" for k in COLUMNS), flush=True)
    with open(out / "wraps.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "wraps.md").write_text(markdown(rows))
    print(markdown(rows))


if __name__ == "__main__":
    main()
