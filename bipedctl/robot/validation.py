"""URDF checks against a robot spec, done on the URDF's XML before Pinocchio builds a model.

Each check raises :class:`~bipedctl.errors.URDFError` naming the link, joint or
frame at fault and how to fix it. Checks that need kinematics (axes in the world,
one shared hip point) run on the Pinocchio model in :mod:`bipedctl.model.robot`.

The checks read only the kinematic tree (joint name, type, parent, child, axis)
and each link's mass, with the URDF defaults: no ``<axis>`` is x, no mass value is
0. They parse with the standard library's ElementTree, not yourdfpy, whose import
pulls in trimesh and SciPy (docs/simulation.md, Speed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

from bipedctl.errors import URDFError
from bipedctl.robot.spec import SIDES, RobotSpec

_MOVING = ("revolute", "continuous", "prismatic", "floating", "planar")


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` as the checks see it.

    Attributes:
        name: The joint's name.
        type: revolute, continuous, prismatic, fixed, floating or planar.
        parent: Its parent link.
        child: Its child link.
        axis: ``<axis xyz>`` in the joint frame (URDF default: x).
    """

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, ...]


@dataclass(frozen=True)
class UrdfTree:
    """The kinematic tree of a URDF and its links' masses.

    Attributes:
        joints: The joints in file order.
        link_masses: ``{link: mass [kg]}``; None for a link without ``<inertial>``
            (an ``<inertial>`` without a mass value has mass 0, as in URDF).
    """

    joints: tuple[UrdfJoint, ...]
    link_masses: dict[str, float | None]


def read_urdf_tree(urdf_path: Path) -> UrdfTree:
    """The joints and link masses of the URDF at ``urdf_path``.

    Raises:
        URDFError: The file is not well-formed XML, or a joint lacks its name,
            parent or child.
    """
    where = f"URDF '{urdf_path}'"
    try:
        root = ElementTree.parse(urdf_path).getroot()
    except (ElementTree.ParseError, OSError) as exc:
        raise URDFError(
            f"cannot parse {where}: {exc}", "check that it is well-formed URDF XML"
        ) from exc
    try:
        joints = tuple(
            UrdfJoint(
                name=element.attrib["name"],
                type=element.get("type", ""),
                parent=_required(element, "parent").attrib["link"],
                child=_required(element, "child").attrib["link"],
                axis=_axis(element.find("axis")),
            )
            for element in root.findall("joint")
        )
        masses = {
            element.attrib["name"]: _mass(element.find("inertial"))
            for element in root.findall("link")
        }
    except (KeyError, ValueError) as exc:
        raise URDFError(
            f"cannot parse {where}: a joint or link lacks {exc} or has a bad number",
            "give every <link> a name, every <joint> a name, <parent link> and <child link>,"
            " and numbers to <axis xyz> and <mass value>",
        ) from exc
    return UrdfTree(joints=joints, link_masses=masses)


def _required(element: ElementTree.Element, tag: str) -> ElementTree.Element:
    found = element.find(tag)
    if found is None:
        raise KeyError(f"<{tag}>")
    return found


def _axis(element: ElementTree.Element | None) -> tuple[float, ...]:
    if element is None:
        return (1.0, 0.0, 0.0)
    return tuple(float(x) for x in element.get("xyz", "1 0 0").split())


def _mass(inertial: ElementTree.Element | None) -> float | None:
    if inertial is None:
        return None
    mass = inertial.find("mass")
    return 0.0 if mass is None else float(mass.get("value", 0.0))


def validate_urdf(urdf_path: Path, spec: RobotSpec) -> UrdfTree:
    """Check that the URDF at ``urdf_path`` is the planar biped ``spec`` describes.

    Checks: the file parses; the torso is the root link; every leg is
    torso -hip-> thigh -knee-> shank, then a point foot below the shank or an ankle
    joint on it, with revolute hips, knees and ankles (joints between them fixed or
    locked); every moving body (a link with the links fixed or locked below it) has
    positive mass; no other
    moving joint exists unless locked. That the hinges turn about ±y is checked in the
    world, on the model with the locked joints at their positions.

    Returns:
        The URDF's tree.

    Raises:
        URDFError: The first failed check, naming the item and the fix.
    """
    tree = read_urdf_tree(urdf_path)
    joints = {joint.name: joint for joint in tree.joints}
    links = tree.link_masses
    parent_joint = {joint.child: joint for joint in tree.joints}
    where = f"URDF '{urdf_path.name}'"

    if spec.torso_link not in links:
        raise URDFError(
            f"{where} has no link '{spec.torso_link}' (spec torso_link)",
            f"set torso_link to one of: {', '.join(links)}",
        )
    if spec.torso_link in parent_joint:
        raise URDFError(
            f"torso link '{spec.torso_link}' is a child of joint"
            f" '{parent_joint[spec.torso_link].name}' in {where}",
            "the URDF must be rooted at the torso; the planar base is added by bipedctl",
        )
    for side in SIDES:
        _check_leg(spec, side, joints, links, parent_joint, where)

    ankles = {spec.legs[side].ankle_joint for side in SIDES} - {""}
    declared = set(spec.actuated_joints()) | set(spec.locked_joints) | ankles
    for joint in tree.joints:
        if joint.type in _MOVING and joint.name not in declared:
            raise URDFError(
                f"{where} has a moving joint '{joint.name}' ({joint.type}) that the spec does not"
                " name as a hip, knee or ankle",
                "bipedctl models two-segment legs (hip, knee, and a point foot or an ankle):"
                f" lock it with locked_joints = ['{joint.name}'] in the spec, or make it fixed",
            )
    kept = {joint.child for joint in tree.joints
            if joint.type in _MOVING and joint.name not in spec.locked_joints}  # fmt: skip
    children: dict[str, list[str]] = {}
    for joint in tree.joints:
        if joint.type not in _MOVING or joint.name in spec.locked_joints:
            children.setdefault(joint.parent, []).append(joint.child)
    for name in sorted(kept | {spec.torso_link}):
        # A moving body is its link and every link fixed or locked below it.
        body, stack = [], [name]
        while stack:
            link = stack.pop()
            body.append(link)
            stack.extend(children.get(link, []))
        masses = [links.get(link) for link in body]
        if not sum(m or 0.0 for m in masses) > 0:
            own = links.get(name)
            rest = " (nor the links fixed or locked to it)" if len(body) > 1 else ""
            raise URDFError(
                f"link '{name}' in {where} moves but has "
                + ("no <inertial>" if own is None else f"mass {own}")
                + rest,
                "give it an <inertial> with mass > 0 and its inertia about the COM",
            )
    return tree


