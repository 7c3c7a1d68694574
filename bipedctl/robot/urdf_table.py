r"""URDF from a parameter table: a Table-1-style TOML file → planar biped URDF + spec.

Papers give a biped as a table: per link a mass, a length, where the COM sits and
an inertia. :func:`table_to_urdf` turns such a table (strict TOML, read by
:func:`load_table`) into the URDF bipedctl models (written with yourdfpy) and the
robot spec beside it, so ``bc.load_robot(spec_path)`` works. The table's keys,
each checked (an unknown key is an error):

* top level: ``name`` (robot name, spec ``name`` and URDF ``<robot name>``),
  ``description``, ``ankle_actuated``, ``ankle_torque_limit_Nm`` (required if
  the ankle is actuated), ``leg_y_offset_m`` (hips at y = ±offset, default
  0.08 m, for the viewer only: y does not enter planar dynamics);
* ``[torso]``, ``[thigh]``, ``[shank]`` (the legs are symmetric): ``mass_kg``,
  ``length_m``, ``com_m`` measured from the end ``com_from``, ``inertia_kgm2``
  about the point ``inertia_about``, optional ``visual_radius_m``;
* ``[hip]``, ``[knee]``: ``lower_rad``, ``upper_rad``, ``effort_Nm``,
  ``velocity_rad_s`` (both legs);
* ``[sole]``: ``heel_m``, ``toe_m`` and the optional ``[foot]``, as in the spec;
* optional ``[paper_limits]``: ``theta_lower_rad``, ``theta_upper_rad`` (as in the spec).

Conventions. Each link is a segment; its COM lies on the segment (planar: no
lateral offset). The ends of a link are named after what sits there:

============  ==================  ===================================================
link          ends                frame origin, direction of the segment
============  ==================  ===================================================
torso         ``hip``, ``top``    at the hip, up (+z): ``top`` is the far end
thigh         ``hip``, ``knee``   at the hip, down (−z)
shank         ``knee``, ``foot``  at the knee, down (−z): ``foot`` is the point foot
============  ==================  ===================================================

``com_m`` is the distance from the end ``com_from`` towards the other end, so
``0 ≤ com_m ≤ length_m``; the COM sits at :math:`s` from the frame origin,

.. math:: s = \text{com\_m} \text{ (from the origin end)}, \qquad
          s = \text{length\_m} - \text{com\_m} \text{ (from the far end)},

at z = +s in the torso and z = −s in a leg link. ``inertia_about`` is ``"com"``
or an end of the link; an inertia about an end at distance r from the COM (the
axis through that end, parallel to y) is moved to the COM with the
parallel-axis theorem

.. math:: I_{com} = I_{end} - m r^2, \qquad r = |s_{end} - s|,

which must stay positive. The URDF gets I_com as ``ixx = iyy = izz`` (only iyy
enters planar dynamics; the others keep the tensor physical).

The URDF: rooted at ``torso`` (frame origin at the hip); per side
``{side}_hip`` torso → ``{side}_thigh`` and ``{side}_knee`` thigh →
``{side}_shank``, revolute about +y, a positive angle turning the distal link
backwards (−x) so a positive knee angle flexes the knee like a human's; a
massless ``{side}_foot`` on the fixed joint ``{side}_foot_joint`` at the shank
tip (a point foot). Left is +y. Visuals are primitives: a box for the torso
(2r deep, 2(offset + r) wide), cylinders of radius r for the thighs and shanks,
a sphere of the shank's radius at each foot; r defaults to 0.03 m.

Example::

    from bipedctl.robot.urdf_table import table_to_urdf
    urdf_path, spec_path = table_to_urdf("urdf/tables/rabbit.table.toml", "rabbit.urdf")
    robot = bc.load_robot(spec_path)
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from bipedctl.config import from_mapping, read_toml
from bipedctl.errors import BipedctlError
from bipedctl.robot.spec import SIDES, FootSpec, PaperLimits, SoleSpec, feet_problem

#: Names of each link's two ends: (frame-origin end, far end).
LINK_ENDS: dict[str, tuple[str, str]] = {
    "torso": ("hip", "top"),
    "thigh": ("hip", "knee"),
    "shank": ("knee", "foot"),
}
#: Direction of each link's segment from its frame origin along z (torso up, legs down).
_LINK_DIRECTION_Z = {"torso": 1.0, "thigh": -1.0, "shank": -1.0}
#: Visual colours (RGBA), named materials of the URDF.
_COLORS = {
    "torso": (0.25, 0.45, 0.75, 1.0),
    "leg_left": (0.85, 0.45, 0.2, 1.0),
    "leg_right": (0.35, 0.65, 0.35, 1.0),
    "foot": (0.2, 0.2, 0.2, 1.0),
}
_Y_AXIS = np.array([0.0, 1.0, 0.0])


class TableError(BipedctlError):
    """A robot parameter table is malformed: unknown key, bad value, unphysical inertia."""


@dataclass(frozen=True)
class LinkTable:
    """One link's row of the table.

    Attributes:
        mass_kg: Mass [kg], > 0.
        length_m: Length between the link's two ends [m], > 0.
        com_m: Distance of the COM from the end ``com_from`` along the link [m].
        com_from: The end ``com_m`` is measured from (:data:`LINK_ENDS`).
        inertia_kgm2: Rotational inertia about the y axis through ``inertia_about`` [kg·m²].
        inertia_about: ``"com"`` or an end of the link.
        visual_radius_m: Radius of the link's visual [m].
    """

    mass_kg: float
    length_m: float
    com_m: float
    com_from: str
    inertia_kgm2: float
    inertia_about: str
    visual_radius_m: float = 0.03


@dataclass(frozen=True)
class JointTable:
    """Limits of one joint kind (hip or knee), the same on both legs.

    Attributes:
        lower_rad, upper_rad: Position limits [rad], URDF ``<limit>``.
        effort_Nm: Torque limit [N·m].
        velocity_rad_s: Velocity limit [rad/s].
    """

    lower_rad: float
    upper_rad: float
    effort_Nm: float
    velocity_rad_s: float


@dataclass(frozen=True)
class RobotTable:
    """A parsed, checked robot parameter table (keys: module docstring).

    Attributes:
        name: Robot name (spec ``name``; ``bc.load_robot(name)`` once shipped).
        torso, thigh, shank: The links' rows.
        hip, knee: The joints' limits.
        ankle_actuated: Whether the stance ankle has a motor.
        sole: Heel and toe in the foot frame (spec ``[sole]``).
        description: One line for ``bipedctl robots``.
        ankle_torque_limit_Nm: Ankle torque limit [N·m]; required if actuated. Left
            out, the spec's default (no limit) applies, e.g. to virtual ankles.
        leg_y_offset_m: Hips at y = ±offset [m], for the viewer only.
        paper_limits: Optional limits on θ1..θ5, copied into the spec.
        foot: Optional foot body on an ankle joint, copied into the spec.
    """

    name: str
    torso: LinkTable
    thigh: LinkTable
    shank: LinkTable
    hip: JointTable
    knee: JointTable
    ankle_actuated: bool
    sole: SoleSpec
    description: str = ""
    ankle_torque_limit_Nm: float | None = None
    leg_y_offset_m: float = 0.08
    paper_limits: PaperLimits | None = None
    foot: FootSpec | None = None

    def link(self, role: str) -> LinkTable:
        """The row of ``role`` ("torso", "thigh" or "shank")."""
        link: LinkTable = getattr(self, role)
        return link

    def com_offset_m(self, role: str) -> float:
        """Distance s of the COM from the link's frame origin along its segment [m]."""
        link = self.link(role)
        origin_end = LINK_ENDS[role][0]
        return link.com_m if link.com_from == origin_end else link.length_m - link.com_m

    def inertia_about_com_kgm2(self, role: str) -> float:
        """Inertia about the y axis through the COM [kg·m²] (parallel-axis theorem)."""
        link = self.link(role)
        if link.inertia_about == "com":
            return link.inertia_kgm2
        lever_m = self.com_distance_from_m(role, link.inertia_about)
        return link.inertia_kgm2 - link.mass_kg * lever_m**2

    def com_distance_from_m(self, role: str, end: str) -> float:
        """Distance r from the end ``end`` of the link ``role`` to its COM [m]."""
        s = self.com_offset_m(role)
        return s if end == LINK_ENDS[role][0] else self.link(role).length_m - s


