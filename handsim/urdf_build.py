"""Generate the hand models (``urdf/<model>/<model>.urdf`` and ``poses.toml``) from
SynGrasp's paradigmatic-hand DH table.

Run ``python -m handsim.urdf_build`` to rewrite every model in :data:`MODELS`; a test
checks the committed files equal a fresh build. ``hand15`` is the table as SynGrasp
defines it (scaled); ``hand15a`` is the same hand with anthropometric thumb segment
lengths (:data:`BUCHHOLZ_THUMB_RATIOS`); everything else, joint names, axes, limits,
coupling and the synergy data's meaning included, is shared.

Conversion (classic DH, H_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)): the
link moved by joint i has the frame F_{i-1} Rz(theta_i + q_i), i.e. it rotates about
its own z axis, its phalanx lies along its +x axis from the origin to (a_i, 0, d_i),
and joint i+1 sits at the constant offset Tz(d_i) Tx(a_i) Rx(alpha_i) Rz(theta_{i+1})
from it. The first joint's origin is the finger base (translation from the table,
rotation B = [[0,-1,0],[1,0,0],[0,0,1]]) times Rz(theta_1); the fingertip frame is a
fixed child at Tz(d_4) Tx(a_4) Rx(alpha_4). Every URDF joint axis is therefore +z and
URDF forward kinematics equals DH forward kinematics exactly (up to rounding of the
printed numbers, which are written with 17 significant digits).
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from handsim import hand_poses
from handsim.assets import asset_dir

#: One factor scales every DH length (and base position) from SynGrasp's paradigmatic
#: hand (wrist origin to middle fingertip 165 mm) to an adult hand of 186.5 mm.
SCALE = 1.13

#: Finger base rotation of the paradigmatic hand (SGparadigmatic.m).
BASE_ROTATION = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

FINGERS = ("thumb", "index", "middle", "ring", "little")

#: Phalanx capsule radius per finger (m).
CAPSULE_RADIUS = {
    "thumb": 0.0095,
    "index": 0.0085,
    "middle": 0.0085,
    "ring": 0.008,
    "little": 0.008,
}

#: Palm box: x half-width, y length from the wrist origin, z thickness (m). The palm's
#: palmar face is at z = -PALM_THICKNESS / 2 (the palm faces -z).
PALM_HALF_WIDTH = 0.036
PALM_THICKNESS = 0.022

PALM_MASS = 0.30  # kg
PHALANX_DENSITY = 1100.0  # kg/m^3, soft tissue and bone
MIN_LINK_MASS = 0.005  # kg, for the zero-length abduction links
FRAME_MASS = 1e-5  # kg, for the fingertip and keypoint marker frames

#: Joint limits (rad). Fingers from the AAOS ranges of motion (MCP -20..90 deg, PIP
#: 0..100 deg, DIP = 2/3 PIP); abduction and the thumb's DH coordinates are set
#: around the synergy data (see urdf/hand15/README.md for the reasoning).
LIMITS = {
    "thumb_1": (-1.75, 0.0),
    "thumb_2": (0.7, 2.5),
    "thumb_3": (-1.2, 0.4),
    "thumb_4": (-0.35, 1.4),
    "index_abd": (-0.35, 0.7),
    "middle_abd": (0.0, 0.0),
    "ring_abd": (-0.7, 0.35),
    "little_abd": (-0.9, 0.35),
}
MCP_LIMITS = (-0.35, 1.5708)
PIP_LIMITS = (0.0, 1.7453)

#: DIP = DIP_RATIO * PIP (synergy data; 2:3 DIP:PIP ratio of seed 003).
DIP_RATIO = 2.0 / 3.0

#: Thumb segment lengths as fractions of hand length (metacarpal, proximal, distal
#: phalanx), from Buchholz, Armstrong and Goldstein (1992), "Anthropometric data for
#: describing the kinematics of the human hand", Ergonomics 35(3), 261-273.
BUCHHOLZ_THUMB_RATIOS = (0.251, 0.196, 0.158)

#: The thumb's DH rows whose ``a`` is a segment length: metacarpal, proximal, distal.
THUMB_SEGMENT_JOINTS = ("thumb_2", "thumb_3", "thumb_4")

JOINT_EFFORT = 1.0  # N m, URDF effort limit (the simulator sets its own caps)
JOINT_VELOCITY = 3.0  # rad/s


@dataclass(frozen=True)
class DHRow:
    finger: str
    joint: str
    alpha: float
    a: float  # m, scaled
    theta: float
    d: float  # m, scaled
    base: tuple[float, float, float]  # m, scaled


@dataclass(frozen=True)
class Model:
    """A hand model the generator writes: a name (the folder, the URDF file and the
    ``<robot>`` name, hence ``Hand.name``) and how it departs from the DH table.

    thumb_ratios : the thumb's metacarpal, proximal and distal segment lengths as
        fractions of the hand length (:func:`hand_length`); None keeps the table's.
    note : one sentence for the URDF's header comment.
    """

    name: str
    scale: float = SCALE
    thumb_ratios: tuple[float, float, float] | None = None
    note: str = ""


#: Every shipped model, in the order ``python -m handsim.urdf_build`` writes them.
MODELS = {
    "hand15": Model("hand15"),
    "hand15a": Model(
        "hand15a",
        thumb_ratios=BUCHHOLZ_THUMB_RATIOS,
        note="Thumb segments 0.251 / 0.196 / 0.158 of the hand length "
        "(Buchholz, Armstrong and Goldstein 1992).",
    ),
}


def get_model(model: str | Model) -> Model:
    """A :class:`Model` by name (or the model itself); unknown names raise naming the
    choices."""
    if isinstance(model, Model):
        return model
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}")
    return MODELS[model]


def hand_length(rows: list[DHRow]) -> float:
    """Wrist origin to the straight middle fingertip (m): the anthropometric hand length."""
    middle = [r for r in rows if r.finger == "middle"]
    return middle[0].base[1] + sum(r.a for r in middle)


def thumb_lengths(model: str | Model) -> tuple[float, ...]:
    """The model's thumb metacarpal, proximal and distal segment lengths (m)."""
    a = {r.joint: r.a for r in model_rows(model)}
    return tuple(a[j] for j in THUMB_SEGMENT_JOINTS)


