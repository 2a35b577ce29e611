"""How well the simulator's convex decompositions match their meshes (not a test).

    python benchmarks/bench_decompositions.py [--only SPEC ...] [--no-catalogue]
        [--no-imported] [--vhacd] [--out benchmarks/results/decompositions.csv]

For the 44 catalogue objects (their shipped recipe decompositions, recomputed from the
recipes for the time) and the 20 pybullet_data objects of IMPORTED (CoACD, as
`handsim.objects` decomposes an imported mesh: convex components are their own hull,
the others go through CoACD with `decompose.COACD`), one core: faces, connected
components, convex parts, `decompose.fidelity` (outside_mm: how far any part stands
outside the mesh; missing_mm: how far the mesh is outside the parts; the volume of the
union over the mesh's), the seconds the decomposition took, and the method. With
`--vhacd` the imported meshes are also decomposed the old way (PyBullet V-HACD of the
whole mesh, `decompose.VHACD_PARAMS`) for comparison. Writes the CSV and prints it.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import logging  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import trimesh  # noqa: E402

from handsim.objects import catalogue, decompose, load, recipes  # noqa: E402

#: The imported-mesh check set: pybullet_data objects `handsim.objects.load` reads. The
#: duck and random/037, 099, 315, 429, 741 have non-convex connected components (the
#: only ones among every sixth of random_urdfs); the rest are unions of convex blobs,
#: up to 104 disconnected pieces (random/777), where a whole-mesh decomposition bridges
#: the gaps.
IMPORTED = [
    "pybullet:duck",
    "pybullet:teddy",
    "pybullet:mug",
    *(
        f"pybullet:random/{n:03d}"
        for n in (37, 99, 315, 429, 741, 0, 111, 222, 259, 333, 444, 518, 629, 703, 777, 925, 814)
    ),
]

FIELDS = [
    "set",
    "spec",
    "faces",
    "components",
    "parts",
    "outside_mm",
    "missing_mm",
    "volume_ratio",
    "seconds",
    "method",
    "vhacd_parts",
    "vhacd_outside_mm",
    "vhacd_missing_mm",
    "vhacd_volume_ratio",
    "vhacd_seconds",
]


def catalogue_row(entry) -> dict:
    obj = load(entry.spec)
    t = time.perf_counter()
    built = recipes.RECIPES[entry.recipe](**entry.recipe_kwargs())
    centre = trimesh.transformations.translation_matrix(-built.mesh.center_mass)
    built.transformed(centre).parts()
    seconds = time.perf_counter() - t
    f = decompose.fidelity(obj)  # the shipped file, as the simulator loads it
    return row("catalogue", obj, f, seconds, "recipe")


def imported_row(spec: str, with_vhacd: bool) -> dict:
    obj = load(spec)
    t = time.perf_counter()
    if obj.is_convex:
        parts, method = [obj.mesh.convex_hull], "convex"
    else:
        parts, method = decompose.coacd(obj.mesh), "coacd"
    seconds = time.perf_counter() - t
    out = row("imported", obj, decompose.fidelity(obj, parts), seconds, method)
    if with_vhacd:
        t = time.perf_counter()
        parts = decompose.vhacd(obj.mesh)
        seconds = time.perf_counter() - t
        f = decompose.fidelity(obj, parts)
        out.update(
            vhacd_parts=f.n_parts,
            vhacd_outside_mm=f"{f.outside_mm:.2f}",
            vhacd_missing_mm=f"{f.missing_mm:.2f}",
            vhacd_volume_ratio=f"{f.volume_ratio:.3f}",
            vhacd_seconds=f"{seconds:.1f}",
        )
    return out


def row(kind: str, obj, f, seconds: float, method: str) -> dict:
    return {
        "set": kind,
        "spec": obj.spec,
        "faces": len(obj.mesh.faces),
        "components": len(obj.mesh.split(only_watertight=False)),
        "parts": f.n_parts,
        "outside_mm": f"{f.outside_mm:.2f}",
        "missing_mm": f"{f.missing_mm:.2f}",
        "volume_ratio": f"{f.volume_ratio:.3f}",
        "seconds": f"{seconds:.1f}",
        "method": method,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", help="only these specs")
    ap.add_argument("--no-catalogue", action="store_true")
    ap.add_argument("--no-imported", action="store_true")
    ap.add_argument("--vhacd", action="store_true", help="also V-HACD the imported meshes")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/decompositions.csv"))
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    rows = []
    print(" ".join(f"{k:>10s}" for k in FIELDS[2:10]), " spec")
    jobs = []
    if not args.no_catalogue:
        jobs += [(e.spec, lambda e=e: catalogue_row(e)) for e in catalogue.entries()]
    if not args.no_imported:
        jobs += [(s, lambda s=s: imported_row(s, args.vhacd)) for s in IMPORTED]
    for spec, job in jobs:
        if args.only and spec not in args.only:
            continue
        r = job()
        rows.append(r)
        vh = (
            f"   V-HACD: {r['vhacd_parts']} parts, {r['vhacd_outside_mm']} mm, "
            f"x{r['vhacd_volume_ratio']}"
            if "vhacd_parts" in r
            else ""
        )
        print(" ".join(f"{r[k]!s:>10s}" for k in FIELDS[2:10]), "", spec + vh, flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    for kind in ("catalogue", "imported"):
        outs = [float(r["outside_mm"]) for r in rows if r["set"] == kind]
        if outs:
            over = [r["spec"] for r in rows if r["set"] == kind and float(r["outside_mm"]) > 2]
            print(
                f"{kind}: {len(outs)} objects, outside_mm max {max(outs):.2f}, median "
                f"{statistics.median(outs):.2f}; over 2 mm: {', '.join(over) or 'none'}"
            )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
