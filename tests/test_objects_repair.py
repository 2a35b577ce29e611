"""Bad-mesh corpus built here: each case gets its documented outcome; CLI check/list/show."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from handsim.cli import main
from handsim.errors import AssetError
from handsim.objects import load


def _write(mesh: trimesh.Trimesh, path):
    mesh.export(str(path))
    return path


def _raw_obj(path, vertices, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_nan_vertex_is_removed_and_hole_filled(tmp_path):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    v = np.vstack([box.vertices, [[np.nan, 0.0, 0.0]]])
    f = np.vstack([box.faces, [[0, 1, 8]]])
    obj = load(str(_raw_obj(tmp_path / "nan.obj", v, f)))
    assert obj.mesh.is_watertight
    assert any("NaN/inf" in r for r in obj.repairs)
    assert obj.volume == pytest.approx(0.05**3, rel=1e-6)


def test_empty_file_is_a_clear_error(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    with pytest.raises(AssetError, match="mesh file is empty"):
        load(str(path))


def test_non_mesh_file_is_a_clear_error(tmp_path):
    path = tmp_path / "notes.obj"
    path.write_text("this is not a mesh\n")
    with pytest.raises(AssetError, match="contains no triangles"):
        load(str(path))
    binary = tmp_path / "noise.ply"
    binary.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(AssetError):
        load(str(binary))


def test_open_box_gets_filled(tmp_path):
    box = trimesh.creation.box(extents=(0.04, 0.06, 0.08))
    top = box.face_normals[:, 2] > 0.9
    open_box = trimesh.Trimesh(box.vertices, box.faces[~top], process=False)  # lid removed
    obj = load(str(_write(open_box, tmp_path / "open.stl")))
    assert obj.mesh.is_watertight
    assert "filled holes" in obj.repairs
    assert obj.volume == pytest.approx(0.04 * 0.06 * 0.08, rel=1e-6)


def test_open_surface_falls_back_to_convex_hull(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    keep = sphere.triangles_center[:, 2] < 0.01  # a bowl-like open cap, hole too big to fill
    cap = trimesh.Trimesh(sphere.vertices, sphere.faces[keep], process=False)
    obj = load(str(_write(cap, tmp_path / "cap.ply")))
    assert obj.mesh.is_watertight and obj.mesh.is_convex
    assert any("using its convex hull" in r for r in obj.repairs)


def test_inside_out_cube_is_inverted(tmp_path):
    cube = trimesh.creation.box(extents=(0.03, 0.03, 0.03))
    cube.invert()
    assert cube.volume < 0
    obj = load(str(_write(cube, tmp_path / "inverted.off")))
    assert obj.volume == pytest.approx(0.03**3, rel=1e-6)
    assert any("inside out" in r for r in obj.repairs)
    d = obj.signed_distance(np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]), exact=True)
    assert d[0] < 0 < d[1]


def test_millimetre_scaled_object_warns_and_rescales(tmp_path):
    cube = trimesh.creation.box(extents=(30.0, 30.0, 30.0))  # a 30 mm cube saved in mm
    path = _write(cube, tmp_path / "mm.stl")
    obj = load(str(path))
    assert any(r.startswith("warning:") and "millimetres" in r for r in obj.repairs)
    fixed = load(str(path), scale=0.001)
    assert fixed.extents == pytest.approx([0.03] * 3)
    assert not any("millimetres" in r for r in fixed.repairs)


def test_flat_mesh_is_unusable(tmp_path):
    flat = trimesh.Trimesh(
        [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], [[0, 1, 2], [1, 3, 2]]
    )
    with pytest.raises(AssetError, match="flat"):
        load(str(_write(flat, tmp_path / "flat.obj")))


def test_duplicate_and_degenerate_faces_removed(tmp_path):
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    f = np.vstack([box.faces, box.faces[:2], [[0, 0, 1]]])
    obj = load(str(_raw_obj(tmp_path / "dup.obj", box.vertices, f)))
    assert obj.mesh.is_watertight
    assert any("duplicate faces" in r for r in obj.repairs)
    assert any("degenerate faces" in r for r in obj.repairs)


def test_urdf_and_unsupported_paths(tmp_path):
    mesh = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    _write(mesh, tmp_path / "part.obj")
    (tmp_path / "part.urdf").write_text(
        '<robot name="p"><link name="l"><inertial><mass value="0.25"/></inertial>'
        '<visual><geometry><mesh filename="part.obj" scale="0.01 0.01 0.01"/></geometry></visual>'
        "</link></robot>"
    )
    obj = load(str(tmp_path / "part.urdf"))
    assert obj.mass == pytest.approx(0.25)
    assert obj.extents == pytest.approx([0.01, 0.02, 0.03])
    with pytest.raises(ValueError, match="is no file; use ycb:<name>"):
        load(str(tmp_path / "missing.xyz"))


def test_cli_check_outcomes(tmp_path, capsys):
    cube = trimesh.creation.box(extents=(0.03, 0.03, 0.03))
    cube.invert()
    good = _write(cube, tmp_path / "inverted.stl")
    assert main(["objects", "check", str(good)]) == 0
    out = capsys.readouterr().out
    assert "usable" in out and "inside out" in out
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    assert main(["objects", "check", str(empty)]) == 1
    assert "unusable: mesh file is empty" in capsys.readouterr().out


def test_cli_list_and_show(tmp_path, capsys):
    assert main(["objects", "list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split() == ["spec", "ycb_id", "shape_tag", "category", "extents_mm", "mass_g"]
    mug = next(line for line in lines if line.startswith("ycb:025_mug"))
    assert mug.split()[-1] == "118.0"
    out = tmp_path / "dice.png"
    assert main(["objects", "show", "ycb:dice", "--out", str(out)]) == 0
    from PIL import Image

    img = np.asarray(Image.open(out))
    assert img.shape[2] == 3 and img.std() > 5  # not a blank frame
    assert main(["objects", "show", "ycb:nothing", "--out", str(out)]) == 2