def with_thumb_lengths(rows: list[DHRow], lengths) -> list[DHRow]:
    """The rows with the thumb's segment lengths (DH ``a`` of thumb_2..4, m) replaced;
    base, axes (alpha, theta) and offsets d unchanged."""
    lengths = tuple(float(x) for x in lengths)
    if len(lengths) != 3 or not all(x > 0 for x in lengths):
        raise ValueError(f"thumb lengths must be three positive lengths (m), got {lengths}")
    new = dict(zip(THUMB_SEGMENT_JOINTS, lengths, strict=True))
    return [replace(r, a=new[r.joint]) if r.joint in new else r for r in rows]


def model_rows(model: str | Model = "hand15") -> list[DHRow]:
    """The scaled DH rows (m) of a model: the table, then the model's thumb lengths."""
    model = get_model(model)
    rows = read_dh_table(scale=model.scale)
    if model.thumb_ratios is not None:
        length = hand_length(rows)
        rows = with_thumb_lengths(rows, [f * length for f in model.thumb_ratios])
    return rows


def read_dh_table(path: Path | None = None, scale: float = SCALE) -> list[DHRow]:
    """Read the paradigmatic-hand DH table (mm) and return scaled rows (m)."""
    path = path or asset_dir("urdf") / "hand15" / "paradigmatic_hand_dh.csv"
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            rows.append(
                DHRow(
                    finger=r["finger"],
                    joint=r["joint"],
                    alpha=float(r["alpha_rad"]),
                    a=float(r["a_mm"]) * 1e-3 * scale,
                    theta=float(r["theta_rad"]),
                    d=float(r["d_mm"]) * 1e-3 * scale,
                    base=tuple(
                        float(r[k]) * 1e-3 * scale for k in ("base_x_mm", "base_y_mm", "base_z_mm")
                    ),
                )
            )
    return rows


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def translation(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def dh_matrix(alpha: float, a: float, theta: float, d: float) -> np.ndarray:
    """Classic DH transform H = Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    return rot_z(theta) @ translation(0, 0, d) @ translation(a, 0, 0) @ rot_x(alpha)


def finger_base(row: DHRow) -> np.ndarray:
    base = np.eye(4)
    base[:3, :3] = BASE_ROTATION
    base[:3, 3] = row.base
    return base


def dh_forward(rows: list[DHRow], q: dict[str, float]) -> dict[str, np.ndarray]:
    """Reference DH forward kinematics: palm_from_frame_i for every joint's frame i.

    ``q`` maps joint names to angles (all 20 joints). Returns the frame at the end of
    each DH row (frame i), keyed by joint name; the last row's frame is the fingertip.
    """
    out: dict[str, np.ndarray] = {}
    for finger in FINGERS:
        chain = [r for r in rows if r.finger == finger]
        t = finger_base(chain[0])
        for r in chain:
            t = t @ dh_matrix(r.alpha, r.a, r.theta + q.get(r.joint, 0.0), r.d)
            out[r.joint] = t
    return out


def _rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    r = rotation
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.isclose(abs(pitch), math.pi / 2, abs_tol=1e-12):
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    else:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def _num(x: float) -> str:
    if abs(x) < 1e-15:
        x = 0.0
    return repr(float(x))


def _origin(t: np.ndarray) -> str:
    xyz = " ".join(_num(v) for v in t[:3, 3])
    rpy = " ".join(_num(v) for v in _rpy(t[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _capsule_inertial(length: float, radius: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre and diagonal inertia of a capsule along +x from 0 to ``length``."""
    mass = PHALANX_DENSITY * (math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3)
    mass = max(mass, MIN_LINK_MASS)
    full = length + 2 * radius  # treated as a solid cylinder of the capsule's length
    i_axial = 0.5 * mass * radius**2
    i_trans = mass * (3 * radius**2 + full**2) / 12.0
    return mass, np.array([length / 2, 0.0, 0.0]), np.array([i_axial, i_trans, i_trans])


def _inertial_xml(mass: float, centre: np.ndarray, diag: np.ndarray, indent: str) -> str:
    c = " ".join(_num(v) for v in centre)
    return (
        f"{indent}<inertial>\n"
        f'{indent}  <origin xyz="{c}" rpy="0 0 0"/>\n'
        f'{indent}  <mass value="{_num(mass)}"/>\n'
        f'{indent}  <inertia ixx="{_num(diag[0])}" ixy="0" ixz="0" iyy="{_num(diag[1])}" '
        f'iyz="0" izz="{_num(diag[2])}"/>\n'
        f"{indent}</inertial>\n"
    )


def _capsule_xml(length: float, radius: float, indent: str, colour: str) -> str:
    """Visual + collision capsule along +x from 0 to length (URDF capsules are along z)."""
    centre = f'<origin xyz="{_num(length / 2)} 0 0" rpy="0 {_num(math.pi / 2)} 0"/>'
    geom = f'<capsule radius="{_num(radius)}" length="{_num(length)}"/>'
    return (
        f"{indent}<visual>\n{indent}  {centre}\n{indent}  <geometry>{geom}</geometry>\n"
        f'{indent}  <material name="{colour}"/>\n{indent}</visual>\n'
        f"{indent}<collision>\n{indent}  {centre}\n{indent}  <geometry>{geom}</geometry>\n"
        f"{indent}</collision>\n"
    )


def _frame_link(name: str) -> str:
    """A massless marker frame; a tiny inertial keeps PyBullet from assigning 1 kg."""
    body = _inertial_xml(FRAME_MASS, np.zeros(3), np.full(3, 1e-9), "    ")
    return f'  <link name="{name}">\n{body}  </link>\n'


def joint_limits(joint: str) -> tuple[float, float]:
    if joint in LIMITS:
        return LIMITS[joint]
    if joint.endswith("_mcp"):
        return MCP_LIMITS
    if joint.endswith("_pip"):
        return PIP_LIMITS
    if joint.endswith("_dip"):
        return (PIP_LIMITS[0] * DIP_RATIO, PIP_LIMITS[1] * DIP_RATIO)
    raise KeyError(joint)


#: Keypoint name -> (parent link, xyz in the link frame, outward pad normal in the link frame)
def keypoint_frames(rows: list[DHRow]) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """The seven key parts of seed 004's simplified model as fixed frames.

    Fingertip pads sit on the palmar side of the distal phalanx at its tip: in the
    distal link frame (x along the phalanx, z the flexion axis) the flexion direction
    is +y, so the pad is at (a_4, r, 0) with outward normal +y. This holds for the
    thumb too (a test checks that the thumb pad faces the finger pads at the mean
    posture). The palm keypoints lie on the palmar face (normal -z).
    """
    out: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}
    for finger in FINGERS:
        last = [r for r in rows if r.finger == finger][-1]
        radius = CAPSULE_RADIUS[finger]
        out[f"{finger}_tip"] = (
            f"{last.joint}_link",
            np.array([last.a, radius, 0.0]),
            np.array([0.0, 1.0, 0.0]),
        )
    base_y = max(r.base[1] for r in rows)
    palm_z = -PALM_THICKNESS / 2
    out["palm_centre"] = (
        "palm",
        np.array([0.0, 0.45 * base_y, palm_z]),
        np.array([0.0, 0.0, -1.0]),
    )
    out["palm_forward"] = (
        "palm",
        np.array([0.0, 0.85 * base_y, palm_z]),
        np.array([0.0, 0.0, -1.0]),
    )
    return out


