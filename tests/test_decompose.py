"""Convex decompositions: the fidelity measure against analytic answers, CoACD for
imported meshes (deterministic, cached by mesh and method, V-HACD only as a fallback)
and the catalogue's recipe decompositions within 2 mm of their meshes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from handsim.cli import main
from handsim.objects import catalogue_specs, decompose, load
from handsim.objects.core import GraspObject

#: The catalogue's target: no part of a shipped decomposition stands farther out (mm).
OUTSIDE_TARGET_MM = 2.0

#: Sparser sampling where a test needs no sub-millimetre answer.
COARSE = decompose.FidelitySettings(spacing=3e-3, min_samples=1000, volume_samples=1000)


def _box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2)
    )


#: An L in the x-z plane, 20 mm thick in y: a 100 mm bar along x (z from -10 to 10 mm)
#: and a 20 x 80 mm post on its +x end (z from 10 to 90 mm).
BAR = ((-0.05, -0.01, -0.01), (0.05, 0.01, 0.01))
POST = ((0.03, -0.01, 0.01), (0.05, 0.01, 0.09))


def _ell() -> GraspObject:
    mesh = trimesh.boolean.union([_box(*BAR), _box(*POST)], engine="manifold")
    return GraspObject(name="ell", spec="ell", mesh=mesh, mass=0.1)


def test_fidelity_of_an_exact_decomposition_is_zero():
    obj = _ell()
    f = decompose.fidelity(obj, [_box(*BAR), _box(*POST)])
    assert f.n_parts == 2
    assert f.outside_mm == pytest.approx(0.0, abs=0.01)
    assert f.missing_mm == pytest.approx(0.0, abs=0.01)
    assert f.volume_ratio == pytest.approx(1.0, abs=1e-6)


def test_fidelity_of_the_hull_of_an_ell():
    """The hull adds the triangle P (-50, 10), Q (30, 90), R (30, 10) mm (x, z). A point
    of it is min(z - 10, 30 - x) from the L; the largest such value under the face PQ
    (z - 10 = x + 50) is 40 mm, at (-10, 50). Volumes: L 72 cm^3, hull + 64 cm^3."""
    obj = _ell()
    f = decompose.fidelity(obj, [obj.mesh.convex_hull])
    assert f.outside_mm == pytest.approx(40.0, abs=0.3)
    assert f.missing_mm == pytest.approx(0.0, abs=0.01)
    assert f.volume_ratio == pytest.approx(136 / 72, abs=1e-5)
    assert f.outside_mm > OUTSIDE_TARGET_MM  # the catalogue test would fail on it


def test_fidelity_catches_lost_material():
    """Only the bar: the post's top (z = 90 mm) is 80 mm from it; 40 of 72 cm^3 left."""
    f = decompose.fidelity(_ell(), [_box(*BAR)])
    assert f.outside_mm == pytest.approx(0.0, abs=0.01)
    assert f.missing_mm == pytest.approx(80.0, abs=0.3)
    assert f.volume_ratio == pytest.approx(40 / 72, abs=1e-5)


def test_fidelity_sees_a_covered_cavity():
    """A 40 mm ball with a closed 30 mm cavity, decomposed by its hull: the hull's
    surface lies on the mesh, but its inside stands up to 30 mm (the centre) outside
    the solid. Points inside the parts find it (to within their spacing)."""
    shell = trimesh.boolean.difference(
        [trimesh.creation.icosphere(2, radius=0.04), trimesh.creation.icosphere(2, radius=0.03)],
        engine="manifold",
    )
    obj = GraspObject(name="hollow", spec="hollow", mesh=shell, mass=0.1)
    f = decompose.fidelity(obj, [shell.convex_hull], COARSE)
    assert 24.0 < f.outside_mm <= 30.0
    assert f.volume_ratio == pytest.approx(64 / 37, rel=0.03)  # polyhedral balls


def test_fidelity_is_seeded_and_recorded(tmp_path):
    obj = _ell()
    a = decompose.fidelity(obj, [obj.mesh.convex_hull], COARSE)
    assert decompose.fidelity(obj, [obj.mesh.convex_hull], COARSE) == a
    path = decompose.write_parts_obj([obj.mesh.convex_hull], tmp_path / "p.obj", a.header())
    back = decompose.read_fidelity(path)
    assert back.n_parts == 1 and back.outside_mm == pytest.approx(a.outside_mm, abs=1e-3)
    bare = decompose.write_parts_obj([obj.mesh.convex_hull], tmp_path / "q.obj")
    assert decompose.read_fidelity(bare) is None


def test_coacd_threshold_follows_the_absolute_target():
    settings = decompose.CoacdSettings(target=0.002)
    box = trimesh.creation.box(extents=(0.2, 0.05, 0.05))
    assert settings.threshold(box) == pytest.approx(2 * 0.002 / 0.2)
    assert settings.threshold(trimesh.creation.box(extents=(2.0, 1.0, 1.0))) == 0.01  # floor
    assert "coacd=" in settings.describe() and "target=0.002" in settings.describe()


def test_coacd_keeps_convex_components_as_they_are():
    """Two disjoint boxes: each is its own hull, exactly (CoACD is not run on them)."""
    a, b = _box((0, 0, 0), (0.02, 0.02, 0.02)), _box((0.05, 0, 0), (0.06, 0.03, 0.01))
    parts = decompose.coacd(trimesh.util.concatenate([a, b]))
    assert sorted(p.volume for p in parts) == pytest.approx(sorted([a.volume, b.volume]))


