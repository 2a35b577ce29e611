"""The YCB-like catalogue: ``objects/catalogue.toml`` joined with ``objects/ycb_dimensions.csv``.

The TOML says which recipe builds each object and how the table's numbers map onto
recipe arguments and mesh axes; the CSV (copied from the project's shared data, see
``objects/README.md``) holds the published dimensions (mm) and masses (g).
"""

from __future__ import annotations

import csv
import functools
import re
import tomllib
from dataclasses import dataclass, field

from handsim.assets import asset_dir
from handsim.errors import AssetError

CATALOGUE_FILE = "catalogue.toml"
TABLE_FILE = "ycb_dimensions.csv"


@dataclass(frozen=True)
class CatalogueEntry:
    """One catalogue object. Table numbers in mm/g as published; SI via properties."""

    ycb_id: str
    name: str
    recipe: str
    tag: str
    dims_mm: tuple[float, ...]  #: the table's dims_mm, in table order
    mass_g: float
    dims: tuple[str, ...]  #: recipe argument fed by each table number
    axes: tuple[str, ...]  #: mesh axes along which each table number is an extent
    extra_mm: dict[str, float] = field(default_factory=dict)
    extra_axes: dict[str, str] = field(default_factory=dict)
    params: dict[str, object] = field(default_factory=dict)
    source: str = ""
    note: str = ""

    @property
    def key(self) -> str:
        """Short name used in specs, e.g. ``chips_can``."""
        return normalise(self.name)

    @property
    def spec(self) -> str:
        return f"ycb:{self.ycb_id}"

    @property
    def mass(self) -> float:
        """Mass (kg)."""
        return self.mass_g / 1000.0

    def recipe_kwargs(self) -> dict[str, object]:
        """Arguments of the recipe, lengths in metres."""
        kwargs: dict[str, object] = {
            a: v / 1000.0 for a, v in zip(self.dims, self.dims_mm, strict=True)
        }
        kwargs.update({a: v / 1000.0 for a, v in self.extra_mm.items()})
        kwargs.update(self.params)
        return kwargs

    def expected_extents_mm(self) -> dict[str, float]:
        """Overall extents the mesh must have, per axis ``x``/``y``/``z`` (mm)."""
        out: dict[str, float] = {}
        for axes, value in zip(self.axes, self.dims_mm, strict=True):
            for axis in axes:
                out[axis] = value
        for arg, axes in self.extra_axes.items():
            for axis in axes:
                out[axis] = self.extra_mm[arg]
        return out


def normalise(name: str) -> str:
    """``"Rubik's Cube"`` -> ``"rubiks_cube"``."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower().replace("'", "")).strip("_")


def parse_dims(text: str) -> tuple[float, ...]:
    """``"60 x 158 x 210"`` -> ``(60.0, 158.0, 210.0)``."""
    try:
        return tuple(float(t) for t in text.lower().split("x"))
    except ValueError as exc:
        raise AssetError(f"dims_mm must look like '60 x 158 x 210', got {text!r}") from exc


@functools.cache
def read_table() -> dict[str, dict[str, str]]:
    """Rows of ``ycb_dimensions.csv`` keyed by ``ycb_id``."""
    path = asset_dir("objects") / TABLE_FILE
    with path.open(newline="", encoding="utf-8") as fh:
        return {row["ycb_id"]: row for row in csv.DictReader(fh)}


@functools.cache
def entries() -> tuple[CatalogueEntry, ...]:
    """All catalogue entries, in catalogue order."""
    path = asset_dir("objects") / CATALOGUE_FILE
    with path.open("rb") as fh:
        data = tomllib.load(fh)
    table = read_table()
    out = []
    for item in data.get("object", []):
        ycb_id = item["ycb_id"]
        if ycb_id not in table:
            raise AssetError(f"catalogue object {ycb_id!r} is not in {TABLE_FILE}")
        row = table[ycb_id]
        dims_mm = parse_dims(row["dims_mm"])
        if len(item["dims"]) != len(dims_mm) or len(item["axes"]) != len(dims_mm):
            raise AssetError(f"{ycb_id}: dims/axes must have {len(dims_mm)} entries like dims_mm")
        out.append(
            CatalogueEntry(
                ycb_id=ycb_id,
                name=row["name"],
                recipe=item["recipe"],
                tag=item["tag"],
                dims_mm=dims_mm,
                mass_g=float(row["mass_g"]),
                dims=tuple(item["dims"]),
                axes=tuple(item["axes"]),
                extra_mm={k: float(v) for k, v in item.get("extra_mm", {}).items()},
                extra_axes=dict(item.get("extra_axes", {})),
                params=dict(item.get("params", {})),
                source=row["source"],
                note=row["note"],
            )
        )
    return tuple(out)


def find(name: str) -> CatalogueEntry:
    """Entry by YCB id (``025_mug``), id number (``025``) or name (``mug``)."""
    key = normalise(name)
    for e in entries():
        if key in (e.ycb_id, e.key, e.ycb_id.split("_", 1)[0]):
            return e
    known = ", ".join(e.key for e in entries())
    raise AssetError(f"unknown catalogue object {name!r}; known: {known}")
