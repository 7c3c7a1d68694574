"""Robot: a Pinocchio model of a planar URDF biped plus its spec.

The URDF is rooted at the torso. The planar floating base is added in code as a
composite PX–PZ–RY root joint, so ``q = (x, z, pitch, joints...)`` with
``nq = nv``, plain coordinates (``integrate`` is q + v) and ``v[:2]`` the world
velocity of the torso origin.

A Robot is immutable: :meth:`Robot.perturbed`, :meth:`Robot.with_payload` and
:meth:`Robot.with_feet` return new Robots with their own model, so a plant and a
controller never share one.

coal (collision geometry, for the sole's measurement and the visuals) is imported
on first use.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bipedctl.errors import ConfigurationError, RobotNotFoundError, SpecError, URDFError
from bipedctl.robot.collada import up_axis_rotation
from bipedctl.robot.frames import turn_root_body, world_axis
from bipedctl.robot.meshes import mesh_loader
from bipedctl.robot.rounding import snapped_urdf
from bipedctl.robot.spec import SIDES, FootSpec, RobotSpec, load_spec
from bipedctl.robot.urdf_parser import model_from_xml
from bipedctl.robot.validation import UrdfTree, validate_urdf

#: Velocity indices of the planar root: world x, world z, pitch about +y.
ROOT_X, ROOT_Z, ROOT_PITCH = 0, 1, 2
_AXIS_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Leg:
    """One leg, resolved in the Pinocchio model.

    Attributes:
        side: "left" or "right".
        hip_joint_id, knee_joint_id: Pinocchio joint ids.
        hip_v, knee_v: Their indices in v (and q: nq = nv).
        hip_axis_sign, knee_axis_sign: +1 if the joint turns about world +y, -1 for -y.
        foot_frame_id: Pinocchio frame id of the foot frame: the point foot, rigid on
            the shank tip, which is also the ankle of a foot body.
        thigh_length_m: Hip-to-knee distance in the sagittal plane [m].
        shank_length_m: Knee-to-foot distance in the sagittal plane [m].
        ankle_joint_id: Joint id of the ankle of a foot body (None: point foot).
        ankle_v: Its index in v and q (None: point foot).
        ankle_axis_sign: +1 if the ankle turns about world +y, -1 for -y.
        sole_frame_id: Frame of the foot body at the ankle, level when the foot is
            (None: point foot); heel and toe are given in it.
    """

    side: str
    hip_joint_id: int
    knee_joint_id: int
    hip_v: int
    knee_v: int
    hip_axis_sign: float
    knee_axis_sign: float
    foot_frame_id: int
    thigh_length_m: float
    shank_length_m: float
    ankle_joint_id: int | None = None
    ankle_v: int | None = None
    ankle_axis_sign: float = 1.0
    sole_frame_id: int | None = None

    @property
    def has_sole(self) -> bool:
        """Whether this leg ends in a foot body on an ankle joint (else a point foot)."""
        return self.sole_frame_id is not None


def planar_root_joint() -> pin.JointModelComposite:
    """The PX–PZ–RY composite root: plain (x, z, pitch) coordinates with nq = nv = 3."""
    root = pin.JointModelComposite(3)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    return root


class Robot:
    """A planar biped: Pinocchio model, spec and resolved leg indices.

    Build one with :func:`load_robot`. Attributes are read-only; do not modify
    ``model`` in place (use :meth:`perturbed` or :meth:`with_payload`).
    """

    def __init__(
        self,
        model: pin.Model,
        spec: RobotSpec,
        package_dirs: Sequence[str] = (),
        variant: str = "",
    ) -> None:
        """Wrap a model already built and validated by :func:`load_robot`."""
        self._model = model
        self._spec = spec
        self._package_dirs = tuple(package_dirs)
        self._variant = variant
        self._legs = {side: _resolve_leg(model, spec, side) for side in SIDES}
        self._torso_frame_id = model.getFrameId(spec.torso_link)
        self._actuator_names = (*spec.actuated_joints(), "left_ankle", "right_ankle")

    # -- identity -----------------------------------------------------------------

    @property
    def name(self) -> str:
        """Robot name from the spec, with a note of any perturbation."""
        return self._spec.name + self._variant

    @property
    def spec(self) -> RobotSpec:
        """The parsed robot spec."""
        return self._spec

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (planar root + URDF joints). Treat as read-only."""
        return self._model

    @property
    def urdf_path(self) -> Path:
        """The URDF file this robot was built from."""
        return self._spec.urdf_path

    @property
    def package_dirs(self) -> tuple[str, ...]:
        """Folders searched for ``package://`` mesh URIs."""
        return self._package_dirs

    def __repr__(self) -> str:
        """Short description: name, mass and leg lengths."""
        leg = self._legs["left"]
        return (
            f"Robot({self.name!r}, mass={self.total_mass_kg:.3f} kg, "
            f"thigh={leg.thigh_length_m:.4g} m, shank={leg.shank_length_m:.4g} m)"
        )

    # -- structure ----------------------------------------------------------------

    def leg(self, side: str) -> Leg:
        """The resolved leg on ``side`` ("left" or "right")."""
        check_side(side)
        return self._legs[side]

    @property
    def torso_frame_id(self) -> int:
        """Pinocchio frame id of the torso link."""
        return self._torso_frame_id

    @property
    def has_soles(self) -> bool:
        """Whether the feet are bodies on ankle joints with soles (:meth:`with_feet`)."""
        return self._legs["left"].has_sole

    def foot(self, side: str) -> FootSpec | None:
        """The foot body on the ankle of ``side``: the spec's ``[foot]``, or the URDF's.

        For URDF ankles (``legs.*.ankle_joint``) the foot is what the ankle joint
        moves, measured: its mass, its COM (x, z) and rotational inertia about the
        COM's y axis in the ``{side}_sole`` frame, and the ankle's range and
        velocity limit. None for point feet.
        """
        check_side(side)
        if not self._spec.urdf_ankles:
            return self._spec.foot
        return _urdf_foot(self._model, self._legs[side])

    @property
    def total_mass_kg(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self._model.inertias))

    @property
    def gravity_mps2(self) -> float:
        """|g| of the model (``model.gravity``, along −z) [m/s²]."""
        return float(np.linalg.norm(self._model.gravity.linear))

    @property
    def actuator_names(self) -> tuple[str, ...]:
        """Actuator order used for joint torques u everywhere in bipedctl.

        ``(left_hip, left_knee, right_hip, right_knee, left_ankle, right_ankle)``
        with the spec's joint names; an ankle torque acts between the ground and
        that leg's shank, about +y, and exists only while that foot is on the ground.
        """
        return self._actuator_names

    def torque_limits_Nm(self) -> np.ndarray:
        """Torque limit per actuator [N·m], in :attr:`actuator_names` order.

        The spec's ``torque_limits_Nm`` if it names the actuator, else the URDF's
        ``effort`` for hips and knees (and for URDF ankles), ``ankle_torque_limit_Nm``
        for the ankles a ``[foot]`` or a point foot has (0 without an ankle motor).
        """
        spec = self._spec
        efforts = [self._model.effortLimit[j] for s in SIDES
                   for j in (self._legs[s].hip_v, self._legs[s].knee_v)]  # fmt: skip
        ankle = spec.ankle_torque_limit_Nm if spec.ankle_actuated else 0.0
        ankles = [ankle, ankle]
        if spec.urdf_ankles:
            ankles = [self._model.effortLimit[self._legs[s].ankle_v] for s in SIDES]
        defaults = dict(zip(self._actuator_names, (*efforts, *ankles), strict=True))
        return np.array(
            [spec.torque_limits_Nm.get(name, limit) for name, limit in defaults.items()]
        )

    def limited_joints(self) -> tuple[str, ...]:
        """Hips, knees and, with foot bodies, ankles: the joints whose ranges are checked.

        The gait check and the metrics hold these joints' positions to the model's
        limits (the URDF's ``<limit>``, the spec's ``joint_limits_rad`` or ``[foot]``).
        """
        ankles = tuple(self._model.names[leg.ankle_joint_id] for leg in self._legs.values()
                       if leg.ankle_joint_id is not None)  # fmt: skip
        return (*self._spec.actuated_joints(), *ankles)

    def neutral_configuration(self) -> np.ndarray:
        """Configuration with the base at the origin and every joint at zero."""
        return np.asarray(pin.neutral(self._model)).copy()

    # -- new robots ---------------------------------------------------------------

    def perturbed(self, mass_scale: float = 1.0, inertia_scale: float = 1.0) -> Robot:
        """A copy whose every body mass and rotational inertia are scaled.

        Each body keeps its COM; its mass becomes ``mass_scale·m`` and its
        inertia about the COM ``inertia_scale·I``. Applied to every moving body of
        the model (bodies merged through fixed joints are scaled together).

        Raises:
            ConfigurationError: A scale is not a finite positive number.
        """
        for label, scale in (("mass_scale", mass_scale), ("inertia_scale", inertia_scale)):
            if not (np.isfinite(scale) and scale > 0):
                raise ConfigurationError(
                    f"{label} = {scale} is not a positive number", "use e.g. 1.2 for +20 %"
                )
        model = pin.Model(self._model)
        for j in range(1, model.njoints):
            old = model.inertias[j]
            model.inertias[j] = pin.Inertia(
                old.mass * mass_scale, old.lever.copy(), old.inertia * inertia_scale
            )
        note = f"[mass×{mass_scale:g}, inertia×{inertia_scale:g}]"
        return Robot(model, self._spec, self._package_dirs, self._variant + note)

    def with_virtual_ankles(self) -> Robot:
        """A copy whose stance ankle may take torque although the spec has no ankle motor.

        The virtual-foot assumption: the point foot acts like a foot that can take
        any ankle moment from the ground. Needed to run fully actuated control laws
        (every shipped controller) on a point-footed robot such as RABBIT or Bolt.
        """
        if self._spec.ankle_actuated:
            return self
        spec = replace(self._spec, ankle_actuated=True)
        return Robot(pin.Model(self._model), spec, self._package_dirs,
                     self._variant + "[virtual ankles]")  # fmt: skip

    def with_feet(self) -> Robot:
        """A copy whose legs end in the spec's ``[foot]``: a body on an actuated ankle.

        At each leg's foot frame an ankle joint (revolute about +y, range and
        velocity limit from ``[foot]``, effort ``ankle_torque_limit_Nm``) carries a
        rigid foot (``[foot]`` mass, COM and inertia) whose frame
        ``{side}_sole`` is aligned with the world when the ankle angle is 0 at the
        URDF's zero posture; the spec's ``[sole]`` heel and toe are in that frame.
        The frictional plant uses this by default; the ideal plant when the
        scenario says ``plant.feet = "sole"`` (a foot held in the pose it landed in).

        Raises:
            SpecError: The spec has no ``[foot]`` table.
        """
        if self.has_soles:
            return self
        foot = self._spec.foot
        if foot is None:
            raise SpecError(
                f"robot '{self.name}' has point feet: its spec has no [foot] table",
                "add a [foot] table (mass_kg, inertia_kgm2, com_m; docs/model.md) to the spec",
            )
        model = self._model
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        ankles = []
        for side in SIDES:
            frame_id = model.getFrameId(self._spec.legs[side].foot_frame)
            frame = model.frames[frame_id]
            # The joint frame is the foot frame's position with the world's axes at the
            # zero posture, so "level" is ankle angle 0 whatever the shank frame's tilt.
            world_rotation = data.oMi[frame.parentJoint].rotation
            com = np.array([foot.com_m[0], 0.0, foot.com_m[1]])
            ankles.append(
                _Ankle(
                    side=side,
                    parent_joint=frame.parentJoint,
                    parent_frame=frame_id,
                    placement=pin.SE3(world_rotation.T, frame.placement.translation),
                    inertia=pin.Inertia(foot.mass_kg, com, np.eye(3) * foot.inertia_kgm2),
                    limits=(self._spec.ankle_torque_limit_Nm, foot.ankle_velocity_limit_rad_s,
                            foot.ankle_lower_rad, foot.ankle_upper_rad),
                )
            )  # fmt: skip
        model = _with_ankles(model, ankles)
        return Robot(model, self._spec, self._package_dirs, self._variant + "[feet]")

    def with_payload(
        self, link: str, mass: float, offset: Sequence[float] = (0.0, 0.0, 0.0)
    ) -> Robot:
        """A copy with a point mass rigidly attached to ``link``.

        Args:
            link: URDF link name.
            mass: Payload mass [kg], > 0.
            offset: Payload position from the link's COM, in the link frame [m].
                The default puts it at the COM: the link's COM and its rotational
                inertia about the COM are then unchanged.

        Raises:
            URDFError: ``link`` is not a link of this robot.
            ConfigurationError: ``mass`` is not positive or ``offset`` is not 3 numbers.
        """
        link = self.resolve_link(link)
        offset_arr = np.asarray(offset, dtype=float)
        if not (np.isfinite(mass) and mass > 0) or offset_arr.shape != (3,):
            raise ConfigurationError(
                f"payload mass={mass}, offset={offset!r} is invalid",
                "give mass > 0 [kg] and offset as three numbers [m]",
            )
        frame = self._model.frames[self._model.getFrameId(link)]
        com_in_link = self._link_com_in_link(link)
        point_in_joint = frame.placement.act(com_in_link + offset_arr)
        model = pin.Model(self._model)
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(
            mass, point_in_joint, np.zeros((3, 3))
        )
        note = f"[+{mass:g} kg on {link}]"
        return Robot(model, self._spec, self._package_dirs, self._variant + note)

    def resolve_link(self, link: str) -> str:
        """The URDF link named ``link``; "torso" also names the spec's torso link.

        The alias lets one scenario (a payload or a push on the torso) serve any robot.

        Raises:
            URDFError: No such link.
        """
        if link == "torso":
            link = self._spec.torso_link
        frame_id = self._model.getFrameId(link) if self._model.existFrame(link) else None
        if frame_id is None or self._model.frames[frame_id].type != pin.FrameType.BODY:
            links = [f.name for f in self._model.frames if f.type == pin.FrameType.BODY]
            raise URDFError(
                f"no link named '{link}' in robot '{self.name}'",
                f"use one of: {', '.join(links)} (or 'torso' for the torso link)",
            )
        return link

    def _link_com_in_link(self, link: str) -> np.ndarray:
        """COM of the URDF link's own inertial, in the link frame (zero if massless)."""
        frame = self._model.frames[self._model.getFrameId(link)]
        inertia = frame.inertia
        if inertia.mass > 0:
            return np.asarray(inertia.lever).copy()
        # A link merged into its joint body (the root link or a child of a fixed joint
        # whose frame holds no inertia copy): fall back to the joint body's COM.
        joint_com = self._model.inertias[frame.parentJoint].lever
        return np.asarray(frame.placement.actInv(joint_com)).copy()

    # -- geometry -----------------------------------------------------------------

    def visual_model(self) -> pin.GeometryModel:
        """The URDF's visual geometry for this model (built on each call, each mesh read once).

        Raises:
            URDFError: A mesh named by the URDF cannot be found.
        """
        full = _full_model(self._spec)
        try:
            geometry = pin.buildGeomFromUrdfString(
                full,
                urdf_xml(self._spec),
                pin.GeometryType.VISUAL,
                package_dirs=list(self._package_dirs),
                mesh_loader=mesh_loader(),
            )
        except ValueError as exc:
            raise URDFError(
                f"cannot load the visuals of '{self.urdf_path}': {exc}",
                "install the package holding its meshes, or fix the mesh paths",
            ) from exc
        for visual in geometry.geometryObjects:  # COLLADA meshes that are not Z-up
            turn = up_axis_rotation(visual.meshPath)
            if not np.array_equal(turn, np.eye(3)):
                visual.placement = visual.placement * pin.SE3(turn, np.zeros(3))
                # Draw the triangles coal loaded (scaled already), not the file: meshcat's
                # COLLADA loader would turn it again, and fails on iCub's multi-part meshes.
                visual.meshPath = ""
                visual.meshScale = np.ones(3)
        planar = full
        if self._spec.locked_joints:
            ids = _locked_ids(full, self._spec)
            planar, geometry = pin.buildReducedModel(
                full, geometry, ids, locked_configuration(full, self._spec)
            )
        drawn = geometry.ngeoms > 0
        if self.has_soles and not self._spec.urdf_ankles:
            # with_feet renumbered the joints (frames keep their ids): re-attach by name.
            for visual in geometry.geometryObjects:
                visual.parentJoint = self._model.getJointId(planar.names[visual.parentJoint])
        if self.has_soles and not (self._spec.urdf_ankles and drawn):
            for side in SIDES:
                geometry.addGeometryObject(self._sole_visual(side))
        if not drawn:  # a URDF without visuals (the simple humanoid): a stick figure
            for visual in self._stick_figure():
                geometry.addGeometryObject(visual)
        return geometry

    def _stick_figure(self) -> list[pin.GeometryObject]:
        """Cylinders for torso, thighs and shanks, for a URDF that draws nothing.

        Each link is a cylinder between its joint and the next one down the chain (the
        shank ends at the foot frame); the torso runs from the hip through its COM to
        as far beyond it.
        """
        import coal

        model, radius_m = self._model, 0.025
        hip = model.jointPlacements[self._legs["left"].hip_joint_id].translation
        torso_com = model.inertias[1].lever
        segments = [("torso", 1, hip, 2.0 * torso_com - hip)]
        for side, leg in self._legs.items():
            knee = model.jointPlacements[leg.knee_joint_id].translation
            foot = model.frames[leg.foot_frame_id].placement.translation
            segments += [(f"{side}_thigh", leg.hip_joint_id, np.zeros(3), knee),
                         (f"{side}_shank", leg.knee_joint_id, np.zeros(3), foot)]  # fmt: skip
        visuals = []
        for name, joint, start, end in segments:
            along = end - start
            length = float(np.linalg.norm(along))
            turn = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), along).matrix()
            visual = pin.GeometryObject(f"stick_{name}", joint, pin.SE3(turn, 0.5 * (start + end)),
                                        coal.Cylinder(radius_m, length))  # fmt: skip
            visual.meshColor = np.array([0.55, 0.57, 0.62, 1.0])
            visuals.append(visual)
        return visuals

    def _sole_visual(self, side: str) -> pin.GeometryObject:
        """A flat box from heel to toe under the ankle of the foot on ``side``."""
        import coal

        sole, leg = self._spec.sole, self._legs[side]
        assert leg.ankle_joint_id is not None
        thickness_m, width_m = 0.02, 0.07
        centre = np.array([0.5 * (sole.heel_m[0] + sole.toe_m[0]), 0.0,
                           sole.height_m + 0.5 * thickness_m])  # fmt: skip
        box = coal.Box(sole.length_m, width_m, thickness_m)
        visual = pin.GeometryObject(f"{side}_sole_visual", leg.ankle_joint_id, leg.sole_frame_id,
                                    pin.SE3(np.eye(3), centre), box)  # fmt: skip
        visual.meshColor = np.array([0.2, 0.2, 0.2, 1.0])
        return visual