def _frame_with_z(normal: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is ``normal`` (keypoint frames carry the normal as +z)."""
    z = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def build_urdf(model: str | Model = "hand15") -> str:
    """Return the URDF text of a model (:data:`MODELS`).

    Long because it writes the URDF's elements in file order."""
    model = get_model(model)
    rows = model_rows(model)
    base_y = max(r.base[1] for r in rows)
    note = f" {model.note}" if model.note else ""
    out = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by `python -m handsim.urdf_build` from paradigmatic_hand_dh.csv "
        f"(SynGrasp paradigmatic hand), scale {model.scale}.{note} Do not edit by hand. -->\n",
        f'<robot name="{model.name}">\n',
        '  <material name="skin"><color rgba="0.87 0.72 0.60 1"/></material>\n',
        '  <material name="palm"><color rgba="0.80 0.64 0.52 1"/></material>\n',
        '  <material name="marker"><color rgba="0.9 0.1 0.1 1"/></material>\n',
    ]
    # Palm: a box from the wrist origin to the finger bases, plus a thenar capsule
    # towards the thumb base.
    palm_len = base_y
    thumb_row = next(r for r in rows if r.finger == "thumb")
    thenar_a = np.array([-0.5 * PALM_HALF_WIDTH, 0.25 * base_y, 0.0])
    thenar_b = np.array(thumb_row.base) * np.array([0.85, 0.9, 1.0])
    thenar_vec = thenar_b - thenar_a
    thenar_len = float(np.linalg.norm(thenar_vec))
    thenar_mid = (thenar_a + thenar_b) / 2
    thenar_yaw = math.atan2(thenar_vec[1], thenar_vec[0])
    thenar_r = 0.5 * PALM_THICKNESS
    box_i = (
        PALM_MASS
        / 12.0
        * np.array(
            [
                palm_len**2 + PALM_THICKNESS**2,
                (2 * PALM_HALF_WIDTH) ** 2 + PALM_THICKNESS**2,
                (2 * PALM_HALF_WIDTH) ** 2 + palm_len**2,
            ]
        )
    )
    box_origin = f'<origin xyz="0 {_num(palm_len / 2)} 0" rpy="0 0 0"/>'
    box_geom = f'<box size="{_num(2 * PALM_HALF_WIDTH)} {_num(palm_len)} {_num(PALM_THICKNESS)}"/>'
    thenar_origin = (
        f'<origin xyz="{" ".join(_num(v) for v in thenar_mid)}" '
        f'rpy="0 {_num(math.pi / 2)} {_num(thenar_yaw)}"/>'
    )
    thenar_geom = f'<capsule radius="{_num(thenar_r)}" length="{_num(thenar_len)}"/>'
    out.append('  <link name="palm">\n')
    out.append(_inertial_xml(PALM_MASS, np.array([0.0, palm_len / 2, 0.0]), box_i, "    "))
    for tag in ("visual", "collision"):
        mat = '\n      <material name="palm"/>' if tag == "visual" else ""
        out.append(
            f"    <{tag}>\n      {box_origin}\n      <geometry>{box_geom}</geometry>{mat}\n"
            f"    </{tag}>\n"
        )
        out.append(
            f"    <{tag}>\n      {thenar_origin}\n      <geometry>{thenar_geom}</geometry>{mat}\n"
            f"    </{tag}>\n"
        )
    out.append("  </link>\n")

    for finger in FINGERS:
        chain = [r for r in rows if r.finger == finger]
        parent = "palm"
        offset = finger_base(chain[0])
        radius = CAPSULE_RADIUS[finger]
        for r in chain:
            link = f"{r.joint}_link"
            lo, hi = joint_limits(r.joint)
            origin = offset @ rot_z(r.theta)
            out.append(f'  <joint name="{r.joint}" type="revolute">\n')
            out.append(f'    <parent link="{parent}"/>\n    <child link="{link}"/>\n')
            out.append(f"    {_origin(origin)}\n")
            out.append('    <axis xyz="0 0 1"/>\n')
            out.append(
                f'    <limit lower="{_num(lo)}" upper="{_num(hi)}" effort="{_num(JOINT_EFFORT)}" '
                f'velocity="{_num(JOINT_VELOCITY)}"/>\n'
            )
            out.append('    <dynamics damping="0.01" friction="0.0"/>\n')
            if r.joint.endswith("_dip"):
                pip = r.joint.replace("_dip", "_pip")
                out.append(
                    f'    <mimic joint="{pip}" multiplier="{_num(DIP_RATIO)}" offset="0"/>\n'
                )
            out.append("  </joint>\n")
            length = math.hypot(r.a, r.d)
            mass, centre, diag = _capsule_inertial(length, radius)
            out.append(f'  <link name="{link}">\n')
            out.append(_inertial_xml(mass, centre, diag, "    "))
            if length > 0:
                out.append(_capsule_xml(length, radius, "    ", "skin"))
            out.append("  </link>\n")
            parent = link
            offset = translation(0, 0, r.d) @ translation(r.a, 0, 0) @ rot_x(r.alpha)
        # DH fingertip frame (end of the last row), as a fixed child.
        out.append(f'  <joint name="{finger}_dh_tip_joint" type="fixed">\n')
        out.append(f'    <parent link="{parent}"/>\n    <child link="{finger}_dh_tip"/>\n')
        out.append(f"    {_origin(offset)}\n  </joint>\n")
        out.append(_frame_link(f"{finger}_dh_tip"))

    # Keypoints: fixed frames whose +z axis is the outward pad normal.
    for name, (parent, xyz, normal) in keypoint_frames(rows).items():
        t = np.eye(4)
        t[:3, :3] = _frame_with_z(normal)
        t[:3, 3] = xyz
        out.append(f'  <joint name="{name}_joint" type="fixed">\n')
        out.append(f'    <parent link="{parent}"/>\n    <child link="{name}"/>\n')
        out.append(f"    {_origin(t)}\n  </joint>\n")
        out.append(_frame_link(name))
    out.append("</robot>\n")
    return "".join(out)


