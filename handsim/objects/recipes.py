"""Procedural recipes that build the YCB-like catalogue meshes.

Every recipe takes its dimensions in metres (already converted from the table's mm)
and returns a watertight :class:`trimesh.Trimesh` in metres. The catalogue file
(``objects/catalogue.toml``) says which table numbers feed which recipe argument and
along which mesh axes the table's extents lie; ``objects/README.md`` records the
modelling choices (wall thicknesses, handle sizes, ...).

Recipes are built from convex hulls of explicitly placed points (exact extents) and
solids of revolution, combined with manifold3d booleans, so every result is closed
and consistently wound. All recipes are deterministic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import trimesh

from handsim.errors import AssetError


class Built:
    """A recipe's result: the mesh and (lazily) convex parts whose union approximates it.

    ``parts()`` is only evaluated when a decomposition is needed (it may slice the
    mesh); ``transformed`` composes a 4x4 transform applied to both.
    """

    def __init__(
        self,
        mesh: trimesh.Trimesh,
        parts: Callable[[], list[trimesh.Trimesh]],
        transform: np.ndarray | None = None,
    ) -> None:
        self._mesh = mesh
        self._parts = parts
        self._transform = np.eye(4) if transform is None else transform

    @property
    def mesh(self) -> trimesh.Trimesh:
        return self._mesh.copy().apply_transform(self._transform)

    def parts(self) -> list[trimesh.Trimesh]:
        return [p.copy().apply_transform(self._transform) for p in self._parts()]

    def transformed(self, matrix: np.ndarray) -> Built:
        return Built(self._mesh, self._parts, np.asarray(matrix, float) @ self._transform)


def convex(mesh: trimesh.Trimesh) -> Built:
    """A convex recipe result: its own single part."""
    return Built(mesh, lambda: [mesh.convex_hull])


def composite(pieces: Sequence[trimesh.Trimesh]) -> Built:
    """Union of convex pieces; the pieces are the decomposition."""
    pieces = list(pieces)
    return Built(union(pieces), lambda: [p.convex_hull for p in pieces])


#: Sections around a circle; a multiple of 4 so that vertices sit on the ±x/±y axes
#: and circular extents are exact.
SECTIONS = 64


# --------------------------------------------------------------------------- primitives
def revolve(profile: Sequence[tuple[float, float]], sections: int = SECTIONS) -> trimesh.Trimesh:
    """Solid of revolution about z of ``profile`` : (m, 2) rows ``(r, z)``.

    The profile runs from the bottom pole to the top pole: its first and last rows
    must have ``r == 0`` and all others ``r > 0``.
    """
    prof = np.asarray(profile, dtype=float)
    if prof.ndim != 2 or prof.shape[1] != 2 or len(prof) < 3:
        raise AssetError(f"profile must be (m >= 3, 2), got shape {prof.shape}")
    if prof[0, 0] != 0 or prof[-1, 0] != 0 or np.any(prof[1:-1, 0] <= 0):
        raise AssetError("profile must start and end on the axis (r = 0) with r > 0 between")
    rings = prof[1:-1]
    theta = np.arange(sections) * (2 * np.pi / sections)
    ring_xyz = np.stack(
        [
            rings[:, :1] * np.cos(theta)[None, :],
            rings[:, :1] * np.sin(theta)[None, :],
            np.repeat(rings[:, 1:2], sections, axis=1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    n_ring = len(rings)
    bottom = len(ring_xyz)
    top = bottom + 1
    vertices = np.vstack([ring_xyz, [0, 0, prof[0, 1]], [0, 0, prof[-1, 1]]])
    j = np.arange(sections)
    jn = (j + 1) % sections
    faces = [np.stack([np.full(sections, bottom), jn, j], axis=1)]
    for i in range(n_ring - 1):
        a, b = i * sections + j, i * sections + jn
        c, d = (i + 1) * sections + jn, (i + 1) * sections + j
        faces += [np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)]
    last = (n_ring - 1) * sections
    faces.append(np.stack([np.full(sections, top), last + j, last + jn], axis=1))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of ``points`` : (m, 3)."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def sphere_points(center: Sequence[float], radius: float, subdivisions: int = 3) -> np.ndarray:
    """Vertices of an icosphere (vertices on the ±axes, so extents are exact)."""
    unit = trimesh.creation.icosphere(subdivisions=subdivisions).vertices
    return np.asarray(center, dtype=float) + radius * unit


def ellipse_points(
    center: Sequence[float], rx: float, ry: float, axis: str = "z", sections: int = SECTIONS
) -> np.ndarray:
    """Points of an ellipse with half-axes ``rx``, ``ry`` in the plane normal to ``axis``."""
    t = np.arange(sections) * (2 * np.pi / sections)
    u, v = rx * np.cos(t), ry * np.sin(t)
    zero = np.zeros_like(t)
    cols = {"z": (u, v, zero), "x": (zero, u, v), "y": (u, zero, v)}[axis]
    return np.asarray(center, dtype=float) + np.stack(cols, axis=1)


def union(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    return _checked(trimesh.boolean.union(list(meshes), engine="manifold"))


def difference(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    return _checked(trimesh.boolean.difference([a, b], engine="manifold"))


def intersection(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    return _checked(trimesh.boolean.intersection([a, b], engine="manifold"))


def _checked(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    if not mesh.is_watertight or mesh.volume <= 0:
        raise AssetError("a recipe boolean produced an open or empty mesh")
    return mesh


def box_at(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2)
    )


def shell(outer: list[tuple[float, float]], wall: float, bottom: float) -> trimesh.Trimesh:
    """Open-topped vessel: the solid of revolution ``outer`` minus an inner cavity.

    ``outer`` runs from the bottom centre (r=0) out and up to the rim (r>0) and is
    closed over the top; the cavity is the outer profile moved in by ``wall`` and up
    by ``bottom``, extended above the rim.
    """
    prof = np.asarray(outer, float)
    rim_r, rim_z = prof[-1]
    solid = revolve([*map(tuple, prof), (0.0, rim_z)])
    inner = [(0.0, prof[0, 1] + bottom)]
    for r, z in prof[1:]:
        inner.append((max(r - wall, 1e-4), max(z, prof[0, 1] + bottom)))
    inner.append((rim_r - wall, rim_z + 0.01))
    inner.append((0.0, rim_z + 0.01))
    return difference(solid, revolve(_monotone(inner)))


def _monotone(profile: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop profile rows that do not climb in z (keeps the revolved cavity simple)."""
    out = [profile[0]]
    for r, z in profile[1:]:
        if z > out[-1][1] + 1e-6 or r == 0.0:
            out.append((r, z))
    return out


