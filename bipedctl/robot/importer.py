"""Planarize a 3-D URDF biped: find its legs and feet, and write the robot spec.

``bipedctl robots import NAME|URDF --out SPEC.toml`` (and :func:`import_robot`)
reads a humanoid's URDF (an example-robot-data robot by name, or a path) and writes
the spec that makes it a planar biped for bipedctl. The rules, each reported to the
user as a guess to confirm (:attr:`ImportedSpec.guesses`):

* **Torso**: the URDF's root link (the planar base is attached there).
* **Legs**: the two branches from the torso whose lowest link (at the zero
  posture) is lowest; the one whose first hinge lies at +y is the left leg.
* **Roles**: along each leg, the hinges whose world axis is ±y at the zero posture
  are, in order from the torso, the hip pitch, the knee and the ankle pitch. A leg
  with only two ends in a point foot (its lowest link).
* **Locks**: every other moving joint is locked. Joints on the legs (yaw, roll) are
  held at 0, which keeps both legs in parallel sagittal planes; the others (waist,
  arms, head) at the SRDF posture when one is given, else at 0.
* **Sole**: heel, toe and sole plane are the bounds, in the ``{side}_sole`` frame
  (the ankle's origin, world axes), of the foot's collision geometry: every vertex
  of a mesh (a COLLADA mesh turned to Z-up, :mod:`bipedctl.robot.collada`), every
  corner of a primitive's bounding box, of the links the ankle moves. The lowest z
  is the sole plane; of the points within 5 mm of it (the ones a flat floor
  touches), the rearmost x is the heel and the foremost the toe; rounded to 0.1 mm.
  A foot without collision geometry uses its visual geometry; a foot with neither
  gets the default sole (both reported).
* **Forward** is +x: a knee bends forward (its posture angle, or the middle of its
  range, moves the foot backwards). A robot whose knees bend the other way faces
  −x: its torso is turned by ``base_yaw_rad = π`` on the planar base.
* **Limits**: effort, range and velocity are the URDF's (the spec overrides them
  with ``torque_limits_Nm`` and ``joint_limits_rad``); reported: a kept hinge with
  no positive ``effort``, left and right limits that differ, a posture outside them.

A robot that cannot be planarized fails with an error naming the joint or link: a
closed kinematic chain (a link that is the child of two joints, as in Cassie's
SDF), a leg with fewer than two ±y hinges, a kept hinge tilted out of the sagittal
plane by the locks.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from bipedctl.config import mapping_toml
from bipedctl.errors import RobotNotFoundError, SpecError, URDFError
from bipedctl.robot.collada import up_axis_rotation
from bipedctl.robot.frames import turn_root_body, world_axis
from bipedctl.robot.meshes import mesh_loader
from bipedctl.robot.packages import package_robots_dir
from bipedctl.robot.rounding import snapped_urdf
from bipedctl.robot.spec import SIDES
from bipedctl.robot.urdf_parser import model_from_xml, native_stderr
from bipedctl.robot.validation import read_urdf_tree

_PACKAGE = "example-robot-data"
_AXIS_TOLERANCE = 1e-9
_SOLE_DECIMALS = 4  # 0.1 mm
#: A hinge within this of ±y is in the sagittal plane [rad]; rounding is snapped at _SNAP_RAD.
_PLANAR_RAD = 1e-12
_SNAP_RAD = 1e-5
_SOLE_BAND_M = 5e-3

#: The six ways a robot may stand: (axis, sign) of "down".
_DOWN_DIRECTIONS = {"-z": (2, -1.0), "+z": (2, 1.0), "-y": (1, -1.0), "+y": (1, 1.0),
                    "-x": (0, -1.0), "+x": (0, 1.0)}  # fmt: skip
#: The rotation of a new root link that turns each "down" into −z (roll pitch yaw) [rad].
_UPRIGHT_RPY = {"+z": "3.14159 0 0", "-y": "1.5708 0 0", "+y": "-1.5708 0 0",
                "-x": "0 -1.5708 0", "+x": "0 1.5708 0"}  # fmt: skip


@dataclass(frozen=True)
class ExampleRobot:
    """A robot of example-robot-data that ``bipedctl robots import NAME`` knows.

    Attributes:
        description_file: URDF (or SDF) path in the package's robots folder.
        srdf: SRDF with the named postures, in the same folder ("" if none).
        posture: The SRDF posture the locked joints are held at ("" for zero).
    """

    description_file: str
    srdf: str = ""
    posture: str = ""


#: Bipeds of example-robot-data 6 by name (``bipedctl robots import --list``).
EXAMPLE_ROBOTS: dict[str, ExampleRobot] = {
    "talos": ExampleRobot(
        "talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf", "half_sitting"
    ),
    "g1": ExampleRobot("g1_description/urdf/g1_29dof_rev_1_0.urdf"),
    "icub": ExampleRobot(
        "icub_description/robots/icub_reduced.urdf",
        "icub_description/srdf/icub.srdf",
        "half_sitting",
    ),
    "romeo": ExampleRobot(
        "romeo_description/urdf/romeo.urdf", "romeo_description/srdf/romeo.srdf", "half_sitting"
    ),
    "simple_humanoid": ExampleRobot(
        "simple_humanoid_description/urdf/simple_humanoid.urdf",
        "simple_humanoid_description/srdf/simple_humanoid.srdf",
        "half_sitting",
    ),
    "cassie": ExampleRobot("cassie_description/robots/cassie_v2.sdf"),
}


@dataclass(frozen=True)
class ImportedSpec:
    """The spec :func:`import_robot` wrote and what it had to guess.

    Attributes:
        name: The robot's name in the spec.
        table: The spec as a TOML mapping (``bipedctl.config.mapping_toml`` writes it).
        guesses: One line per rule applied, for the user to confirm.
    """

    name: str
    table: dict[str, object]
    guesses: tuple[str, ...] = field(default=())

    def toml(self, command: str) -> str:
        """The spec file's text, headed by the command and the guesses as comments."""
        header = [
            f"bipedctl robot spec: {self.name}, planarized by `{command}`.",
            "Guesses to confirm (docs/robots.md, 'Importing a humanoid'):",
            *(f"  - {guess}" for guess in self.guesses),
        ]
        return mapping_toml(self.table, "\n".join(header))


