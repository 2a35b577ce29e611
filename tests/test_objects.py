"""Catalogue objects: geometry against the YCB table, physics, queries, samples."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import trimesh

from handsim.assets import asset_dir
from handsim.objects import CATEGORIES, catalogue_specs, decompose, entries, load, recipes, shipped
from handsim.objects import catalogue as cat
from handsim.objects.core import GraspObject

SPECS = catalogue_specs()
FAMILIES = {
    "cans": {"001_chips_can", "002_master_chef_can", "005_tomato_soup_can", "007_tuna_fish_can"},
    "boxes": {
        "003_cracker_box",
        "004_sugar_box",
        "008_pudding_box",
        "009_gelatin_box",
        "010_potted_meat_can",
        "036_wood_block",
        "061_foam_brick",
        "077_rubiks_cube",
        "062_dice",
    },
    "balls": {
        "054_softball",
        "055_baseball",
        "056_tennis_ball",
        "057_racquetball",
        "058_golf_ball",
        "053_mini_soccer_ball",
    },
    "fruit": {
        "013_apple",
        "017_orange",
        "014_lemon",
        "015_peach",
        "016_pear",
        "018_plum",
        "012_strawberry",
    },
    "bottles": {"006_mustard_bottle", "021_bleach_cleanser"},
    "kitchen": {"025_mug", "024_bowl", "029_plate", "019_pitcher_base"},
    "tools": {
        "040_large_marker",
        "043_phillips_screwdriver",
        "044_flat_screwdriver",
        "031_spoon",
        "030_fork",
        "032_knife",
        "033_spatula",
        "011_banana",
        "048_hammer",
        "035_power_drill",
    },
}


def _table_rows() -> dict[str, dict[str, str]]:
    with (asset_dir("objects") / "ycb_dimensions.csv").open(newline="") as fh:
        return {r["ycb_id"]: r for r in csv.DictReader(fh)}


def test_catalogue_covers_families_and_categories():
    ids = {e.ycb_id for e in entries()}
    assert len(ids) >= 30
    for family, members in FAMILIES.items():
        assert members <= ids, f"{family} missing {members - ids}"
    found = {load(s).category for s in SPECS}
    assert found == set(CATEGORIES)


@pytest.mark.parametrize("spec", SPECS)
def test_catalogue_object_matches_table(spec):
    obj = load(spec)
    row = _table_rows()[obj.ycb_id]
    entry = cat.find(obj.ycb_id)
    assert obj.mesh.is_watertight and obj.mesh.is_winding_consistent and obj.volume > 0
    # mass straight from the table (g -> kg)
    assert obj.mass == pytest.approx(float(row["mass_g"]) / 1000.0)
    # extents along the documented axes within 2 % of the table (mm)
    dims = cat.parse_dims(row["dims_mm"])
    expected = dict(entry.expected_extents_mm())
    for axes, value in zip(entry.axes, dims, strict=True):
        for a in axes:
            assert expected[a] == value
    assert expected, "every object checks at least one extent"
    for axis, value in expected.items():
        got = obj.extents["xyz".index(axis)] * 1000.0
        assert got == pytest.approx(value, rel=0.02), f"{spec} extent {axis}: {got:.1f} vs {value}"
    # origin at the centre of mass, inertia symmetric positive definite and consistent
    assert np.allclose(obj.center_mass, 0.0, atol=1e-9)
    assert np.allclose(obj.inertia, obj.inertia.T)
    moments, _ = obj.principal_inertia
    assert moments.min() > 0
    assert moments.max() <= moments.sum() - moments.max() + 1e-12  # triangle inequality
    assert 0 < obj.characteristic_length <= np.linalg.norm(obj.extents)
    assert obj.repairs == ()


@pytest.mark.parametrize("spec", SPECS)
def test_shipped_decomposition_is_current(spec):
    obj = load(spec)
    path = obj.decomposition_path
    assert path.parent == asset_dir("objects") / "cache", "committed decomposition is stale"
    parts = obj.convex_parts
    assert parts and all(p.is_convex for p in parts)
    hull_union_bounds = np.vstack([p.bounds for p in parts])
    assert np.allclose(hull_union_bounds.min(axis=0), obj.bounds[0], atol=2e-3)
    assert np.allclose(hull_union_bounds.max(axis=0), obj.bounds[1], atol=2e-3)
    with path.open() as fh:
        groups = sum(line.startswith("o ") for line in fh)
    assert groups == len(parts)


@pytest.mark.parametrize("entry", entries(), ids=lambda e: e.ycb_id)
def test_recipes_rebuild_the_shipped_meshes(entry):
    """The recipes, run with the installed manifold3d and trimesh, give the shipped mesh
    up to round-off (boolean libraries move vertices by nanometres between releases; a
    changed recipe moves them by millimetres)."""
    built = recipes.RECIPES[entry.recipe](**entry.recipe_kwargs()).mesh
    built.apply_translation(-built.center_mass)
    mesh = shipped.read_mesh(shipped.mesh_file(entry.ycb_id))
    gap_built = np.abs(trimesh.proximity.signed_distance(mesh, built.vertices)).max()
    gap_shipped = np.abs(trimesh.proximity.signed_distance(built, mesh.vertices)).max()
    assert max(gap_built, gap_shipped) < 1e-6, f"{entry.ycb_id}: recipe and shipped mesh differ"
    assert built.volume == pytest.approx(mesh.volume, rel=1e-6)
    assert np.allclose(built.bounds, mesh.bounds, atol=1e-6)


def test_shipped_mesh_files_are_canonical(tmp_path):
    """Rewriting a shipped mesh gives the same bytes: `handsim objects build` is
    reproducible and the files carry no time stamps."""
    for ycb_id in ("011_banana", "025_mug"):
        path = shipped.mesh_file(ycb_id)
        again = shipped.write_mesh(shipped.read_mesh(path), tmp_path / path.name)
        assert again.read_bytes() == path.read_bytes()


def test_scaled_catalogue_object_reuses_the_shipped_decomposition(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("HANDSIM_CACHE_DIR", str(tmp_path))
    full, half = load("ycb:mug"), load("ycb:mug", scale=0.5)
    status = half.decomposition_status()
    assert not status.ready and status.path.is_relative_to(tmp_path)
    with caplog.at_level("WARNING"):
        parts = half.convex_parts
    assert not caplog.records, "scaling the shipped decomposition needs no CoACD"
    assert len(parts) == len(full.convex_parts)
    for a, b in zip(parts, full.convex_parts, strict=True):  # written at 9 digits, re-hulled
        assert np.allclose(a.bounds, 0.5 * b.bounds, atol=1e-8)
        assert a.volume == pytest.approx(0.125 * b.volume, rel=1e-6)
    assert half.decomposition_status().reason == "cached"
    assert "method recipe" in status.path.read_text()


def test_stale_decomposition_is_announced_once(tmp_path, monkeypatch, caplog):
    """A decomposition made for another mesh is ignored, and the object, the reason and
    the cache path are said once on stderr before CoACD runs."""
    monkeypatch.setenv("HANDSIM_CACHE_DIR", str(tmp_path))
    stale = tmp_path / "stale.obj"
    decompose.write_parts_obj([trimesh.creation.box()], stale, ["mesh_sha256 0123"])
    mug = load("ycb:mug")
    obj = GraspObject(
        name="mug_copy", spec="x", mesh=mug.mesh, mass=0.1, shipped_decomposition=stale
    )
    status = obj.decomposition_status()
    assert not status.ready and "made for another mesh" in status.reason
    monkeypatch.setattr(decompose, "coacd", lambda mesh: [mesh.convex_hull])
    with caplog.at_level("WARNING"):
        obj._compute_parts(status)
        obj._compute_parts(status)
    messages = [r.getMessage() for r in caplog.records]
    assert len(messages) == 1
    assert "mug_copy" in messages[0] and "made for another mesh" in messages[0]
    assert str(status.path) in messages[0]


def test_analytic_oracles():
    box = load("ycb:cracker_box")
    a, b, c = box.extents
    m = box.mass
    assert np.allclose(
        np.diag(box.inertia), m / 12 * np.array([b**2 + c**2, a**2 + c**2, a**2 + b**2]), rtol=1e-9
    )
    ball = load("ycb:softball")
    r = 0.048
    assert ball.characteristic_length == pytest.approx(r, rel=1e-6)
    # polyhedral sphere: inertia within 1.5 % of the solid sphere's 2/5 m r^2
    assert np.allclose(np.diag(ball.inertia), 0.4 * ball.mass * r**2, rtol=0.015)
    assert load("ycb:golf_ball").category == "sphere_disk"
    assert load("ycb:rubiks_cube").category == "cube"
    assert load("ycb:chips_can").category == "prolate"
    assert load("ycb:cracker_box").category == "oblate"
    assert load("ycb:fork").category == "small_thin"


def test_spec_forms_and_errors():
    assert load("ycb:025").ycb_id == load("ycb:mug").ycb_id == "025_mug"
    small = load("ycb:mug", scale=0.5)
    assert np.allclose(small.extents, load("ycb:mug").extents * 0.5)
    assert small.mass == pytest.approx(load("ycb:mug").mass / 8)
    with pytest.raises(ValueError, match="unknown catalogue object 'nothing'"):
        load("ycb:nothing")
    with pytest.raises(ValueError, match="scale must be a positive number"):
        load("ycb:mug", scale=-1)
    with pytest.raises(ValueError, match="pybullet object must be"):
        load("pybullet:elephant")


@pytest.mark.parametrize(
    "spec", ["pybullet:duck", "pybullet:teddy", "pybullet:mug", "pybullet:random/007"]
)
def test_pybullet_data_objects(spec):
    obj = load(spec)
    assert obj.mesh.is_watertight and obj.volume > 0
    assert 0.02 < obj.extents.max() < 0.3  # URDF scale applied: centimetre-sized, not raw units
    assert np.allclose(obj.center_mass, 0, atol=1e-9)


def test_samples_deterministic_and_outward():
    obj = load("ycb:mug")
    p1, n1 = obj.sample_surface(300, seed=4)
    p2, n2 = obj.sample_surface(300, seed=4)
    p3, _ = obj.sample_surface(300, seed=5)
    assert p1.shape == n1.shape == (300, 3)
    assert np.array_equal(p1, p2) and np.array_equal(n1, n2)
    assert not np.allclose(p1, p3)
    assert np.allclose(np.linalg.norm(n1, axis=1), 1.0)
    d_out = obj.signed_distance(p1 + 1e-3 * n1, exact=True)
    d_in = obj.signed_distance(p1 - 5e-4 * n1, exact=True)
    assert np.all(d_out > 0) and np.all(d_in < 0)
    # even spacing: the nearest-neighbour gap is far more uniform than random sampling
    from scipy.spatial import cKDTree

    rand, _ = trimesh.sample.sample_surface(obj.mesh, 300, seed=4)
    nn_even = cKDTree(p1).query(p1, k=2)[0][:, 1]
    nn_rand = cKDTree(rand).query(rand, k=2)[0][:, 1]
    assert nn_even.min() > 2 * nn_rand.min()


@pytest.mark.parametrize("spec", ["ycb:mug", "ycb:banana", "ycb:sugar_box"])
def test_signed_distance_sign_and_accuracy(spec, tmp_path, monkeypatch):
    monkeypatch.setenv("HANDSIM_CACHE_DIR", str(tmp_path))
    obj = load(spec)
    rng = np.random.default_rng(0)
    pts, normals = obj.sample_surface(400, seed=1)
    offs = rng.uniform(-1.5e-3, 3e-3, (400, 1))
    near = pts + offs * normals
    far = rng.uniform(obj.bounds[0] - 0.02, obj.bounds[1] + 0.02, (300, 3))
    query = np.vstack([near, far])
    # reference: trimesh's closest point and ray-test containment
    _, dist, _ = trimesh.proximity.closest_point(obj.mesh, query)
    ref = np.where(obj.mesh.contains(query), -dist, dist)
    exact = obj.signed_distance(query, exact=True)
    resolved = np.abs(ref) > 1e-5
    assert np.array_equal(np.sign(exact[resolved]), np.sign(ref[resolved]))
    assert np.abs(exact - ref).max() < 5e-5  # agrees with trimesh to 50 µm
    fast = obj.signed_distance(near)
    assert np.abs(fast - ref[:400]).max() < 5e-4
    assert (
        np.all(np.sign(obj.signed_distance(far)) == np.sign(ref[400:]))
        or np.abs(ref[400:]).min() < 2e-3
    )
    c, d, n = obj.closest(near, exact=True)
    assert np.allclose(np.linalg.norm(c + d[:, None] * n - near, axis=1), 0, atol=1e-9)
    # the grid is cached on disk by mesh hash and reloads identically
    files = list((tmp_path / "sdf").glob("*.npz"))
    assert len(files) == 1
    again = load(spec)
    assert np.array_equal(again.signed_distance(near), fast)


def test_query_input_validation():
    obj = load("ycb:dice")
    with pytest.raises(ValueError, match=r"points must be \(n, 3\), got shape \(4, 2\)"):
        obj.signed_distance(np.zeros((4, 2)), exact=True)
    with pytest.raises(ValueError, match="finite"):
        obj.signed_distance(np.full((1, 3), np.nan), exact=True)


def test_mesh_hash_changes_with_geometry():
    a = load("ycb:dice")
    b = load("ycb:dice", scale=1.01)
    assert decompose.mesh_hash(a.mesh) == decompose.mesh_hash(load("ycb:dice").mesh)
    assert decompose.mesh_hash(a.mesh) != decompose.mesh_hash(b.mesh)