# --------------------------------------------------------------------------- recipes
def cylinder(diameter: float, height: float) -> Built:
    """Can: solid cylinder, axis z."""
    return convex(trimesh.creation.cylinder(radius=diameter / 2, height=height, sections=SECTIONS))


def box(x: float, y: float, z: float) -> Built:
    return convex(trimesh.creation.box(extents=(x, y, z)))


def sphere(diameter: float) -> Built:
    return convex(hull(sphere_points((0, 0, 0), diameter / 2)))


def spheroid(diameter: float, length: float) -> Built:
    """Ellipsoid of revolution: ``diameter`` across x/y, ``length`` along z."""
    pts = sphere_points((0, 0, 0), 1.0) * np.array([diameter, diameter, length]) / 2
    return convex(hull(pts))


def two_sphere_fruit(diameter: float, height: float, top_ratio: float) -> Built:
    """Pear / strawberry: hull of a large and a small sphere on the z axis.

    The large sphere has ``diameter``; the small one ``top_ratio`` times its radius;
    they are placed so that the hull spans ``height`` along z. ``top_ratio`` < 1 puts
    the small sphere on top (pear); the strawberry is the same shape upside down.
    """
    r1 = diameter / 2
    r2 = top_ratio * r1
    c2 = height - r2
    if c2 <= r1 - r2:
        raise AssetError(f"height {height} too small for diameter {diameter}")
    return convex(hull(np.vstack([sphere_points((0, 0, r1), r1), sphere_points((0, 0, c2), r2)])))