def load_table(path: str | Path) -> RobotTable:
    """Read and check a robot parameter table.

    Raises:
        TableError: Missing file, unknown or missing key, wrong type, or a value
            that is not physical (the message names the item and the fix).
    """
    path = Path(path)
    if not path.is_file():
        raise TableError(
            f"robot table '{path}' does not exist",
            "pass the path of a table TOML (see urdf/tables/ for examples)",
        )
    table = from_mapping(RobotTable, read_toml(path, TableError), "", TableError, str(path))
    _check_table(table, path)
    return table


def table_to_urdf(
    table_path: str | Path, urdf_path: str | Path, spec_path: str | Path | None = None
) -> tuple[Path, Path]:
    """Write the URDF and the robot spec described by a parameter table.

    Args:
        table_path: The table TOML (keys: module docstring).
        urdf_path: URDF file to write.
        spec_path: Spec TOML to write; default the URDF path with ``.toml``. Its
            ``urdf`` key is relative to the spec's folder.

    Returns:
        ``(urdf_path, spec_path)`` as written.

    Raises:
        TableError: The table is bad, or the spec path is not a ``.toml`` file
            or would overwrite the table.
    """
    table_path, urdf_path = Path(table_path), Path(urdf_path)
    spec_path = urdf_path.with_suffix(".toml") if spec_path is None else Path(spec_path)
    table = load_table(table_path)
    if spec_path.suffix != ".toml":
        raise TableError(
            f"spec path '{spec_path}' does not end in .toml",
            "load_robot tells a spec by its .toml suffix: name it e.g. robot.toml",
        )
    for label, output in (("URDF", urdf_path), ("spec", spec_path)):
        if output.resolve() == table_path.resolve():
            raise TableError(
                f"writing the {label} '{output}' would overwrite the table",
                "name tables *.table.toml and give other output paths (-o, --spec)",
            )
    urdf_path.parent.mkdir(parents=True, exist_ok=True)
    spec_path.parent.mkdir(parents=True, exist_ok=True)
    note = (
        f" Generated by `bipedctl urdf from-table` from {_relative(table_path, urdf_path)}:"
        " edit the table and regenerate. Rooted at the torso (frame at the hip); the"
        " planar base is added by bipedctl. "
    )
    tree = yourdfpy.URDF(robot=_urdf_robot(table), build_scene_graph=False).write_xml()
    tree.getroot().addprevious(etree.Comment(note))
    tree.write(str(urdf_path), xml_declaration=True, pretty_print=True, encoding="UTF-8")
    spec_path.write_text(_spec_text(table, table_path, urdf_path, spec_path), encoding="utf-8")
    return urdf_path, spec_path