@dataclass(frozen=True)
class _Source:
    """Where the description is and how a spec names it."""

    path: Path
    spec_keys: dict[str, object]
    package_dirs: tuple[str, ...]
    srdf: Path | None
    posture: str


def import_robot(
    name_or_path: str,
    *,
    srdf: str | Path | None = None,
    posture: str | None = None,
    name: str | None = None,
    spec_folder: Path | None = None,
) -> ImportedSpec:
    """Planarize an example-robot-data robot (by name) or a URDF file (by path).

    Args:
        name_or_path: A name of :data:`EXAMPLE_ROBOTS` or a ``.urdf`` path.
        srdf: SRDF with named postures (default: the known robot's).
        posture: SRDF posture to hold the locked joints at (default: the known
            robot's; none: zero).
        name: The spec's robot name (default: the name, or the URDF's stem).
        spec_folder: Folder the spec will be written to: a URDF path is written
            relative to it.

    Raises:
        RobotNotFoundError: Unknown name, missing file or SRDF posture.
        URDFError: The robot cannot be planarized (the message names the joint or link).
    """
    source = _source(name_or_path, srdf, posture, spec_folder)
    if source.path.suffix == ".sdf":
        _check_sdf(source.path)
    robot_name = name or (name_or_path if name_or_path in EXAMPLE_ROBOTS else source.path.stem)
    guesses: list[str] = []
    if "packages" in source.spec_keys:
        below = source.spec_keys["packages"][0]  # type: ignore[index]
        guesses.append(f"package:// meshes: looked up below {below} (from the spec's folder)")
    yaw = 0.0
    try:
        planarizer = _Planarizer(source, robot_name)
        imported = planarizer.run()
    except _FacesBackwards as backwards:
        yaw = math.pi
        guesses.append(f"{backwards.problem}: base_yaw_rad = π turns it to face +x")
        planarizer = _Planarizer(source, robot_name, base_yaw_rad=yaw)
        try:
            imported = planarizer.run()
        except _FacesBackwards as again:
            raise URDFError(
                f"the knees bend opposite ways along x ({backwards.problem}; turned by π,"
                f" {again.problem})",
                "check the knee joints' axes and limits: both knees must bend the same way",
            ) from again
    if planarizer.max_tilt_rad > _PLANAR_RAD:
        trial = _Planarizer(source, robot_name, base_yaw_rad=yaw, snap_angles_rad=_SNAP_RAD)
        snapped = trial.run() if trial.snapped else None
        if snapped is not None and trial.max_tilt_rad <= _PLANAR_RAD:
            imported = snapped
            guesses.append(
                f"the URDF's rotations are rounded ({trial.snapped} values within"
                f" {_SNAP_RAD:g} rad of a multiple of π/2): its hinges tilt up to"
                f" {planarizer.max_tilt_rad:.2g} rad out of ±y as written;"
                f" snap_angles_rad = {_SNAP_RAD:g} reads them exactly"
            )
        else:
            guesses.append(
                f"the hinges tilt up to {planarizer.max_tilt_rad:.2g} rad out of ±y (not a"
                " rounding of π/2): the legs are planar to that angle only"
            )
    return replace(imported, guesses=(*guesses, *imported.guesses))