def strawberry(diameter: float, height: float) -> Built:
    built = two_sphere_fruit(diameter, height, top_ratio=0.3)
    return built.transformed(trimesh.transformations.rotation_matrix(np.pi, (1, 0, 0)))


def pear(diameter: float, height: float) -> Built:
    return two_sphere_fruit(diameter, height, top_ratio=0.62)


def banana(thickness: float, length: float, bend_deg: float = 70.0) -> Built:
    """Curved swept capsule: spheres of diameter ``thickness`` along a circular arc.

    The arc (in the x-y plane, bulging towards -y) subtends ``bend_deg``; the radius
    of the ends tapers to 60 %. The hull of each consecutive sphere pair is one
    convex segment; the union is scaled along x so that the overall length along x
    is exactly ``length`` (a < 2 % stretch). Extent along z is ``thickness``.
    """
    n = 12
    half = np.radians(bend_deg) / 2
    t = np.linspace(-half, half, n)
    chord = length - thickness
    radius_arc = chord / (2 * np.sin(half))
    centers = np.stack([radius_arc * np.sin(t), -radius_arc * np.cos(t), np.zeros(n)], axis=1)
    taper = 1.0 - 0.4 * (np.abs(t) / half) ** 4
    radii = thickness / 2 * taper
    # keep the z extent = thickness: the middle sphere has full radius
    segs = [
        hull(
            np.vstack(
                [
                    sphere_points(centers[i], radii[i], 2),
                    sphere_points(centers[i + 1], radii[i + 1], 2),
                ]
            )
        )
        for i in range(n - 1)
    ]
    built = composite(segs)
    scale = np.diag([length / built.mesh.extents[0], 1.0, thickness / built.mesh.extents[2], 1.0])
    return built.transformed(scale)


def bottle(
    width_x: float, width_y: float, height: float, neck_ratio: float = 0.3, cap_frac: float = 0.12
) -> Built:
    """Flattened squeeze bottle: revolved body/shoulder/neck plus a cap, elliptical section.

    The body is a rounded cylinder up to 70 % of the height below the cap, a
    shoulder tapers to a neck of ``neck_ratio`` times the body radius; the cap
    occupies the top ``cap_frac`` of the height. Scaled to ``width_x`` x ``width_y``.
    The convex parts are the body below the neck, the neck and the cap (one hull of
    the whole body would fill the corner between shoulder and neck).
    """
    r = 0.5
    h_cap = cap_frac * height
    h_body = height - h_cap
    rn = neck_ratio * r
    prof = [(0.0, 0.0), (0.85 * r, 0.0), (0.97 * r, 0.02 * h_body), (r, 0.06 * h_body)]
    prof += [(r, 0.70 * h_body)]
    for s in np.linspace(0, 1, 7)[1:]:
        prof.append((rn + (r - rn) * np.cos(s * np.pi / 2), (0.70 + 0.25 * s) * h_body))
    prof += [(rn, h_body), (0.0, h_body)]
    z0 = h_body - 0.002
    cap = [
        (0.0, z0),
        (0.75 * rn, z0),
        (0.75 * rn, 0.99 * height),
        (0.6 * rn, height),
        (0.0, height),
    ]
    scale = np.diag([width_x, width_y, 1.0, 1.0])
    body, top = revolve(prof), revolve(cap)

    def parts() -> list[trimesh.Trimesh]:
        from handsim.objects.decompose import cell_hulls, slab_cells

        return [*cell_hulls(body, slab_cells(body.bounds, 2, [0.95 * h_body])), top.convex_hull]

    return Built(union([body, top]), parts).transformed(scale)