# -- checks ---------------------------------------------------------------------------


def _check_table(table: RobotTable, path: Path) -> None:
    """Raise TableError for the first value that is not physical."""

    def fail(problem: str, fix: str) -> TableError:
        return TableError(f"{path}: {problem}", fix)

    if not table.name:
        raise fail("name is empty", 'give the robot a name, e.g. name = "my_biped"')
    for role, ends in LINK_ENDS.items():
        link = table.link(role)
        for key in ("mass_kg", "length_m", "inertia_kgm2", "visual_radius_m"):
            value = getattr(link, key)
            if not (math.isfinite(value) and value > 0):
                raise fail(f"{role}.{key} = {value} is not positive", f"give {role}.{key} > 0")
        for key, allowed in (("com_from", ends), ("inertia_about", ("com", *ends))):
            value = getattr(link, key)
            if value not in allowed:
                raise fail(
                    f"{role}.{key} = {value!r} is not a point of the {role}",
                    f"use one of {', '.join(repr(a) for a in allowed)}",
                )
        if not (math.isfinite(link.com_m) and 0 <= link.com_m <= link.length_m):
            raise fail(
                f"{role}.com_m = {link.com_m} m puts the COM outside the link"
                f" ({role}.length_m = {link.length_m} m)",
                f"measure the COM along the link from the '{link.com_from}' end (com_from):"
                " 0 <= com_m <= length_m",
            )
        if not table.inertia_about_com_kgm2(role) > 0:
            lever = table.com_distance_from_m(role, link.inertia_about)
            raise fail(
                f"{role}.inertia_kgm2 = {link.inertia_kgm2} kg·m² about the"
                f" {link.inertia_about} is not more than m·r² ="
                f" {link.mass_kg * lever**2:.6g} kg·m² (COM {lever:.6g} m away), so the"
                " inertia about the COM would not be positive",
                "check the value; if it is about the COM, set inertia_about = 'com'",
            )
    for role in ("hip", "knee"):
        joint: JointTable = getattr(table, role)
        if not (math.isfinite(joint.lower_rad) and joint.lower_rad < joint.upper_rad):
            raise fail(
                f"{role} limits [{joint.lower_rad}, {joint.upper_rad}] rad are empty",
                "give lower_rad < upper_rad",
            )
        for key in ("effort_Nm", "velocity_rad_s"):
            value = getattr(joint, key)
            if not (math.isfinite(value) and value > 0):
                raise fail(f"{role}.{key} = {value} is not positive", f"give {role}.{key} > 0")
    if table.ankle_actuated and not (
        table.ankle_torque_limit_Nm is not None and table.ankle_torque_limit_Nm > 0
    ):
        raise fail(
            f"ankle_actuated = true with ankle_torque_limit_Nm = {table.ankle_torque_limit_Nm}",
            "give the ankle motor's limit, ankle_torque_limit_Nm > 0",
        )
    if not (math.isfinite(table.leg_y_offset_m) and table.leg_y_offset_m >= 0):
        raise fail(
            f"leg_y_offset_m = {table.leg_y_offset_m} is negative",
            "give the hips' distance from the mid-plane, >= 0 (left is +y)",
        )
    problem = feet_problem(table.sole, table.foot, table.ankle_actuated)
    if problem is not None:
        raise fail(*problem)