def test_coacd_decomposes_a_curved_mesh_within_the_target():
    """A half ring (30-40 mm radii, 20 mm tall): CoACD's parts within 2 mm of it."""
    ring = trimesh.boolean.difference(
        [
            trimesh.creation.cylinder(radius=0.04, height=0.02, sections=16),
            trimesh.creation.cylinder(radius=0.03, height=0.03, sections=16),
        ],
        engine="manifold",
    )
    half = trimesh.boolean.intersection([ring, _box((0, -0.05, -0.05), (0.05, 0.05, 0.05))])
    obj = GraspObject(name="arc", spec="arc", mesh=half, mass=0.05)
    parts = decompose.coacd(half)
    assert len(parts) >= 3 and all(p.is_convex for p in parts)
    f = decompose.fidelity(obj, parts)
    assert f.outside_mm <= OUTSIDE_TARGET_MM and f.missing_mm <= 0.5
    assert f.volume_ratio == pytest.approx(1.0, abs=0.02)


def _ell_file(tmp_path):
    obj = _ell()
    path = tmp_path / "ell.stl"
    obj.mesh.export(path)
    return path


def test_imported_mesh_goes_through_coacd_cached_by_mesh_and_method(tmp_path, monkeypatch):
    monkeypatch.setenv("HANDSIM_CACHE_DIR", str(tmp_path / "cache"))
    path = _ell_file(tmp_path)
    obj = load(str(path))
    first = obj.decomposition_path
    assert first.is_relative_to(tmp_path / "cache")
    key = decompose.method_key(obj.decomposition_method)
    assert first.name == f"{obj.mesh_hash[:24]}-{key}.obj"
    text = first.read_text()
    assert "# method coacd coacd=" in text and f"# key {key}" in text
    recorded = decompose.read_fidelity(first)
    assert recorded.n_parts == len(obj.convex_parts) >= 2
    assert recorded.outside_mm <= OUTSIDE_TARGET_MM
    assert obj.decomposition_fidelity == recorded
    # recomputed identically
    first.unlink()
    assert load(str(path)).decomposition_path.read_text() == text
    # other CoACD parameters: another file, never the stale one
    monkeypatch.setattr(decompose, "COACD", decompose.CoacdSettings(target=0.0015))
    other = load(str(path))
    assert other.decomposition_method != obj.decomposition_method
    status = other.decomposition_status()
    assert not status.ready and status.path != first
    assert other.decomposition_path == status.path and status.path.is_file()
    # a file at the right name whose header names other parameters is not reused
    text_other = status.path.read_text()
    status.path.write_text(text_other.replace("# key ", "# key 0"))
    assert not load(str(path)).decomposition_status().ready


def test_objects_check_reports_the_decomposition(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HANDSIM_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["objects", "check", str(_ell_file(tmp_path)), "--quiet"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("  decomposition: coacd, ") and " mm outside the mesh, missing " in line
    outside = float(line.split("at most ")[1].split(" mm")[0])
    assert 0.0 <= outside <= OUTSIDE_TARGET_MM


def test_vhacd_is_the_fallback_when_coacd_fails(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("HANDSIM_CACHE_DIR", str(tmp_path / "cache"))

    def broken(mesh):
        raise decompose.AssetError("no parts today")

    monkeypatch.setattr(decompose, "coacd", broken)
    obj = load(str(_ell_file(tmp_path)))
    with caplog.at_level("WARNING"):
        text = obj.decomposition_path.read_text()
    assert "# method vhacd" in text and "(CoACD failed)" in text
    assert text.count("\no ") >= 1
    messages = " ".join(r.getMessage() for r in caplog.records)
    assert "CoACD failed (no parts today); falling back to V-HACD" in messages


def test_the_mug_decomposition_matches_its_mesh():
    """One vessel in the fast run (the slow test below measures all 44, densely)."""
    f = decompose.fidelity(load("ycb:mug"), settings=COARSE)
    assert f.outside_mm <= OUTSIDE_TARGET_MM and f.missing_mm <= 0.05


@pytest.mark.slow
@pytest.mark.parametrize("spec", catalogue_specs())
def test_catalogue_decomposition_matches_its_mesh(spec):
    """Every shipped decomposition: no part more than 2 mm outside the mesh, no mesh
    surface lost, volume within 7 %; the numbers its header records are the measure's."""
    obj = load(spec)
    f = decompose.fidelity(obj)
    assert f.outside_mm <= OUTSIDE_TARGET_MM, f"{spec}: parts stand {f.outside_mm:.2f} mm out"
    assert f.missing_mm <= 0.05, f"{spec}: the parts miss {f.missing_mm:.2f} mm of the mesh"
    assert 1.0 - 1e-4 <= f.volume_ratio <= 1.07
    recorded = decompose.read_fidelity(obj.decomposition_path)
    assert recorded is not None and recorded.n_parts == f.n_parts
    for field in ("outside_mm", "missing_mm"):
        assert getattr(recorded, field) == pytest.approx(getattr(f, field), abs=0.02)
    assert dataclasses.asdict(recorded).keys() == dataclasses.asdict(f).keys()