def urdf_path(model: str | Model = "hand15") -> Path:
    name = get_model(model).name
    return asset_dir("urdf") / name / f"{name}.urdf"


def build_poses(model: str | Model = "hand15", urdf: Path | None = None) -> str:
    """Return the text of a model's ``poses.toml`` (computed from the synergy data and
    the model's URDF: ``urdf``, by default the committed file; :mod:`handsim.hand_poses`)."""
    model = get_model(model)
    return hand_poses.build_poses(model.name, urdf or urdf_path(model))


def write_model(model: str | Model, folder: Path) -> None:
    """Write a model's URDF, then its poses.toml (which depends on the URDF's
    kinematics); a poses.toml as good as the fresh one (:func:`hand_poses.keep_committed`) is
    left as it is, so that regenerating an unchanged model changes no file."""
    model = get_model(model)
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / f"{model.name}.urdf"
    urdf.write_text(build_urdf(model))
    poses = folder / "poses.toml"
    fresh = build_poses(model, urdf)
    if not (poses.is_file() and hand_poses.keep_committed(poses.read_text(), fresh, urdf)):
        poses.write_text(fresh)


def main(argv: list[str] | None = None) -> int:
    """Rewrite every model of :data:`MODELS` in ``urdf/<model>/`` (or, given a folder,
    in ``FOLDER/<model>/``)."""
    root = Path(argv[0]) if argv else asset_dir("urdf")
    for name in MODELS:
        write_model(name, root / name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