def _sole_bounds(points: np.ndarray) -> tuple[float, float, float]:
    """(heel x, toe x, sole z) of foot points relative to the ankle, rounded to 0.1 mm."""
    z = points[:, 2].min()
    bottom = points[points[:, 2] <= z + _SOLE_BAND_M]
    heel, toe = bottom[:, 0].min(), bottom[:, 0].max()
    return (round(float(heel), _SOLE_DECIMALS), round(float(toe), _SOLE_DECIMALS),
            round(float(z), _SOLE_DECIMALS))  # fmt: skip


class _FacesBackwards(URDFError):
    """The robot faces −x (the import then turns its torso by π)."""


def _source(
    name_or_path: str,
    srdf: str | Path | None,
    posture: str | None,
    spec_folder: Path | None,
) -> _Source:
    known = EXAMPLE_ROBOTS.get(name_or_path)
    if known is not None:
        robots, package_root = package_robots_dir(_PACKAGE)
        srdf_path = Path(srdf) if srdf is not None else (
            robots / known.srdf if known.srdf else None
        )  # fmt: skip
        return _Source(
            path=robots / known.description_file,
            spec_keys={"urdf_package": _PACKAGE, "urdf": known.description_file},
            package_dirs=(str(package_root),),
            srdf=srdf_path,
            posture=known.posture if posture is None else posture,
        )
    path = Path(name_or_path)
    if path.suffix not in (".urdf", ".sdf"):
        raise RobotNotFoundError(
            f"'{name_or_path}' is neither a known example-robot-data biped nor a .urdf path",
            f"use one of: {', '.join(EXAMPLE_ROBOTS)}, or the path of a URDF file",
        )
    if not path.is_file():
        raise RobotNotFoundError(
            f"URDF file '{path}' does not exist", "check the path (relative to the cwd)"
        )
    if posture and srdf is None:
        raise RobotNotFoundError(
            f"--posture '{posture}' without an SRDF: a URDF path has no named postures",
            "pass the SRDF that defines it with --srdf, or omit --posture (zero posture)",
        )
    folder = (spec_folder or Path.cwd()).resolve()
    urdf = path.resolve()
    srdf_path = Path(srdf) if srdf is not None else None
    inside = _in_example_robot_data(urdf)
    if inside is not None:  # a package's file: named by the package, found on any machine
        return _Source(
            path=urdf,
            spec_keys={"urdf_package": _PACKAGE, "urdf": inside.as_posix()},
            package_dirs=(str(package_robots_dir(_PACKAGE)[1]),),
            srdf=srdf_path,
            posture=posture or "",
        )
    packages = _package_folders(urdf)
    keys: dict[str, object] = {"urdf": os.path.relpath(urdf, folder)}
    if packages:
        keys["packages"] = [os.path.relpath(packages, folder)]
    return _Source(
        path=urdf,
        spec_keys=keys,
        package_dirs=(str(packages),) if packages else (),
        srdf=srdf_path,
        posture=posture or "",
    )


def _in_example_robot_data(path: Path) -> Path | None:
    """``path`` relative to example-robot-data's robots folder, if it lies there."""
    try:
        robots = package_robots_dir(_PACKAGE)[0].resolve()
    except (RobotNotFoundError, SpecError):
        return None
    return path.relative_to(robots) if path.is_relative_to(robots) else None


def portable_path(path: Path, spec_folder: Path) -> str:
    """``path`` as a spec's header names it: in example-robot-data, or from the spec's folder.

    A file of the package is written ``$EXAMPLE_ROBOT_DATA_MODEL_DIR/...`` (the
    variable :func:`~bipedctl.robot.packages.package_robots_dir` honours); any other
    relative to the spec's folder: no absolute path of the importing machine.
    """
    resolved = path.resolve()
    inside = _in_example_robot_data(resolved)
    if inside is not None:
        return f"$EXAMPLE_ROBOT_DATA_MODEL_DIR/{inside.as_posix()}"
    return os.path.relpath(resolved, spec_folder.resolve())


def _package_folders(urdf: Path) -> Path | None:
    """The nearest folder above ``urdf`` holding every package its ``package://`` URIs name."""
    names = set(re.findall(r"package://([^/\"']+)/", urdf.read_text()))
    if not names:
        return None
    for folder in urdf.parents:
        if all((folder / name).is_dir() for name in names):
            return folder
    raise URDFError(
        f"'{urdf.name}' names meshes in packages {sorted(names)} that no folder above it holds",
        "put the URDF inside its package tree, or edit its package:// URIs to relative paths",
    )