# -- URDF -----------------------------------------------------------------------------


def _placement(y_m: float = 0.0, z_m: float = 0.0) -> np.ndarray:
    """Homogeneous 4×4 transform of a pure translation in the y–z plane [m]."""
    transform = np.eye(4)
    transform[1:3, 3] = (y_m, z_m)
    return transform


def _visual(origin_z_m: float, geometry: yourdfpy.Geometry, material: str) -> yourdfpy.Visual:
    return yourdfpy.Visual(
        origin=_placement(z_m=origin_z_m), geometry=geometry, material=yourdfpy.Material(material)
    )


def _link(table: RobotTable, role: str, name: str, material: str) -> yourdfpy.Link:
    """The URDF link of ``role``: inertial at its COM, a primitive visual along the segment."""
    link = table.link(role)
    direction = _LINK_DIRECTION_Z[role]
    inertia = table.inertia_about_com_kgm2(role)
    inertial = yourdfpy.Inertial(
        origin=_placement(z_m=direction * table.com_offset_m(role)),
        mass=link.mass_kg,
        inertia=np.diag([inertia, inertia, inertia]),
    )
    radius = link.visual_radius_m
    if role == "torso":
        width = 2 * (table.leg_y_offset_m + radius)
        geometry = yourdfpy.Geometry(box=yourdfpy.Box(size=[2 * radius, width, link.length_m]))
    else:
        geometry = yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius, link.length_m))
    visual = _visual(direction * link.length_m / 2, geometry, material)
    return yourdfpy.Link(name=name, inertial=inertial, visuals=[visual])


def _revolute(
    name: str, parent: str, child: str, origin: np.ndarray, joint: JointTable
) -> yourdfpy.Joint:
    limit = yourdfpy.Limit(
        effort=joint.effort_Nm,
        velocity=joint.velocity_rad_s,
        lower=joint.lower_rad,
        upper=joint.upper_rad,
    )
    return yourdfpy.Joint(
        name=name,
        type="revolute",
        parent=parent,
        child=child,
        origin=origin,
        axis=_Y_AXIS.copy(),
        limit=limit,
    )


