"""``handsim objects``: list the catalogue, render an object, check a mesh file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from handsim.cli.options import add_object_options
from handsim.cli.progress import add_quiet
from handsim.errors import HandsimError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("objects", help="object catalogue, rendering and mesh checks")
    sub = parser.add_subparsers(dest="objects_command", metavar="SUBCOMMAND", required=True)

    p_list = sub.add_parser("list", help="table of the catalogue objects")
    p_list.set_defaults(func=cmd_list)

    p_show = sub.add_parser("show", help="render an object off-screen to a PNG")
    p_show.add_argument("spec", help="ycb:<name>, pybullet:<name> or a mesh/URDF path")
    p_show.add_argument("--out", required=True, type=Path, help="output PNG path")
    add_object_options(p_show)
    p_show.set_defaults(func=cmd_show)

    p_check = sub.add_parser("check", help="check and repair a mesh file; exit 1 if unusable")
    p_check.add_argument("path", help="mesh or URDF file")
    add_object_options(p_check)
    add_quiet(p_check)
    p_check.set_defaults(func=cmd_check)

    p_build = sub.add_parser(
        "build",
        help="rebuild the shipped catalogue meshes (objects/meshes/) and decompositions "
        "(objects/cache/) from the recipes, after a recipe change",
    )
    p_build.set_defaults(func=cmd_build)


def cmd_list(args: argparse.Namespace) -> int:
    from handsim.objects import catalogue_specs, load

    header = ("spec", "ycb_id", "shape_tag", "category", "extents_mm", "mass_g")
    rows = []
    for spec in catalogue_specs():
        obj = load(spec)
        ext = "x".join(f"{v * 1000:.0f}" for v in obj.extents)
        rows.append(
            (spec, obj.ycb_id or "", obj.shape_tag, obj.category, ext, f"{obj.mass * 1000:.1f}")
        )
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from handsim.objects import load
    from handsim.objects.bullet import render_png

    if args.out.suffix.lower() != ".png":
        raise HandsimError(f"--out must end in .png, got {str(args.out)!r}")
    obj = load(args.spec, scale=args.scale)
    out = render_png(obj, args.out)
    print(f"wrote {out}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from handsim.cli.progress import steps
    from handsim.objects import load

    try:
        with steps("objects check", ["load", "decompose"], args.quiet) as step:
            step("load, check and repair")
            obj = load(args.path, scale=args.scale)
            step("convex decomposition and its fidelity")
            decomposition = describe_decomposition(obj)
    except (HandsimError, OSError) as exc:
        print(f"{args.path}: unusable: {exc}")
        return 1
    except Exception as exc:  # never a traceback for a bad file
        print(f"{args.path}: unusable: {type(exc).__name__}: {exc}")
        return 1
    ext = " x ".join(f"{v * 1000:.1f}" for v in obj.extents)
    print(
        f"{args.path}: usable: {len(obj.mesh.faces)} faces, watertight, extents {ext} mm, "
        f"volume {obj.volume * 1e6:.2f} cm^3, mass {obj.mass * 1000:.1f} g, category {obj.category}"
    )
    if not obj.repairs:
        print("  no repairs needed")
    for r in obj.repairs:
        print(f"  {r}")
    print(f"  {decomposition}")
    sys.stdout.flush()
    return 0


def describe_decomposition(obj) -> str:
    """One line: how the simulator's convex parts were made and how well they match."""
    from handsim.objects import decompose

    try:
        f = obj.decomposition_fidelity
        method = decompose.read_header(obj.decomposition_path).get("method", "?").split()[0]
    except Exception as exc:  # the mesh still plans; the simulator cannot load it
        return f"decomposition failed: {' '.join(str(exc).split()) or type(exc).__name__}"
    return (
        f"decomposition: {method}, {f.n_parts} convex parts, at most {f.outside_mm:.2f} mm "
        f"outside the mesh, missing at most {f.missing_mm:.2f} mm of it, volume "
        f"{f.volume_ratio:.3f} x the mesh"
    )


def cmd_build(args: argparse.Namespace) -> int:
    from handsim.objects import shipped

    paths = shipped.build()
    print(f"wrote {len(paths) // 2} meshes and decompositions under {paths[0].parent.parent}")
    return 0