def _check_sdf(path: Path) -> None:
    """Name the closed chain of an SDF model; an SDF without one still needs a URDF."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError) as exc:
        raise URDFError(f"cannot parse '{path}': {exc}", "check that it is well-formed") from exc
    parents: dict[str, list[str]] = {}
    for joint in root.iter("joint"):
        child = joint.findtext("child")
        if child is not None:
            parents.setdefault(child.strip(), []).append(joint.get("name", "?"))
    for link, joints in parents.items():
        if len(joints) > 1:
            raise URDFError(
                f"'{path.name}' has a closed kinematic chain: link '{link}' is the child of"
                f" joints {', '.join(repr(j) for j in joints)}",
                "bipedctl models open chains (a tree of links): cut the loop into a tree"
                " with its constraint dropped, or model the leg's equivalent serial chain,"
                " in a URDF",
            )
    raise URDFError(
        f"'{path.name}' is an SDF file: bipedctl reads URDF",
        "convert it to URDF (e.g. with gz sdf -p, then check the joint limits)",
    )


class _Planarizer:
    """The rules of the module docstring, applied to one URDF."""

    def __init__(
        self, source: _Source, name: str, base_yaw_rad: float = 0.0, snap_angles_rad: float = 0.0
    ) -> None:
        self.source = source
        self.name = name
        self.base_yaw_rad = base_yaw_rad
        self.snap_angles_rad = snap_angles_rad
        self.guesses: list[str] = []
        #: Largest angle between a kept hinge's axis and ±y at the spec's posture [rad].
        self.max_tilt_rad = 0.0
        self.xml = source.path.read_text()
        #: How many numbers snapping changed.
        self.snapped = 0
        if snap_angles_rad:
            self.xml, self.snapped = snapped_urdf(self.xml, snap_angles_rad)
        self.model = model_from_xml(self.xml, source.path)
        if base_yaw_rad:
            turn_root_body(self.model, 0, base_yaw_rad)
        self.data = self.model.createData()
        #: link -> (the joint it is the child of, that joint's parent link, its type)
        self.child_of: dict[str, tuple[str, str, str]] = {}
        for joint in read_urdf_tree(source.path).joints:
            if joint.child in self.child_of:
                raise URDFError(
                    f"'{source.path.name}' has a closed kinematic chain: link '{joint.child}' is"
                    f" the child of joints '{self.child_of[joint.child][0]}' and '{joint.name}'",
                    "bipedctl models open chains: cut the loop into a tree",
                )
            self.child_of[joint.child] = (joint.name, joint.parent, joint.type)

    def run(self) -> ImportedSpec:
        """Find torso, legs, roles, locks and soles; return the spec."""
        model, data = self.model, self.data
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        roots = [link for link in links if link not in self.child_of]
        torso = roots[0]
        self._check_up_axis(torso, links)
        self.guesses.append(f"torso: '{torso}', the URDF's root link")
        posture = self._posture()
        legs = self._legs(torso, links, posture)
        kept = {joint for roles in legs.values() for joint in roles[0]}
        on_legs = {joint for roles in legs.values() for joint in roles[1]}
        locked, positions = [], {}
        for j in range(1, model.njoints):
            joint_name = model.names[j]
            if joint_name in kept:
                continue
            locked.append(joint_name)
            value = float(posture[model.joints[j].idx_q]) if model.joints[j].nq == 1 else 0.0
            if joint_name in on_legs:
                if value != 0.0:
                    self.guesses.append(
                        f"'{joint_name}' held at 0, not at the posture's {value:g}, to keep the"
                        " leg in its sagittal plane"
                    )
                continue
            if value != 0.0:
                positions[joint_name] = value
        where = f"the SRDF posture '{self.source.posture}'" if self.source.posture else "0"
        self.guesses.append(
            f"{len(locked)} joints locked: the legs' other joints at 0, the rest at {where}"
        )
        table: dict[str, object] = {
            "name": self.name,
            **self.source.spec_keys,
            "description": self._description(legs, len(locked)),
            "torso_link": torso,
            **({"base_yaw_rad": self.base_yaw_rad} if self.base_yaw_rad else {}),
            **({"snap_angles_rad": self.snap_angles_rad} if self.snap_angles_rad else {}),
            "locked_joints": locked,
        }
        if positions:
            table["locked_positions_rad"] = positions
        table["legs"] = {side: legs[side][2] for side in SIDES}
        sole = self._sole(legs, locked, posture)
        if sole is not None:
            table["sole"] = sole
        self._check_planar(legs, locked, posture)
        self._check_limits(legs, posture)
        return ImportedSpec(self.name, table, tuple(self.guesses))

    # -- legs and roles -------------------------------------------------------------

    def _chain(self, link: str) -> list[str]:
        """URDF joints from the root down to ``link`` (all types)."""
        chain = []
        while link in self.child_of:
            joint, link, _ = self.child_of[link]
            chain.append(joint)
        return chain[::-1]

    def _moving(self, joints: Sequence[str]) -> list[str]:
        return [j for j in joints if self.model.existJointName(j)]

    def _legs(
        self, torso: str, links: list[str], posture: np.ndarray
    ) -> dict[str, tuple[list[str], list[str], dict[str, str]]]:
        """{side: (kept hinges, every moving joint of the leg, the spec's leg table)}."""
        model, data = self.model, self.data
        parents = {parent for _, parent, _ in self.child_of.values()}
        lowest: dict[str, tuple[float, str]] = {}  # first moving joint -> (z, leaf)
        for link in links:
            if link in parents or link == torso:
                continue
            moving = self._moving(self._chain(link))
            if not moving:
                continue
            z = float(data.oMf[model.getFrameId(link, pin.FrameType.BODY)].translation[2])
            if moving[0] not in lowest or z < lowest[moving[0]][0]:
                lowest[moving[0]] = (z, link)
        branches = sorted(lowest.items(), key=lambda item: item[1][0])
        if len(branches) < 2:
            raise URDFError(
                f"'{self.source.path.name}' has fewer than two moving branches from"
                f" '{torso}': no pair of legs",
                "import a biped: a torso with two legs",
            )
        found = {}
        for first, (z, leaf) in branches[:2]:
            moving = self._moving(self._chain(leaf))
            y = float(data.oMi[model.getJointId(first)].translation[1])
            found["left" if y > 0 else "right"] = (moving, leaf, z)
        if set(found) != set(SIDES):
            raise URDFError(
                f"the two lowest branches start at the same side of '{torso}' (y of their"
                " first joints)",
                "give the URDF two legs on either side of the sagittal plane",
            )
        legs = {}
        for side in SIDES:
            moving, leaf, z = found[side]
            unbounded = [j for j in moving if model.joints[model.getJointId(j)].nq != 1]
            if unbounded:
                raise URDFError(
                    f"joint '{unbounded[0]}' of the {side} leg is not a bounded hinge (a URDF"
                    f" 'continuous' joint, stored as cos/sin)",
                    f"make '{unbounded[0]}' type=\"revolute\" with <limit lower=.. upper=..>"
                    " in the URDF",
                )
            pitch = [j for j in moving if self._axis_is_y(model.getJointId(j))]
            if len(pitch) < 2:
                raise URDFError(
                    f"the {side} leg (joints {', '.join(moving)}) has {len(pitch)} hinge(s)"
                    " about ±y at the zero posture: it needs a hip pitch and a knee",
                    "bipedctl walks legs with hip pitch, knee and (optionally) ankle pitch"
                    " hinges turning about the world's y axis at the URDF's zero posture",
                )
            if len(pitch) > 3:
                self.guesses.append(
                    f"{side} leg: {len(pitch)} pitch hinges; kept the first three, locked "
                    + ", ".join(pitch[3:])
                )
                pitch = pitch[:3]
            leg = {"hip_joint": pitch[0], "knee_joint": pitch[1]}
            if len(pitch) == 3:
                leg["ankle_joint"] = pitch[2]
                roles = "hip, knee, ankle pitch"
            else:
                leg["foot_frame"] = leaf
                roles = f"hip, knee; point foot '{leaf}' (z = {z:.4g} m)"
            self.guesses.append(f"{side} leg: {', '.join(pitch)} ({roles})")
            self._check_segments(side, moving, pitch, leaf)
            self._check_forward(pitch[1], posture)
            legs[side] = (pitch, moving, leg)
        return legs

    def _check_up_axis(self, torso: str, links: list[str]) -> None:
        """Refuse a URDF that does not stand along +z (a Y-up export), with the rotation to fix it.

        The legs are the two branches from the torso reaching farthest the way the robot
        stands. Along each of the six axis directions d, each branch's reach is the
        largest d·p over its leaf links p (from the torso, zero posture); the second
        largest reach over branches is a foot's along the way down, and short along
        any other (an arm or the head alone reaches far along one direction).
        """
        model, data = self.model, self.data
        parents = {parent for _, parent, _ in self.child_of.values()}
        origin = data.oMf[model.getFrameId(torso, pin.FrameType.BODY)].translation
        branches: dict[str, list[np.ndarray]] = {}
        for link in links:
            moving = self._moving(self._chain(link))
            if link in parents or link == torso or not moving:
                continue
            point = data.oMf[model.getFrameId(link, pin.FrameType.BODY)].translation - origin
            branches.setdefault(moving[0], []).append(point)
        if len(branches) < 2:
            return  # _legs names a robot without two legs
        reach = {}
        for name, (axis, sign) in _DOWN_DIRECTIONS.items():
            farthest = sorted(max(sign * p[axis] for p in points) for points in branches.values())
            reach[name] = farthest[-2]
        down = max(reach, key=lambda name: reach[name])
        if down != "-z" and reach[down] > 1.5 * max(reach["-z"], 0.0):
            raise URDFError(
                f"'{self.source.path.name}' stands along {down[1]}: two of its branches reach"
                f" {reach[down]:.3g} m along {down} from '{torso}', and"
                f" {max(reach['-z'], 0.0):.3g} m along -z (a {down[1].upper()}-up URDF); bipedctl"
                " reads URDFs Z-up (x forward, y left, z up: ROS REP 103)",
                f"turn the robot Z-up: make a new root link, joined to '{torso}' by a fixed"
                f' joint with <origin rpy="{_UPRIGHT_RPY[down]}"/>, or export the URDF Z-up',
            )

    def _check_segments(self, side: str, moving: list[str], pitch: list[str], leaf: str) -> None:
        """Refuse a thigh or shank of (nearly) zero or implausible length, naming the joints.

        Thigh: hip pitch to knee; shank: knee to the ankle pitch (or the point foot), in
        the x-z plane at the zero posture. A segment under 1 cm or under a fifth of the
        other is not a leg: most often the knee turns about another axis, so the next
        pitch hinge (the ankle) was taken for it; such a hinge is named.
        """
        model, data = self.model, self.data

        def at(joint: str) -> np.ndarray:
            return np.asarray(data.oMi[model.getJointId(joint)].translation)

        foot = at(pitch[2]) if len(pitch) == 3 else np.asarray(
            data.oMf[model.getFrameId(leaf, pin.FrameType.BODY)].translation
        )  # fmt: skip
        end = f"ankle '{pitch[2]}'" if len(pitch) == 3 else f"foot '{leaf}'"
        hip, knee = at(pitch[0]), at(pitch[1])
        thigh, shank = (float(np.hypot(*(b - a)[[0, 2]])) for a, b in ((hip, knee), (knee, foot)))
        if min(thigh, shank) >= max(0.01, 0.2 * max(thigh, shank)):
            return
        problem = (
            f"the {side} leg is not a leg bipedctl can walk: thigh (hip '{pitch[0]}' to knee"
            f" '{pitch[1]}') {thigh:.3g} m, shank (knee to {end}) {shank:.3g} m in the x-z plane"
        )
        first, last = moving.index(pitch[0]), moving.index(pitch[-1])
        tilted = [
            joint
            for joint in moving[first + 1 : last + 1]
            if joint not in pitch
            and model.joints[model.getJointId(joint)].nv == 1
            and min(np.linalg.norm(at(joint) - at(other)) for other in pitch) > 0.05
        ]
        if tilted:
            axis = world_axis(model, data, model.getJointId(tilted[0]))
            raise URDFError(
                f"{problem}; '{tilted[0]}' lies between them"
                f" {np.linalg.norm(at(tilted[0]) - hip):.3g} m from the hip and turns about"
                f" {np.round(axis, 3).tolist()}, not the lateral axis ±y",
                f"if '{tilted[0]}' is the knee, give it the axis ±y at the zero posture"
                ' (<axis xyz="0 1 0"/>, its origin without roll or yaw)',
            )
        raise URDFError(
            problem,
            "check the URDF's joint origins, and that the hip pitch and the knee turn about ±y"
            " at the zero posture",
        )

    def _check_forward(self, knee: str, posture: np.ndarray) -> None:
        """Refuse a robot whose knee bends backwards in x, i.e. that faces −x.

        A rotation θ about world axis s·y moves a point below the joint by −s sin θ in
        x, so a knee bent forward (the foot behind it) has s θ > 0. The bend is the
        posture's knee angle if it is bent (> 0.05 rad), else the middle of the range.
        """
        model = self.model
        j = model.getJointId(knee)
        idx = model.joints[j].idx_q
        bend, evidence = float(posture[idx]), "its posture angle"
        if abs(bend) <= 0.05:
            bend = 0.5 * float(model.lowerPositionLimit[idx] + model.upperPositionLimit[idx])
            evidence = "the middle of its range"
        motion = np.asarray(self.data.joints[j].S).reshape(6, -1)
        sign = float(np.sign((self.data.oMi[j].rotation @ motion[3:, 0])[1]))
        if abs(bend) < 1e-6:
            self.guesses.append(f"'{knee}' is straight and its range symmetric: assumed +x")
        elif sign * bend < 0:
            raise _FacesBackwards(
                f"knee '{knee}' bends backwards along x ({evidence}, {bend:.3g} rad, moves the"
                " foot forward): the robot faces −x"
            )

    def _axis_is_y(self, joint_id: int) -> bool:
        joint = self.model.joints[joint_id]
        if joint.nv != 1 or not joint.shortname().startswith(("JointModelR", "JointModelRevolute")):
            return False
        motion = np.asarray(self.data.joints[joint_id].S).reshape(6, -1)
        axis = self.data.oMi[joint_id].rotation @ motion[3:, 0]
        return bool(abs(abs(axis[1]) - 1.0) <= _AXIS_TOLERANCE)

    # -- posture, planarity, limits -----------------------------------------------------

    def _posture(self) -> np.ndarray:
        """The SRDF posture (full model's q), or the neutral one."""
        model = self.model
        if self.source.srdf is None or not self.source.posture:
            if self.source.srdf is not None:
                self.guesses.append(
                    f"SRDF {self.source.srdf.name} given without --posture: locks at zero"
                )
            return np.asarray(pin.neutral(model)).copy()
        if not self.source.srdf.is_file():
            raise RobotNotFoundError(
                f"SRDF '{self.source.srdf}' does not exist", "pass an existing --srdf file"
            )
        pin.loadReferenceConfigurations(model, str(self.source.srdf), False)
        if self.source.posture not in model.referenceConfigurations:
            names = [pair.key() for pair in model.referenceConfigurations]
            raise RobotNotFoundError(
                f"SRDF '{self.source.srdf.name}' has no posture '{self.source.posture}'",
                f"use one of: {', '.join(names) or '(none: omit --posture)'}",
            )
        self.guesses.append(
            f"posture: '{self.source.posture}' of {self.source.srdf.name} for the locked upper body"
        )
        return np.asarray(model.referenceConfigurations[self.source.posture]).copy()

    def _locked_q(self, locked: list[str], legs: dict, posture: np.ndarray) -> np.ndarray:
        """The full model's q at the spec's posture with every kept hinge at 0."""
        q = np.asarray(pin.neutral(self.model)).copy()
        on_legs = {joint for roles in legs.values() for joint in roles[1]}
        for name in locked:
            joint = self.model.joints[self.model.getJointId(name)]
            if name not in on_legs and joint.nq == 1:
                q[joint.idx_q] = posture[joint.idx_q]
        return q

    def _check_planar(self, legs: dict, locked: list[str], posture: np.ndarray) -> None:
        """Every kept hinge turns about ±y with the locks applied, else name it."""
        model = self.model
        q = self._locked_q(locked, legs, posture)
        data = model.createData()
        pin.forwardKinematics(model, data, q)
        for side in SIDES:
            for name in legs[side][0]:
                j = model.getJointId(name)
                motion = np.asarray(data.joints[j].S).reshape(6, -1)
                axis = data.oMi[j].rotation @ motion[3:, 0]
                tilt = float(math.atan2(math.hypot(axis[0], axis[2]), abs(axis[1])))
                self.max_tilt_rad = max(self.max_tilt_rad, tilt)
                if abs(abs(axis[1]) - 1.0) > _AXIS_TOLERANCE:
                    raise URDFError(
                        f"with the locked joints at the posture, '{name}' ({side} leg) turns"
                        f" about {np.round(axis, 6).tolist()}: the legs leave the sagittal"
                        " plane",
                        "choose a posture (--posture) whose locked joints keep the legs"
                        " planar, or edit the spec's locked_positions_rad",
                    )
        for side in SIDES:
            hip = model.getJointId(legs[side][0][0])
            y = data.oMi[hip].translation[1]
            for name in legs[side][0][1:]:
                dy = float(data.oMi[model.getJointId(name)].translation[1] - y)
                if abs(dy) > 0.05:
                    self.guesses.append(f"'{name}' is {dy:+.3f} m from its hip in y")

    def _check_limits(self, legs: dict, posture: np.ndarray) -> None:
        """Report kept hinges without effort, left/right ranges that differ, postures outside."""
        model = self.model
        ranges: dict[str, list[tuple[float, float, float]]] = {}
        for side in SIDES:
            for name in legs[side][0]:
                joint = model.joints[model.getJointId(name)]
                effort = float(model.effortLimit[joint.idx_v])
                lower = float(model.lowerPositionLimit[joint.idx_q])
                upper = float(model.upperPositionLimit[joint.idx_q])
                ranges.setdefault(side, []).append((lower, upper, effort))
                if not (math.isfinite(effort) and effort > 0):
                    self.guesses.append(
                        f"'{name}' has no positive URDF effort ({effort:g}): set"
                        " torque_limits_Nm for it"
                    )
                held = float(posture[joint.idx_q])
                if self.source.posture and not lower <= held <= upper:
                    self.guesses.append(
                        f"the posture puts '{name}' at {held:g} rad, outside its URDF range"
                        f" [{lower:g}, {upper:g}]: check the URDF's <limit> (joint_limits_rad"
                        " overrides it)"
                    )
        roles = ("hip", "knee", "ankle")
        for role, left, right in zip(roles, ranges["left"], ranges["right"], strict=False):
            if left != right:
                self.guesses.append(
                    f"the {role}s' URDF limits differ: left (range, effort) {left}, right"
                    f" {right}: check them (joint_limits_rad, torque_limits_Nm override)"
                )

    def _description(self, legs: dict, locked: int) -> str:
        kind = "foot on ankle pitch" if "ankle_joint" in legs["left"][2] else "point foot"
        return (
            f"{self.name} from {self.source.path.name}, planarized: hip pitch, knee, {kind}"
            f" per leg; {locked} joints locked"
        )

    # -- soles ---------------------------------------------------------------------------

    def _sole(self, legs: dict, locked: list[str], posture: np.ndarray) -> dict | None:
        """Heel and toe of the feet in their sole frames (the rule of the module doc).

        Both feet are measured; the spec takes the left one's (one ``[sole]`` for both),
        and a right sole that differs by more than 1 mm is reported.
        """
        if "ankle_joint" not in legs["left"][2]:
            self.guesses.append("point feet: [sole] left at its default (ZMP checks only)")
            return None
        model = self.model
        data = model.createData()
        pin.forwardKinematics(model, data, self._locked_q(locked, legs, posture))
        measured = ""
        for geometry_type, kind in ((pin.GeometryType.COLLISION, "collision"),
                                    (pin.GeometryType.VISUAL, "visual")):  # fmt: skip
            geometry, soles = self._geometry(geometry_type), {}
            for side in SIDES:
                ankle = model.getJointId(legs[side][2]["ankle_joint"])
                points = _foot_points(geometry, set(model.subtrees[ankle]), data)
                if points is not None:
                    soles[side] = _sole_bounds(points - data.oMi[ankle].translation)
            if len(soles) == 2:
                measured = kind
                break
        name = legs["left"][2]["ankle_joint"]
        if len(soles) < 2:
            self.guesses.append(
                "the feet have no collision or visual geometry: [sole] left at its default;"
                " measure the sole and set [sole] heel_m, toe_m"
            )
            return None
        heel, toe, z = soles["left"]
        self.guesses.append(
            f"sole: {measured} geometry bounds of the foot below '{name}': heel"
            f" {heel:+.4f} m, toe {toe:+.4f} m, sole plane {z:+.4f} m from the ankle"
        )
        if max(abs(a - b) for a, b in zip(soles["left"], soles["right"], strict=True)) > 1e-3:
            self.guesses.append(
                f"the right sole differs: heel {soles['right'][0]:+.4f} m, toe"
                f" {soles['right'][1]:+.4f} m, plane {soles['right'][2]:+.4f} m; the left one is"
                " used for both"
            )
        return {"heel_m": [heel, z], "toe_m": [toe, z]}

    def _geometry(self, geometry_type: pin.GeometryType) -> pin.GeometryModel:
        """The URDF's collision or visual geometry on the full model."""
        try:
            with native_stderr():  # the mesh loaders' warnings: the error below says what failed
                return pin.buildGeomFromUrdfString(
                    self.model, self.xml, geometry_type,
                    package_dirs=list(self.source.package_dirs), mesh_loader=mesh_loader(),
                )  # fmt: skip
        except ValueError as exc:
            raise URDFError(
                f"cannot load the geometry of '{self.source.path}': {exc}",
                "install the package holding its meshes, or fix the mesh paths",
            ) from exc


def _foot_points(
    geometry: pin.GeometryModel, joints: set[int], data: pin.Data
) -> np.ndarray | None:
    """World points bounding the geometry on ``joints``, or None if it has none."""
    found = []
    for item in geometry.geometryObjects:
        if item.parentJoint not in joints:
            continue
        shape = item.geometry
        if hasattr(shape, "vertices") and shape.num_vertices > 0:
            local = np.asarray(shape.vertices()) @ up_axis_rotation(item.meshPath).T
        else:
            shape.computeLocalAABB()
            low, high = shape.aabb_local.min_, shape.aabb_local.max_
            corners = [(x, y, z) for x in (low[0], high[0]) for y in (low[1], high[1])
                       for z in (low[2], high[2])]  # fmt: skip
            local = np.array(corners)
        placement = data.oMi[item.parentJoint] * item.placement
        found.append(local @ placement.rotation.T + placement.translation)
    return np.vstack(found) if found else None