@dataclass(frozen=True)
class _Ankle:
    """An ankle joint and foot body to add under a shank (see :meth:`Robot.with_feet`)."""

    side: str
    parent_joint: int
    parent_frame: int
    placement: pin.SE3
    inertia: pin.Inertia
    limits: tuple[float, float, float, float]  # effort, velocity, lower, upper


def _with_ankles(model: pin.Model, ankles: Sequence[_Ankle]) -> pin.Model:
    """A copy of ``model`` with each ankle's revolute joint (+y) and foot body added.

    Pinocchio's algorithms (crba above all) need every subtree's velocity indices
    contiguous, which ``Model.addJoint`` on a built model does not keep: the copy is
    rebuilt joint by joint, each ankle inserted right after its parent's subtree.
    Frames keep their ids; each foot gets a BODY frame ``{side}_sole`` on its ankle.
    """
    after = {max([a.parent_joint, *model.subtrees[a.parent_joint]]): a for a in ankles}
    new = pin.Model()
    new.name, new.gravity = model.name, model.gravity
    ids = {0: 0}
    added = {}
    for j in range(1, model.njoints):
        joint = model.joints[j]
        iq, iv = (
            slice(joint.idx_q, joint.idx_q + joint.nq),
            slice(joint.idx_v, joint.idx_v + joint.nv),
        )
        ids[j] = new.addJoint(
            ids[model.parents[j]], joint, model.jointPlacements[j], model.names[j],
            model.effortLimit[iv], model.velocityLimit[iv],
            model.lowerPositionLimit[iq], model.upperPositionLimit[iq],
        )  # fmt: skip
        new.appendBodyToJoint(ids[j], model.inertias[j], pin.SE3.Identity())
        ankle = after.get(j)
        if ankle is not None:
            effort, velocity, lower, upper = (np.array([x]) for x in ankle.limits)
            added[ankle.side] = new.addJoint(ids[ankle.parent_joint], pin.JointModelRY(),
                                             ankle.placement, f"{ankle.side}_ankle",
                                             effort, velocity, lower, upper)  # fmt: skip
            new.appendBodyToJoint(added[ankle.side], ankle.inertia, pin.SE3.Identity())
    for frame in list(model.frames)[1:]:
        new.addFrame(pin.Frame(frame.name, ids[frame.parentJoint], frame.parentFrame,
                               frame.placement, frame.type, frame.inertia))  # fmt: skip
    for ankle in ankles:
        new.addBodyFrame(f"{ankle.side}_sole", added[ankle.side], pin.SE3.Identity(),
                         ankle.parent_frame)  # fmt: skip
    # Per-dof joint data and named configurations: the old joints' rows moved to their
    # new indices, the ankles' left at addJoint's defaults (0; gear ratio 1; angle 0).
    rows_v: list[int] = []
    rows_q: list[int] = []
    for j in range(1, model.njoints):
        moved, old = new.joints[ids[j]], model.joints[j]
        rows_v += range(moved.idx_v, moved.idx_v + old.nv)
        rows_q += range(moved.idx_q, moved.idx_q + old.nq)
    for name in ("armature", "damping", "friction", "rotorInertia", "rotorGearRatio"):
        values = np.array(getattr(new, name))
        values[rows_v] = getattr(model, name)
        setattr(new, name, values)
    for pair in model.referenceConfigurations:  # a std::map: (key, value) pairs
        name, q = pair.key(), pair.data()
        q_new = np.asarray(pin.neutral(new)).copy()
        q_new[rows_q] = q
        new.referenceConfigurations[name] = q_new
    return new