def vessel_handle(attach_x: float, z_lo: float, z_hi: float, reach: float, bar: float) -> Built:
    """A D-shaped handle on the +x side: a loop of ``bar`` thickness in the x-z plane.

    Built as a torus (diameter = the z span) stretched in x to reach ``reach`` beyond
    ``attach_x``, keeping only its half at x >= ``attach_x`` - bar so that it fuses
    with the wall.
    """
    zc = (z_lo + z_hi) / 2
    major = (z_hi - z_lo) / 2
    torus = trimesh.creation.torus(
        major_radius=major, minor_radius=bar / 2, major_sections=48, minor_sections=16
    )
    torus.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    torus.apply_scale(((reach + bar / 2) / (major + bar / 2), 1.0, 1.0))
    torus.apply_translation((attach_x, 0, zc))
    keep = box_at((attach_x - bar, -bar, z_lo - bar), (attach_x + reach + bar, bar, z_hi + bar))
    return intersection(torus, keep)


def _vessel(
    wall: trimesh.Trimesh,
    floor_z: float,
    handle: trimesh.Trimesh | None = None,
    handle_center: Sequence[float] = (0.0, 0.0, 0.0),
) -> Built:
    """A vessel whose convex parts are polar wedges of the wall and of a handle.

    The wall is cut at the heights of its profile's rows (between two of them every
    profile segment is straight, so a wedge's hull adds only the chord of its arc) and
    into :data:`SECTORS` wedges about z; the solid floor below ``floor_z`` into whole
    discs. A D handle is cut into :data:`HANDLE_SECTORS` wedges about the y-parallel
    axis through ``handle_center``, the centre of its loop.
    """
    pieces = [wall] + ([handle] if handle is not None else [])
    mesh = union(pieces) if handle is not None else wall

    def parts() -> list[trimesh.Trimesh]:
        from handsim.objects.decompose import cell_hulls, levels, polar_cells, wedge_cells

        out = cell_hulls(wall, polar_cells(wall.bounds, SECTORS, levels(wall), floor_z))
        if handle is not None:
            reach = float(np.linalg.norm(handle.extents)) + 0.01
            lo, hi = handle.bounds[:, 1] + (-0.01, 0.01)
            cells = wedge_cells(handle_center, 1, HANDLE_SECTORS, reach, (lo, hi))
            out += cell_hulls(handle, cells)
        return out

    return Built(mesh, parts)


#: Wedges around the axis for vessel walls: the hull of a wedge of an inner wall of
#: radius r stands at most r (1 - cos(pi / SECTORS)) into the cavity (1.1 mm at the
#: plate's 125 mm).
SECTORS = 24

#: Wedges around a D handle's loop (10 degrees each).
HANDLE_SECTORS = 36


def mug(diameter: float, height: float) -> Built:
    """Mug: cylindrical cup (4 mm wall, 6 mm bottom) with a D handle on +x."""
    r = diameter / 2
    cup = shell([(0.0, 0.0), (r, 0.0), (r, height)], wall=0.004, bottom=0.006)
    handle = vessel_handle(r - 0.002, 0.18 * height, 0.82 * height, reach=0.030, bar=0.010)
    return _vessel(cup, 0.006, handle, (r - 0.002, 0.0, 0.5 * height))


def pitcher(diameter: float, height: float) -> Built:
    """Pitcher base: slightly tapered jug (3 mm wall) with a large D handle on +x."""
    r = diameter / 2
    prof = [(0.0, 0.0), (0.92 * r, 0.0), (r, 0.05 * height), (r, 0.8 * height), (0.9 * r, height)]
    jug = shell(prof, wall=0.003, bottom=0.004)
    handle = vessel_handle(0.9 * r, 0.3 * height, 0.92 * height, reach=0.045, bar=0.018)
    return _vessel(jug, 0.004, handle, (0.9 * r, 0.0, 0.61 * height))


def bowl(diameter: float, height: float) -> Built:
    """Bowl: revolved curved wall (4 mm), foot of 40 % of the diameter."""
    r = diameter / 2
    prof = [(0.0, 0.0), (0.4 * r, 0.0)]
    for s in np.linspace(0, 1, 10)[1:]:
        prof.append(
            (0.4 * r + 0.6 * r * np.sin(s * np.pi / 2), height * (1 - np.cos(s * np.pi / 2)))
        )
    return _vessel(shell(prof, wall=0.004, bottom=0.004), 0.004)


