"""Robot spec: the small TOML file beside a URDF naming what the URDF cannot say.

A spec names the torso link, the hip and knee joints and the foot frame of each
leg, the sole (heel and toe), an optional foot body on an ankle joint, whether the
ankle is actuated, and the limits. Keys are checked strictly (:mod:`bipedctl.config`); see
``docs/model.md`` for the meaning of each key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TypeVar

import numpy as np

from bipedctl.config import from_mapping, read_toml
from bipedctl.errors import RobotNotFoundError, SpecError
from bipedctl.robot.packages import package_robots_dir

_X = TypeVar("_X", float, np.ndarray)

SIDES: tuple[str, str] = ("left", "right")


@dataclass(frozen=True)
class LegSpec:
    """Names of one leg's joints and foot in the URDF.

    A leg ends either in a point foot or in a foot body on an ankle pitch joint of
    the URDF; give exactly one of:

    Attributes:
        hip_joint: Hip pitch joint (torso side).
        knee_joint: Knee joint.
        foot_frame: A link rigid on the shank at its tip: the point foot (optionally
            given a foot body by the spec's ``[foot]``).
        ankle_joint: The URDF's ankle pitch joint, whose child subtree is the foot
            (a humanoid's). The sole's heel and toe are then given in the frame
            ``{side}_sole`` that bipedctl puts on the ankle, level with the world at
            the zero posture.
    """

    hip_joint: str
    knee_joint: str
    foot_frame: str = ""
    ankle_joint: str = ""


@dataclass(frozen=True)
class SoleSpec:
    """The sole of a foot: its heel and toe in the foot frame [m].

    The foot frame has its origin at the ankle (the spec's ``foot_frame``) and its
    axes along the world's (x forward, z up) when the foot is level. In the sagittal
    plane a flat sole is the segment from heel to toe: a pressure distribution on it
    is exactly a force at each end, so these two points are the sole's contact points.
    On a robot with a ``[foot]`` they are where the ground touches it; on a point-foot
    robot they only set the support interval for ZMP checks.

    Attributes:
        heel_m: Heel (x, z) in the foot frame [m].
        toe_m: Toe (x, z) in the foot frame [m]; the same z as the heel.
    """

    heel_m: tuple[float, float] = (-0.05, 0.0)
    toe_m: tuple[float, float] = (0.15, 0.0)

    @property
    def length_m(self) -> float:
        """Heel-to-toe length [m]."""
        return self.toe_m[0] - self.heel_m[0]

    @property
    def heel_to_ankle_m(self) -> float:
        """How far the ankle is ahead of the heel [m]."""
        return -self.heel_m[0]

    @property
    def height_m(self) -> float:
        """Height of the sole plane in the foot frame [m] (0: the sole passes through the ankle)."""
        return self.heel_m[1]

    def support_interval_m(self, ankle_x_m: _X) -> tuple[_X, _X]:
        """The sole's (heel, toe) x for a level foot whose ankle is at x [m] (or an array)."""
        return ankle_x_m + self.heel_m[0], ankle_x_m + self.toe_m[0]


@dataclass(frozen=True)
class FootSpec:
    """A foot body on an actuated ankle pitch joint, added at each leg's foot frame.

    With a ``[foot]`` table, :meth:`~bipedctl.model.Robot.with_feet` gives the robot
    a real foot: a rigid body on a revolute ankle (axis +y) at the spec's
    ``foot_frame``, whose sole (``[sole]``) touches the ground at heel and toe. The
    frictional plant uses it; the ideal plant keeps the URDF's point foot.

    Attributes:
        mass_kg: Foot mass [kg].
        inertia_kgm2: Rotational inertia about the foot's COM, y axis [kg·m²].
        com_m: COM (x, z) in the foot frame (origin at the ankle) [m].
        ankle_lower_rad, ankle_upper_rad: Ankle joint range; 0 is the foot level
            with the shank at the URDF's zero posture [rad].
        ankle_velocity_limit_rad_s: Ankle velocity limit [rad/s] (recorded in the model).
    """

    mass_kg: float
    inertia_kgm2: float
    com_m: tuple[float, float] = (0.0, 0.0)
    ankle_lower_rad: float = -1.0
    ankle_upper_rad: float = 1.0
    ankle_velocity_limit_rad_s: float = 20.0


@dataclass(frozen=True)
class PaperLimits:
    """Limits on the absolute link angles θ1..θ5 in paper coordinates [rad]."""

    theta_lower_rad: tuple[float, float, float, float, float]
    theta_upper_rad: tuple[float, float, float, float, float]


@dataclass(frozen=True)
class RobotSpec:
    """A parsed, validated robot spec.

    Attributes:
        name: Short name (``bc.load_robot(name)``).
        urdf: URDF file, relative to the spec's folder unless absolute.
        description: One line for ``bipedctl robots``.
        torso_link: URDF link of the torso (the URDF root).
        legs: ``{"left": LegSpec, "right": LegSpec}``.
        sole: Heel and toe of each foot in its foot frame: the contact points of a
            ``foot``, the ZMP support interval of a point foot.
        foot: The foot body on an ankle joint (:class:`FootSpec`), or None for a
            point foot.
        ankle_actuated: Whether the ankle has a motor (on a point foot: a torque
            between the ground and the stance shank).
        ankle_torque_limit_Nm: Ankle torque limit [N·m].
        torque_limits_Nm: Torque limits by actuator name (hip and knee joint names,
            ``left_ankle``, ``right_ankle``) overriding the URDF's ``effort`` and
            ``ankle_torque_limit_Nm`` [N·m].
        joint_limits_rad: Joint limits [rad] by joint name, overriding the URDF's ``<limit>``.
        paper_limits: Optional limits in paper coordinates.
        locked_joints: URDF joints locked to make the model planar (Pinocchio's
            reduced model: their bodies are lumped into the link they hang from).
        locked_positions_rad: Where a locked joint is held [rad or m]; a locked joint
            not named here is held at 0.
        base_yaw_rad: The torso link turned by this yaw on the planar base, for a URDF
            whose robot faces another way than +x (π for one facing −x) [rad].
        snap_angles_rad: Read the URDF's rotations within this of a multiple of π/2
            (and axis components within it of 0, ±1) as exact, undoing rounding such
            as 1.5708 for π/2 (:mod:`bipedctl.robot.rounding`); 0: read as written.
        packages: Folders in which the URDF's ``package://NAME/...`` mesh URIs are
            looked up (``NAME/...`` below one of them), relative to the spec's folder
            unless absolute; with ``urdf_package`` that package's folder is used.
        urdf_package: If set, ``urdf`` is relative to that package's robots folder
            (:mod:`bipedctl.robot.packages`), e.g. "example-robot-data".
    """

    name: str
    urdf: str
    torso_link: str
    legs: dict[str, LegSpec]
    description: str = ""
    sole: SoleSpec = field(default_factory=SoleSpec)
    foot: FootSpec | None = None
    ankle_actuated: bool = True
    ankle_torque_limit_Nm: float = float("inf")
    torque_limits_Nm: dict[str, float] = field(default_factory=dict)
    joint_limits_rad: dict[str, tuple[float, float]] = field(default_factory=dict)
    paper_limits: PaperLimits | None = None
    locked_joints: tuple[str, ...] = ()
    locked_positions_rad: dict[str, float] = field(default_factory=dict)
    base_yaw_rad: float = 0.0
    snap_angles_rad: float = 0.0
    packages: tuple[str, ...] = ()
    urdf_package: str = ""
    source: Path | None = None

    @property
    def urdf_path(self) -> Path:
        """Absolute path of the URDF file."""
        path = Path(self.urdf)
        if self.urdf_package:
            return package_robots_dir(self.urdf_package)[0] / path
        if not path.is_absolute() and self.source is not None:
            path = self.source.parent / path
        return path

    @property
    def package_dirs(self) -> tuple[str, ...]:
        """Folders against which the URDF's ``package://`` URIs resolve (absolute)."""
        if self.urdf_package:
            return (str(package_robots_dir(self.urdf_package)[1]),)
        folder = self.source.parent if self.source is not None else Path.cwd()
        return tuple(str((folder / path).resolve()) for path in self.packages)

    @property
    def urdf_ankles(self) -> bool:
        """Whether the legs end in the URDF's own feet on ankle joints (``ankle_joint``)."""
        return bool(self.legs["left"].ankle_joint)

    @property
    def has_foot_bodies(self) -> bool:
        """Whether the robot can have foot bodies: the URDF's or the spec's ``[foot]``."""
        return self.urdf_ankles or self.foot is not None

    def actuated_joints(self) -> tuple[str, ...]:
        """Hip and knee joint names, in the fixed actuator order (left hip, knee, right ...)."""
        return tuple(
            name
            for side in SIDES
            for name in (self.legs[side].hip_joint, self.legs[side].knee_joint)
        )


def load_spec(path: Path) -> RobotSpec:
    """Read and check a robot spec TOML file.

    Raises:
        RobotNotFoundError: The file does not exist.
        SpecError: Unknown or missing key, wrong type, or an inconsistent value.
    """
    if not path.is_file():
        raise RobotNotFoundError(
            f"robot spec '{path}' does not exist",
            "pass the path of an existing spec TOML (see docs/model.md for its keys)",
        )
    data = read_toml(path, SpecError)
    if "source" in data:
        raise SpecError(f"{path}: unknown key 'source'", "remove it; it is set by the loader")
    spec = from_mapping(RobotSpec, data, "", SpecError, str(path))
    missing = [side for side in SIDES if side not in spec.legs]
    extra = sorted(set(spec.legs) - set(SIDES))
    if missing or extra:
        raise SpecError(
            f"{path}: 'legs' must have exactly the tables [legs.left] and [legs.right]"
            f" (missing: {missing or 'none'}, unknown: {extra or 'none'})",
            "name the legs 'left' and 'right'",
        )
    problem = _legs_problem(spec)
    if problem is not None:
        raise SpecError(f"{path}: {problem[0]}", problem[1])
    for joint, (lower, upper) in spec.joint_limits_rad.items():
        if not lower < upper:
            raise SpecError(
                f"{path}: joint_limits_rad.{joint} = [{lower}, {upper}] is empty",
                "give [lower, upper] with lower < upper",
            )
    if spec.ankle_actuated and not spec.ankle_torque_limit_Nm > 0:
        raise SpecError(
            f"{path}: ankle_torque_limit_Nm = {spec.ankle_torque_limit_Nm} N·m with an ankle motor",
            "give the ankle motor's peak torque in N·m (> 0)",
        )
    problem = feet_problem(spec.sole, spec.foot, spec.ankle_actuated)
    if problem is not None:
        raise SpecError(f"{path}: {problem[0]}", problem[1])
    ankles = ("left_ankle", "right_ankle")
    actuators = (*spec.actuated_joints(), *(ankles if spec.ankle_actuated else ()))
    for name, limit in spec.torque_limits_Nm.items():
        if name in ankles and not spec.ankle_actuated:
            raise SpecError(
                f"{path}: torque_limits_Nm.{name} for an ankle without a motor"
                " (ankle_actuated = false)",
                "remove it, or set ankle_actuated = true with ankle_torque_limit_Nm",
            )
        if name not in actuators:
            raise SpecError(
                f"{path}: torque_limits_Nm names '{name}', not an actuator",
                f"use one of: {', '.join(actuators)}",
            )
        if not (math.isfinite(limit) and limit > 0):
            raise SpecError(
                f"{path}: torque_limits_Nm.{name} = {limit} N·m is not a positive number",
                "give the actuator's peak torque in N·m (> 0)",
            )
    return replace(spec, source=path.resolve())


def _legs_problem(spec: RobotSpec) -> tuple[str, str] | None:
    """(problem, fix) of the first inconsistency between the legs, feet and locks, else None."""
    for side in SIDES:
        leg = spec.legs[side]
        if bool(leg.foot_frame) == bool(leg.ankle_joint):
            return (
                f"legs.{side} gives {'both' if leg.foot_frame else 'neither of'} foot_frame and"
                " ankle_joint",
                "give foot_frame (a point foot at the shank tip) or ankle_joint (the URDF's"
                " ankle pitch joint, whose subtree is the foot), not both",
            )
    if bool(spec.legs["left"].ankle_joint) != bool(spec.legs["right"].ankle_joint):
        return (
            "one leg has an ankle_joint and the other a foot_frame",
            "give both legs the same kind of foot",
        )
    kept = {name for side in SIDES for name in (spec.legs[side].hip_joint,
            spec.legs[side].knee_joint, spec.legs[side].ankle_joint)} - {""}  # fmt: skip
    both = sorted(kept & set(spec.locked_joints))
    if both:
        return (
            f"'{both[0]}' is a leg's hinge and in locked_joints",
            "a hip, knee or ankle moves: remove it from locked_joints",
        )
    if spec.urdf_ankles and spec.foot is not None:
        return (
            "a [foot] table with URDF ankles (legs.*.ankle_joint): the feet are the URDF's",
            "remove [foot]; the foot bodies, ankle ranges and efforts are read from the URDF",
        )
    if spec.urdf_ankles and math.isfinite(spec.ankle_torque_limit_Nm):
        return (
            "ankle_torque_limit_Nm with URDF ankles: their limit is the URDF's effort",
            "remove it; to override the URDF, set torque_limits_Nm.left_ankle / right_ankle",
        )
    if spec.urdf_ankles and not spec.ankle_actuated:
        return (
            "ankle_actuated = false with URDF ankles (legs.*.ankle_joint)",
            "remove ankle_actuated: a URDF ankle joint is driven by its motor",
        )
    if not (math.isfinite(spec.base_yaw_rad) and abs(spec.base_yaw_rad) <= 2 * math.pi):
        return f"base_yaw_rad = {spec.base_yaw_rad}", "give a yaw in [-2π, 2π] rad (π: turn around)"
    if not 0.0 <= spec.snap_angles_rad <= 1e-3:
        return (
            f"snap_angles_rad = {spec.snap_angles_rad} is outside [0, 1e-3] rad",
            "give the URDF's rounding error, e.g. 1e-5 for angles written to 5 digits",
        )
    unknown = sorted(set(spec.locked_positions_rad) - set(spec.locked_joints))
    if unknown:
        return (
            f"locked_positions_rad names '{unknown[0]}', which is not in locked_joints",
            "add it to locked_joints, or remove its position",
        )
    bad = [name for name, x in spec.locked_positions_rad.items() if not math.isfinite(x)]
    if bad:
        return f"locked_positions_rad.{bad[0]} is not a finite number", "give the angle in rad"
    return None


def feet_problem(
    sole: SoleSpec, foot: FootSpec | None, ankle_actuated: bool
) -> tuple[str, str] | None:
    """(problem, fix) of the first thing wrong with the feet, else None (specs and tables)."""
    problem = _sole_problem(sole)
    if problem is None and foot is not None:
        problem = _foot_problem(foot, ankle_actuated)
    return problem


def _sole_problem(sole: SoleSpec) -> tuple[str, str] | None:
    """(problem, fix) if ``sole`` is not a sole, else None."""
    if not all(math.isfinite(x) for x in (*sole.heel_m, *sole.toe_m)):
        return "sole.heel_m / sole.toe_m are not finite", "give (x, z) in metres"
    if not sole.heel_m[0] < sole.toe_m[0]:
        return (
            f"sole heel x = {sole.heel_m[0]} m is not behind toe x = {sole.toe_m[0]} m",
            "the heel is the rear end of the sole: give heel_m[0] < toe_m[0] (x forward)",
        )
    if not sole.heel_m[0] <= 0.0 <= sole.toe_m[0]:
        return (
            f"sole from x = {sole.heel_m[0]} to {sole.toe_m[0]} m does not reach under the ankle"
            " (x = 0)",
            "give heel_m[0] <= 0 <= toe_m[0]: the ankle stands over its sole",
        )
    if sole.heel_m[1] != sole.toe_m[1]:
        return (
            f"sole heel z = {sole.heel_m[1]} m and toe z = {sole.toe_m[1]} m differ: the points"
            " are off one sole plane",
            "give heel and toe the same z (the sole plane in the foot frame; 0 = ankle height)",
        )
    if sole.heel_m[1] > 0:
        return (
            f"sole z = {sole.heel_m[1]} m puts the sole above the ankle",
            "give z <= 0: the sole plane is at or below the ankle",
        )
    return None


def _foot_problem(foot: FootSpec, ankle_actuated: bool) -> tuple[str, str] | None:
    """(problem, fix) if ``foot`` is not a foot the robot can have, else None."""
    if not (math.isfinite(foot.mass_kg) and foot.mass_kg > 0):
        return f"foot.mass_kg = {foot.mass_kg}", "give the foot mass in kg (> 0)"
    if not (math.isfinite(foot.inertia_kgm2) and foot.inertia_kgm2 > 0):
        return (
            f"foot.inertia_kgm2 = {foot.inertia_kgm2}",
            "give the foot's inertia about its COM in kg·m² (> 0)",
        )
    if not all(math.isfinite(x) for x in foot.com_m):
        return f"foot.com_m = {foot.com_m}", "give (x, z) in metres"
    if not foot.ankle_lower_rad < 0.0 < foot.ankle_upper_rad:
        return (
            f"foot ankle range [{foot.ankle_lower_rad}, {foot.ankle_upper_rad}] rad does not"
            " contain 0 (the level foot)",
            "give ankle_lower_rad < 0 < ankle_upper_rad",
        )
    if not (math.isfinite(foot.ankle_velocity_limit_rad_s) and foot.ankle_velocity_limit_rad_s > 0):
        return f"foot.ankle_velocity_limit_rad_s = {foot.ankle_velocity_limit_rad_s}", "give > 0"
    if not ankle_actuated:
        return (
            "a [foot] needs an ankle motor, but ankle_actuated = false",
            "set ankle_actuated = true (a passive ankle would let the foot flop), or drop [foot]",
        )
    return None