def check_side(side: str) -> None:
    """Raise ConfigurationError unless ``side`` is "left" or "right"."""
    if side not in SIDES:
        raise ConfigurationError(f"stance side {side!r} is not a side", "use 'left' or 'right'")


def other_side(side: str) -> str:
    """The other leg: "left" ↔ "right"."""
    check_side(side)
    return "right" if side == "left" else "left"


# -- loading --------------------------------------------------------------------------


def shipped_robots_dir() -> Path:
    """Folder holding the URDFs and specs shipped with bipedctl.

    Installed, they are the data package ``bipedctl.urdf``; imported straight from
    a source checkout (``python -m`` in the repository), the top-level ``urdf/``.
    """
    try:
        return Path(str(resources.files("bipedctl.urdf")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "urdf"


def shipped_robot_specs() -> dict[str, Path]:
    """``{name: spec path}`` of every robot shipped with bipedctl (a new dict per call).

    The names come from reading every spec; they are read again only when a spec
    file in the folder is added, removed or changed (its size or modification time).
    """
    paths = sorted(shipped_robots_dir().glob("*.toml"))
    stamp = tuple((str(path), path.stat().st_mtime_ns, path.stat().st_size) for path in paths)
    if _shipped_names.get("stamp") != stamp:
        _shipped_names.clear()
        _shipped_names["names"] = tuple((load_spec(path).name, path) for path in paths)
        _shipped_names["stamp"] = stamp
    return dict(_shipped_names["names"])


#: The last listing of :func:`shipped_robot_specs`: its files' stamp and the names.
_shipped_names: dict[str, Any] = {}


def load_robot(name_or_path: str | Path, spec: str | Path | None = None) -> Robot:
    """Load a shipped robot by name, or a URDF (with its spec) from a path.

    Args:
        name_or_path: A shipped robot name (``bipedctl robots`` lists them), a
            robot spec ``.toml`` path, or a ``.urdf`` path.
        spec: Spec TOML for a URDF path; defaults to the ``.toml`` of the same
            stem beside the URDF.

    Returns:
        The validated Robot.

    Raises:
        RobotNotFoundError: Unknown name, missing URDF or spec file.
        SpecError: The spec is malformed or disagrees with the URDF.
        URDFError: The URDF is not a planar biped bipedctl can model.
    """
    spec_path, urdf_override = _locate(name_or_path, spec)
    robot_spec = load_spec(spec_path)
    if urdf_override is not None:
        robot_spec = replace(robot_spec, urdf=str(urdf_override.resolve()), urdf_package="")
    return build_robot(robot_spec)


def build_robot(spec: RobotSpec) -> Robot:
    """Validate the spec's URDF and build its planar Pinocchio model.

    Joints named in ``locked_joints`` are locked with Pinocchio's reduced model at
    ``locked_positions_rad`` (0 if not named; e.g. a 3-D biped's hip abduction, a
    humanoid's arms), which leaves a planar biped.
    """
    urdf_path = spec.urdf_path
    if not urdf_path.is_file():
        raise RobotNotFoundError(
            f"URDF '{urdf_path}' named by spec '{spec.source}' does not exist",
            "fix the spec's 'urdf' key (relative paths are from the spec's folder)",
        )
    tree = validate_urdf(urdf_path, spec)
    model = _planar_model(urdf_path, spec)
    _check_model(model, spec, tree)
    return Robot(model, spec, spec.package_dirs)


def _urdf_foot(model: pin.Model, leg: Leg) -> FootSpec:
    """The foot that ``leg``'s URDF ankle joint moves, as a :class:`FootSpec`."""
    assert leg.ankle_joint_id is not None and leg.ankle_v is not None
    # Every joint below the ankle is locked (validate_urdf): the foot is one body.
    assert leg.sole_frame_id is not None
    in_sole = model.frames[leg.sole_frame_id].placement.actInv(model.inertias[leg.ankle_joint_id])
    return FootSpec(
        mass_kg=float(in_sole.mass),
        inertia_kgm2=float(in_sole.inertia[1, 1]),
        com_m=(float(in_sole.lever[0]), float(in_sole.lever[2])),
        ankle_lower_rad=float(model.lowerPositionLimit[leg.ankle_v]),
        ankle_upper_rad=float(model.upperPositionLimit[leg.ankle_v]),
        ankle_velocity_limit_rad_s=float(model.velocityLimit[leg.ankle_v]),
    )


def urdf_xml(spec: RobotSpec) -> str:
    """The URDF text Pinocchio parses: the file, its rounded angles snapped if the spec says.

    See :mod:`bipedctl.robot.rounding` (``snap_angles_rad``).
    """
    text = spec.urdf_path.read_text()
    if spec.snap_angles_rad:
        text = snapped_urdf(text, spec.snap_angles_rad)[0]
    return text


def _full_model(spec: RobotSpec) -> pin.Model:
    """The URDF's model on the planar root, its torso turned by ``base_yaw_rad``."""
    model = model_from_xml(urdf_xml(spec), spec.urdf_path, planar_root_joint(), "root_joint")
    if spec.base_yaw_rad:
        turn_root_body(model, 1, spec.base_yaw_rad)
    return model


def _locked_ids(model: pin.Model, spec: RobotSpec) -> list[int]:
    missing = [name for name in spec.locked_joints if not model.existJointName(name)]
    if missing:
        raise SpecError(
            f"{spec.source}: locked_joints names '{missing[0]}', not a joint of the URDF",
            "list only joints of the URDF in locked_joints",
        )
    return [model.getJointId(name) for name in spec.locked_joints]


def locked_configuration(model: pin.Model, spec: RobotSpec) -> np.ndarray:
    """The full model's configuration that holds each locked joint at its stated position.

    Every other joint is at 0 (``pin.neutral``); a locked joint at
    ``locked_positions_rad`` (a continuous joint's angle is stored as cos, sin).
    """
    q = np.asarray(pin.neutral(model)).copy()
    for name, position in spec.locked_positions_rad.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = position
        elif joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = np.cos(position), np.sin(position)
        else:
            raise SpecError(
                f"{spec.source}: locked_positions_rad.{name}: joint '{name}' is a"
                f" {joint.shortname()} with nq = {joint.nq}, not a hinge or slider",
                "remove its position (it is then locked at its neutral configuration)",
            )
    return q


def _planar_model(urdf_path: Path, spec: RobotSpec) -> pin.Model:
    model = _full_model(spec)
    if spec.locked_joints:
        model = pin.buildReducedModel(
            model, _locked_ids(model, spec), locked_configuration(model, spec)
        )
    if spec.urdf_ankles:
        _add_ankle_frames(model, spec)
    for name, (lower, upper) in spec.joint_limits_rad.items():
        if model.existJointName(name):  # _check_model names the others
            idx = model.joints[model.getJointId(name)].idx_q
            model.lowerPositionLimit[idx], model.upperPositionLimit[idx] = lower, upper
    return model


def _add_ankle_frames(model: pin.Model, spec: RobotSpec) -> None:
    """Add, per leg, the ankle point on the shank and the sole frame on the URDF ankle.

    ``{side}_ankle_point`` (rigid on the shank at the ankle's axis) plays the point
    foot's part; ``{side}_sole`` (a BODY frame on the ankle joint, at its origin,
    with the world's axes at the zero posture) is the frame of the heel and toe, as
    for the feet :meth:`Robot.with_feet` adds.
    """
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    for name in (f"{side}_{kind}" for side in SIDES for kind in ("ankle_point", "sole")):
        if model.existFrame(name):
            raise URDFError(
                f"URDF '{spec.urdf_path.name}' has a link or joint named '{name}', a frame"
                " bipedctl adds for URDF ankles",
                f"rename '{name}' in the URDF",
            )
    for side in SIDES:
        ankle_id = model.getJointId(spec.legs[side].ankle_joint)
        parent = model.parents[ankle_id]
        model.addFrame(pin.Frame(f"{side}_ankle_point", parent, model.jointPlacements[ankle_id],
                                 pin.FrameType.OP_FRAME))  # fmt: skip
        world_rotation = data.oMi[ankle_id].rotation
        model.addFrame(pin.Frame(f"{side}_sole", ankle_id, pin.SE3(world_rotation.T, np.zeros(3)),
                                 pin.FrameType.BODY))  # fmt: skip


def _locate(name_or_path: str | Path, spec: str | Path | None) -> tuple[Path, Path | None]:
    """Return (spec path, URDF path overriding the spec's own, or None)."""
    text = str(name_or_path)
    shipped = shipped_robot_specs()
    if spec is None and text in shipped:
        return shipped[text], None
    path = Path(text)
    if path.suffix == ".toml":
        return path, None
    if path.suffix == ".urdf":
        if not path.is_file():
            raise RobotNotFoundError(
                f"URDF file '{path}' does not exist", "check the path (relative to the cwd)"
            )
        spec_path = Path(spec) if spec is not None else path.with_suffix(".toml")
        if not spec_path.is_file():
            raise RobotNotFoundError(
                f"no robot spec '{spec_path}' for URDF '{path}'",
                "write a spec naming feet, hips and knees (docs/model.md) and pass spec=",
            )
        return spec_path, path
    raise RobotNotFoundError(
        f"'{text}' is neither a shipped robot nor a .urdf/.toml path",
        f"use one of: {', '.join(shipped)}, or a path to a URDF or spec",
    )


def _resolve_leg(model: pin.Model, spec: RobotSpec, side: str) -> Leg:
    names = spec.legs[side]
    hip_id = model.getJointId(names.hip_joint)
    knee_id = model.getJointId(names.knee_joint)
    foot_id = model.getFrameId(names.foot_frame or f"{side}_ankle_point")
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    hip = data.oMi[hip_id].translation
    knee = data.oMi[knee_id].translation
    foot = data.oMf[foot_id].translation
    ankle: dict[str, Any] = {}
    if model.existFrame(f"{side}_sole"):  # added by Robot.with_feet or for URDF ankles
        sole_id = model.getFrameId(f"{side}_sole")
        ankle_id = model.frames[sole_id].parentJoint
        ankle = {
            "ankle_joint_id": ankle_id,
            "ankle_v": model.joints[ankle_id].idx_v,
            "ankle_axis_sign": _axis_sign(model, data, ankle_id),
            "sole_frame_id": sole_id,
        }
    return Leg(
        side=side,
        hip_joint_id=hip_id,
        knee_joint_id=knee_id,
        hip_v=model.joints[hip_id].idx_v,
        knee_v=model.joints[knee_id].idx_v,
        hip_axis_sign=_axis_sign(model, data, hip_id),
        knee_axis_sign=_axis_sign(model, data, knee_id),
        foot_frame_id=foot_id,
        thigh_length_m=float(np.hypot(*(knee - hip)[[0, 2]])),
        shank_length_m=float(np.hypot(*(foot - knee)[[0, 2]])),
        **ankle,
    )


def _axis_sign(model: pin.Model, data: pin.Data, joint_id: int) -> float:
    return float(np.sign(world_axis(model, data, joint_id)[1]))


def _check_model(model: pin.Model, spec: RobotSpec, tree: UrdfTree) -> None:
    """Checks that need the kinematic model: 1-DOF hinges, axes along ±y, one hip.

    The model is the planar one, its locked joints at their positions: a hinge
    whose axis leaves ±y there is reported with the locked joints above it (in the
    URDF's ``tree``) that are held off zero, which may tilt it.
    """
    hinges = (*spec.actuated_joints(), *(spec.legs[s].ankle_joint for s in SIDES))
    hinges = tuple(name for name in hinges if name)
    for name in hinges:
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1 or joint.nv != 1:
            raise URDFError(
                f"joint '{name}' is a {joint.shortname()} with nq = {joint.nq}, nv = {joint.nv}"
                " (a URDF 'continuous' joint is unbounded and stored as cos/sin), not a"
                " revolute joint",
                f"make '{name}' type=\"revolute\" with <limit lower=.. upper=.. effort=..>"
                " in the URDF (bipedctl models bounded hinges)",
            )
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    tilted = {name: x for name, x in spec.locked_positions_rad.items() if x != 0.0}
    parent_joint = {joint.child: joint for joint in tree.joints}
    by_name = {joint.name: joint for joint in tree.joints}
    for name in hinges:
        joint_id = model.getJointId(name)
        axis = world_axis(model, data, joint_id)
        if abs(abs(axis[1]) - 1.0) > _AXIS_TOLERANCE:
            above, link = [], by_name[name].parent
            while link in parent_joint:
                above.append(parent_joint[link].name)
                link = parent_joint[link].parent
            held = ", ".join(f"{j} = {tilted[j]:g}" for j in above if j in tilted)
            fix = (
                f"the locked joints above it held off zero ({held}) tilt it out of the sagittal"
                " plane: hold them at 0 in locked_positions_rad"
                if held
                else "planar bipeds turn about the y axis: set <axis xyz='0 1 0'/> and give"
                " the joint origin no roll or yaw"
            )
            raise URDFError(
                f"joint '{name}' turns about {np.round(axis, 6).tolist()} in the world, not ±y"
                " (the legs do not move in parallel sagittal planes)",
                fix,
            )
    hips = [data.oMi[model.getJointId(spec.legs[s].hip_joint)].translation for s in SIDES]
    gap = float(np.hypot(*(hips[0] - hips[1])[[0, 2]]))
    if gap > 1e-9:
        raise URDFError(
            f"the hips '{spec.legs['left'].hip_joint}' and '{spec.legs['right'].hip_joint}' are"
            f" {gap:.4g} m apart in the x-z plane",
            "both hip joints must share one point in the sagittal plane (they may differ in y)",
        )
    for name in spec.joint_limits_rad:
        if not model.existJointName(name) or name in spec.locked_joints:
            kept = (*spec.actuated_joints(), *(spec.legs[s].ankle_joint for s in SIDES))
            raise SpecError(
                f"{spec.source}: joint_limits_rad names '{name}', not a hip, knee or ankle"
                " of the model",
                f"use one of: {', '.join(name for name in kept if name)}",
            )