def _check_leg(
    spec: RobotSpec,
    side: str,
    joints: dict[str, UrdfJoint],
    links: dict[str, float | None],
    parent_joint: dict[str, UrdfJoint],
    where: str,
) -> None:
    leg = spec.legs[side]
    roles = [("hip_joint", leg.hip_joint), ("knee_joint", leg.knee_joint)]
    if leg.ankle_joint:
        roles.append(("ankle_joint", leg.ankle_joint))
    for role, name in roles:
        joint = joints.get(name)
        if joint is None:
            raise URDFError(
                f"{where} has no joint '{name}' (spec legs.{side}.{role})",
                f"use one of: {', '.join(joints)}",
            )
        if joint.type not in ("revolute", "continuous"):
            raise URDFError(
                f"joint '{name}' (legs.{side}.{role}) is '{joint.type}', not revolute",
                "hips, knees and ankles must be revolute or continuous joints",
            )
    hip, knee = joints[leg.hip_joint], joints[leg.knee_joint]
    locked = set(spec.locked_joints)

    def hangs_rigidly(link: str, ancestor: str) -> bool:
        """Whether ``link`` is ``ancestor`` or joined to it by fixed or locked joints only."""
        while link != ancestor:
            joint = parent_joint.get(link)
            if joint is None or (joint.type in _MOVING and joint.name not in locked):
                return False
            link = joint.parent
        return True

    if not hangs_rigidly(hip.parent, spec.torso_link):
        raise URDFError(
            f"hip joint '{hip.name}' hangs from link '{hip.parent}', which is not fixed to"
            f" the torso '{spec.torso_link}'",
            "the hip must join the torso (or a link fixed or locked to it) to the thigh",
        )
    if not hangs_rigidly(knee.parent, hip.child):
        raise URDFError(
            f"knee joint '{knee.name}' hangs from '{knee.parent}', not from the thigh"
            f" '{hip.child}' moved by '{hip.name}'",
            "each leg must be torso -hip-> thigh -knee-> shank (joints between hip and knee"
            " may be fixed or listed in locked_joints)",
        )
    if leg.ankle_joint:
        ankle = joints[leg.ankle_joint]
        if not hangs_rigidly(ankle.parent, knee.child):
            raise URDFError(
                f"ankle joint '{ankle.name}' (legs.{side}.ankle_joint) hangs from"
                f" '{ankle.parent}', not from the shank '{knee.child}' moved by '{knee.name}'",
                "name the ankle pitch joint below that leg's knee (joints between may be"
                " fixed or locked)",
            )
        return
    if leg.foot_frame not in links:
        raise URDFError(
            f"{where} has no foot link '{leg.foot_frame}' (spec legs.{side}.foot_frame)",
            "add a massless foot link on a fixed joint at the shank tip, or name an existing link",
        )
    link = leg.foot_frame
    while link != knee.child:
        joint = parent_joint.get(link)
        if joint is None or link == spec.torso_link:
            raise URDFError(
                f"foot '{leg.foot_frame}' (legs.{side}.foot_frame) is not below the shank"
                f" '{knee.child}' of knee '{knee.name}'",
                "name the point-foot link at the tip of that leg's shank",
            )
        if joint.type in _MOVING and joint.name not in locked:
            raise URDFError(
                f"leg '{side}' has a third segment: joint '{joint.name}' between knee"
                f" '{knee.name}' and foot '{leg.foot_frame}'",
                "bipedctl models two-segment legs with point feet: make that joint fixed or"
                " lock it (locked_joints), or name it the leg's ankle_joint (a foot body)",
            )
        link = joint.parent