def plate(diameter: float, height: float) -> Built:
    """Plate: flat well (60 % of the diameter) and a rim rising to ``height``; 4 mm thick."""
    r = diameter / 2
    prof = [(0.0, 0.0), (0.6 * r, 0.0)]
    for s in np.linspace(0, 1, 6)[1:]:
        prof.append((0.6 * r + 0.4 * r * s, height * s**1.5))
    return _vessel(shell(prof, wall=0.004, bottom=0.004), 0.004)


def marker(diameter: float, length: float, tip_frac: float = 0.12) -> Built:
    """Marker: cylinder with a conical writing tip, axis z (convex)."""
    r = diameter / 2
    body = length * (1 - tip_frac)
    prof = [(0.0, 0.0), (0.95 * r, 0.0), (r, 0.005), (r, body), (0.35 * r, length - 0.002)]
    prof += [(0.2 * r, length), (0.0, length)]
    return convex(revolve(prof))


def screwdriver(handle_diameter: float, length: float, tip: str = "phillips") -> Built:
    """Screwdriver along z: fluted-free handle (45 % of the length), 6 mm shaft, tip.

    ``tip`` "phillips" ends the shaft in a cone; "flat" in a flat blade 6 mm wide.
    """
    r = handle_diameter / 2
    lh = 0.45 * length
    rs = 0.003
    handle = revolve([(0, 0), (0.7 * r, 0), (r, 0.1 * lh), (r, 0.8 * lh), (0.6 * r, lh), (0, lh)])
    if tip == "phillips":
        shaft = revolve(
            [
                (0, lh - 0.005),
                (rs, lh - 0.005),
                (rs, length - 0.008),
                (0.001, length - 0.001),
                (0, length),
            ]
        )
        return composite([handle, shaft])
    if tip != "flat":
        raise AssetError(f"tip must be 'phillips' or 'flat', got {tip!r}")
    shaft = revolve([(0, lh - 0.005), (rs, lh - 0.005), (rs, length - 0.012), (0, length - 0.012)])
    blade = hull(
        np.array(
            [
                [-rs, -rs, length - 0.014],
                [rs, -rs, length - 0.014],
                [-rs, rs, length - 0.014],
                [rs, rs, length - 0.014],
                [-rs, -0.0005, length],
                [rs, -0.0005, length],
                [-rs, 0.0005, length],
                [rs, 0.0005, length],
            ]
        )
    )
    return composite([handle, shaft, blade])


def utensil(height: float, width: float, length: float, kind: str) -> Built:
    """Spoon, fork or knife along x, ``width`` along y, ``height`` along z.

    The head (40 % of the length) lies flat, 3 mm thick (the spoon's bowl is a 10 mm
    deep half-ellipsoid); the handle (12 mm wide, 4 mm thick) climbs to ``height`` at
    its end, as a real utensil's curved handle does.
    """
    lh = 0.4 * length
    t = 0.003
    parts: list[trimesh.Trimesh] = []
    if kind == "spoon":
        pts = sphere_points((0, 0, 0), 1.0) * np.array([lh / 2, width / 2, 0.010])
        pts = pts[pts[:, 2] <= 0] + (lh / 2, 0, 0.010)
        parts.append(
            hull(np.vstack([pts, ellipse_points((lh / 2, 0, 0.010 + t), lh / 2, width / 2)]))
        )
    elif kind == "fork":
        parts.append(box_at((0.45 * lh, -width / 2, 0), (lh + 0.005, width / 2, t)))
        tine_w = width / 7
        for k in range(4):
            y0 = -width / 2 + k * 2 * tine_w
            parts.append(box_at((0, y0, 0), (0.5 * lh, y0 + tine_w, t)))
    elif kind == "knife":
        parts.append(
            hull(
                np.array(
                    [
                        [0, -width / 2, 0],
                        [0, -width / 2 + 0.004, 0],
                        [lh + 0.005, -width / 2, 0],
                        [lh + 0.005, width / 2, 0],
                        [0, -width / 2, t],
                        [0, -width / 2 + 0.004, t],
                        [lh + 0.005, -width / 2, t],
                        [lh + 0.005, width / 2, t],
                    ]
                )
            )
        )
    else:
        raise AssetError(f"utensil kind must be spoon, fork or knife, got {kind!r}")
    top = height
    z0 = 0.0 if kind != "spoon" else 0.010
    hw, ht = 0.006, 0.004
    handle = hull(
        np.array(
            [
                [lh, -hw, z0],
                [lh, hw, z0],
                [lh, -hw, z0 + ht],
                [lh, hw, z0 + ht],
                [length, -hw, top - ht],
                [length, hw, top - ht],
                [length, -hw, top],
                [length, hw, top],
            ]
        )
    )
    parts.append(handle)
    return composite(parts)