def _urdf_robot(table: RobotTable) -> yourdfpy.Robot:
    """The yourdfpy description of the table's biped (conventions: module docstring)."""
    links = [_link(table, "torso", "torso", "torso")]
    joints = []
    for side, y_sign in zip(SIDES, (1.0, -1.0), strict=True):
        material = f"leg_{side}"
        thigh, shank, foot = f"{side}_thigh", f"{side}_shank", f"{side}_foot"
        hip_origin = _placement(y_m=y_sign * table.leg_y_offset_m)
        knee_origin = _placement(z_m=-table.thigh.length_m)
        joints += [
            _revolute(f"{side}_hip", "torso", thigh, hip_origin, table.hip),
            _revolute(f"{side}_knee", thigh, shank, knee_origin, table.knee),
            yourdfpy.Joint(
                name=f"{side}_foot_joint",
                type="fixed",
                parent=shank,
                child=foot,
                origin=_placement(z_m=-table.shank.length_m),
            ),
        ]
        sphere = yourdfpy.Geometry(sphere=yourdfpy.Sphere(table.shank.visual_radius_m))
        links += [
            _link(table, "thigh", thigh, material),
            _link(table, "shank", shank, material),
            yourdfpy.Link(name=foot, visuals=[_visual(0.0, sphere, "foot")]),
        ]
    materials = [
        yourdfpy.Material(name, color=yourdfpy.Color(rgba=np.array(rgba)))
        for name, rgba in _COLORS.items()
    ]
    return yourdfpy.Robot(name=table.name, links=links, joints=joints, materials=materials)


# -- spec -----------------------------------------------------------------------------


def _relative(path: Path, beside: Path) -> str:
    """``path`` relative to the folder of the file ``beside``, with forward slashes."""
    return Path(os.path.relpath(path.resolve(), beside.resolve().parent)).as_posix()


def _toml(value: object) -> str:
    """A TOML literal for a string, bool, number or array of numbers."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, int | float):
        return repr(float(value))  # shortest round-trip form; inf and nan are TOML too
    raise TypeError(f"no TOML literal for {value!r}")  # pragma: no cover


def _spec_text(table: RobotTable, table_path: Path, urdf_path: Path, spec_path: Path) -> str:
    """The robot spec (docs/model.md keys) naming the generated URDF's parts."""
    lines = [
        "# bipedctl robot spec generated by `bipedctl urdf from-table` from"
        f" {_relative(table_path, spec_path)}:",
        "# edit the table and regenerate. Keys: docs/model.md.",
        f"name = {_toml(table.name)}",
        f"urdf = {_toml(_relative(urdf_path, spec_path))}",
        f"description = {_toml(table.description)}",
        'torso_link = "torso"',
        f"ankle_actuated = {_toml(table.ankle_actuated)}",
    ]
    if table.ankle_torque_limit_Nm is not None:
        lines.append(f"ankle_torque_limit_Nm = {_toml(table.ankle_torque_limit_Nm)}")
    for side in SIDES:
        lines += [
            "",
            f"[legs.{side}]",
            f'hip_joint = "{side}_hip"',
            f'knee_joint = "{side}_knee"',
            f'foot_frame = "{side}_foot"',
        ]
    lines += ["", "[sole]"]
    lines += [f"{f.name} = {_toml(getattr(table.sole, f.name))}" for f in fields(SoleSpec)]
    if table.foot is not None:
        lines += ["", "[foot]"]
        lines += [f"{f.name} = {_toml(getattr(table.foot, f.name))}" for f in fields(FootSpec)]
    if table.paper_limits is not None:
        lines += ["", "[paper_limits]"]
        lines += [
            f"{f.name} = {_toml(getattr(table.paper_limits, f.name))}" for f in fields(PaperLimits)
        ]
    lines += [
        "",
        "# Equal to the URDF's <limit> (checked when the robot loads).",
        "[joint_limits_rad]",
    ]
    for side in SIDES:
        for role in ("hip", "knee"):
            joint: JointTable = getattr(table, role)
            lines.append(f"{side}_{role} = {_toml((joint.lower_rad, joint.upper_rad))}")
    return "\n".join(lines) + "\n"