def spatula(width: float, height: float, length: float) -> Built:
    """Spatula along x: flat head (40 % of the length, 4 mm thick, ``width`` across y)
    on the table, handle (22 x 12 mm) rising to ``height`` at its end."""
    lh = 0.4 * length
    head = box_at((0, -width / 2, 0), (lh, width / 2, 0.004))
    neck = hull(
        np.array(
            [
                [lh - 0.01, -0.011, 0],
                [lh - 0.01, 0.011, 0],
                [lh - 0.01, -0.011, 0.006],
                [lh - 0.01, 0.011, 0.006],
                [length, -0.011, height - 0.012],
                [length, 0.011, height - 0.012],
                [length, -0.011, height],
                [length, 0.011, height],
            ]
        )
    )
    return composite([head, neck])


def hammer(head_z: float, head_x: float, head_y: float, length: float) -> Built:
    """Hammer along z: handle (26 x 20 mm oval) and a head box on top.

    The table's dimensions are the head only (``head_x`` x ``head_y`` x ``head_z``);
    the whole hammer is ``length`` long (table note: about 333 mm).
    """
    h0 = length - head_z
    handle = hull(
        np.vstack(
            [
                ellipse_points((0, 0, 0), 0.010, 0.013),
                ellipse_points((0, 0, h0 + 0.005), 0.012, 0.015),
            ]
        )
    )
    head = box_at((-head_x / 2, -head_y / 2, h0), (head_x / 2, head_y / 2, length))
    return composite([handle, head])


def power_drill(grip_y: float, body_d: float, length: float, height: float) -> Built:
    """Pistol-grip drill: barrel along x (``body_d``), chuck, grip (``grip_y`` thick),
    battery base; overall ``length`` along x, ``body_d`` along y, ``height`` along z."""
    rb = body_d / 2
    zb = height - rb
    barrel = hull(
        np.vstack(
            [
                ellipse_points((0, 0, zb), rb, rb, "x"),
                ellipse_points((0.75 * length, 0, zb), rb, rb, "x"),
            ]
        )
    )
    chuck = hull(
        np.vstack(
            [
                ellipse_points((0.74 * length, 0, zb), 0.017, 0.017, "x"),
                ellipse_points((length, 0, zb), 0.010, 0.010, "x"),
            ]
        )
    )
    gy = grip_y / 2
    base_h = 0.035
    grip = hull(
        np.array(
            [
                [0.10 * length, -gy, zb],
                [0.35 * length, -gy, zb],
                [0.10 * length, gy, zb],
                [0.35 * length, gy, zb],
                [0.02 * length, -gy, base_h],
                [0.27 * length, -gy, base_h],
                [0.02 * length, gy, base_h],
                [0.27 * length, gy, base_h],
            ]
        )
    )
    base = box_at((0.0, -rb, 0.0), (0.45 * length, rb, base_h))
    return composite([barrel, chuck, grip, base])


#: recipe name -> builder
RECIPES: dict[str, Callable[..., Built]] = {
    "cylinder": cylinder,
    "box": box,
    "sphere": sphere,
    "spheroid": spheroid,
    "pear": pear,
    "strawberry": strawberry,
    "banana": banana,
    "bottle": bottle,
    "mug": mug,
    "pitcher": pitcher,
    "bowl": bowl,
    "plate": plate,
    "marker": marker,
    "screwdriver": screwdriver,
    "utensil": utensil,
    "spatula": spatula,
    "hammer": hammer,
    "power_drill": power_drill,
}
