r"""The plant interface: what the simulator asks of a contact model, and the contact points.

A plant is the robot's true dynamics (its own Robot, never the controller's) on a
flat ground at z = 0, with one contact model:

* :class:`~bipedctl.plant.ideal.IdealPlant`: the paper's assumption. A foot the
  phase machine puts down is held bilaterally where it landed; touchdown is a
  plastic impact. Exact, and it lets the ground pull.
* :class:`~bipedctl.plant.frictional.FrictionalPlant`: a real floor. Every contact
  point is unilateral with Coulomb friction, solved at each time step; lift-off,
  slip, foot roll and inelastic impact come out of the contact model.

Both take the same generalized force τ (actuators, already saturated, plus
external loads), step (q, v) over dt, and report the ground force on every
contact point and its status (:class:`ContactStatus`). The phase machine tells
the plant which feet it expects on the ground (:meth:`Plant.touch_down`,
:meth:`Plant.lift`); the ideal plant obeys, the frictional one ignores it.

Contact points (:func:`contact_points`): a point foot is one point at the foot
frame; a foot body (``robot.with_feet()``) touches at the heel and toe of its sole.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import IntEnum
from types import ModuleType
from typing import Any, ClassVar, NamedTuple, Protocol, TypeVar

import numpy as np
import pinocchio as pin

from bipedctl.config import from_mapping
from bipedctl.errors import ConfigurationError
from bipedctl.model import SIDES, Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_XZ = slice(0, 3, 2)  # the x and z rows (a view: fancy indexing costs ~2 µs per call)
_LANDMARK_XZ = np.array([0, 2, 3, 5, 6, 8])  # x, z of three stacked 3-D points
#: Plant integration step used unless a scenario says otherwise [s].
DEFAULT_PLANT_DT_S = 1e-3
#: Coulomb μ of the floor unless a scenario says otherwise (rubber on concrete: 0.6–0.9).
DEFAULT_FRICTION_COEFFICIENT = 0.7


class ContactStatus(IntEnum):
    """State of one contact point over a plant step (logged as these integer codes)."""

    OPEN = 0  #: no normal force (the point is off the ground, or touching without load)
    STICK = 1  #: loaded, not sliding
    SLIP = 2  #: loaded and sliding: the friction force is on the cone's edge


@dataclass(frozen=True)
class ContactPoint:
    """A point of a foot that can touch the ground.

    Attributes:
        name: ``{side}_foot`` for a point foot, ``{side}_heel`` / ``{side}_toe`` for a sole.
        side: "left" or "right".
        joint_id: Pinocchio joint carrying the point.
        placement: The point in that joint's frame (identity rotation).
    """

    name: str
    side: str
    joint_id: int
    placement: pin.SE3


def contact_points(robot: Robot) -> tuple[ContactPoint, ...]:
    """The contact points of ``robot``: per side, the point foot, or the heel then the toe."""
    model = robot.model
    points = []
    for side in SIDES:
        leg = robot.leg(side)
        if leg.sole_frame_id is None:
            frame = model.frames[leg.foot_frame_id]
            points.append(ContactPoint(f"{side}_foot", side, frame.parentJoint, frame.placement))
            continue
        sole = model.frames[leg.sole_frame_id]
        for label, (x, z) in (("heel", robot.spec.sole.heel_m), ("toe", robot.spec.sole.toe_m)):
            offset = pin.SE3(np.eye(3), np.array([x, 0.0, z]))
            points.append(ContactPoint(f"{side}_{label}", side, sole.parentJoint,
                                       sole.placement * offset))  # fmt: skip
    return tuple(points)


class PlantOptions(Protocol):
    """What a scenario's ``[plant]`` table gives a contact model (``Scenario.plant``)."""

    @property
    def friction_coefficient(self) -> float:
        """Coulomb μ of the floor."""

    @property
    def baumgarte_kp_per_s2(self) -> float:
        """Contact stabilisation position gain of held feet [1/s²]."""

    @property
    def baumgarte_kd_per_s(self) -> float:
        """Contact stabilisation velocity gain of held feet [1/s]."""

    @property
    def settings(self) -> Mapping[str, Any]:
        """The contact model's own settings (``[plant.settings]``)."""


class ContactReport(NamedTuple):
    """What a plant step tells of the ground: per contact point and per foot.

    Attributes:
        point_forces_N: Ground force on each contact point, rows in ``Plant.points``
            order, world (x, z) [N]: the ideal plant's at the step's start, a time
            stepper's mean over the step.
        point_status: Each point's :class:`ContactStatus` code.
        foot_moments_Nm: Ground moment about +y on each foot about its ankle (left,
            right) [N·m].
    """

    point_forces_N: np.ndarray
    point_status: np.ndarray
    foot_moments_Nm: np.ndarray


@dataclass(frozen=True)
class SolverRecord:
    """A time-stepping contact solver's record over a run.

    Attributes:
        steps: Steps solved.
        unconverged_steps: Steps that hit the iteration limit before the tolerance.
        worst_residual: The largest residual of those steps (None: the solver has no
            impulse residual, MuJoCo's).
        tolerance_Ns: The solver's absolute tolerance [N·s] (None: not an impulse).
    """

    steps: int
    unconverged_steps: int
    worst_residual: float | None
    tolerance_Ns: float | None


S = TypeVar("S")


def plant_settings(settings_type: type[S], options: PlantOptions, **given: Any) -> S:
    """A contact model's settings: ``[plant.settings]`` read strictly into ``settings_type``.

    ``given`` are fields the ``[plant]`` table itself sets (``friction_coefficient``);
    ``[plant.settings]`` may not set them again.

    Raises:
        ConfigurationError: An unknown key, a wrong type, or a key ``[plant]`` sets.
    """
    table = dict(options.settings)
    repeated = sorted(set(table) & set(given))
    if repeated:
        raise ConfigurationError(
            f"plant.settings.{repeated[0]} repeats a key of [plant]",
            f"set {repeated[0]} under [plant] only",
        )
    return from_mapping(settings_type, {**table, **given}, "plant.settings", ConfigurationError)


def no_settings(name: str, options: PlantOptions) -> None:
    """Refuse a ``[plant.settings]`` table for a contact model that takes none."""
    if options.settings:
        key = next(iter(options.settings))
        raise ConfigurationError(
            f"plant.settings.{key}: the {name} plant takes no [plant.settings]",
            "remove the [plant.settings] table (docs/simulation.md lists each plant's settings)",
        )


class Plant(ABC):
    """One simulated robot on flat ground: a contact model plus shared kinematics.

    A contact model is a subclass registered under its :attr:`name`
    (:func:`bipedctl.plant.register_plant`); scenarios name it as ``plant.contact``.
    After each :meth:`step`, :attr:`point_forces_N` holds the ground force on every
    contact point (rows in :attr:`points` order, columns world (x, z) [N]) and
    :attr:`point_status` its :class:`ContactStatus`; :meth:`contact_report` gives
    both with the foot moments.

    Args:
        robot: The plant robot (true parameters).
        core: The compiled core (:mod:`bipedctl.compiled`) for a plant built on it
            (:meth:`with_core`), else None: the Python reference.
    """

    #: The registry name (``plant.contact`` of a scenario).
    name: ClassVar[str] = ""
    #: True: the phase machine decides the contacts (it puts feet down and lifts them;
    #: touchdown is a state guard and an impact map). False: the contact model decides
    #: them and the phase machine senses them through foot forces, as a robot would.
    holds_feet: ClassVar[bool] = False

    def __init__(self, robot: Robot, core: ModuleType | None = None) -> None:
        """Kinematic workspaces and the contact points of ``robot``."""
        self.robot = robot
        self.model = robot.model
        self.core = core
        self._kin_data = self.model.createData()
        self.points = contact_points(robot)
        self._foot_ids = {side: robot.leg(side).foot_frame_id for side in SIDES}
        # The hip joint's own JOINT frame (identity placement): its placement is oMi of
        # the hip, read through updateFramePlacement, cheaper than data.oMi[...].
        hip_frame = self.model.getFrameId(self.model.names[robot.leg("left").hip_joint_id])
        self._landmark_frames = (self._foot_ids["left"], self._foot_ids["right"], hip_frame)
        self._landmarks = (
            None if core is None
            else core.Landmarks(self.model.saveToString(), list(self._landmark_frames))
        )  # fmt: skip
        self._landmarks_at: tuple[np.ndarray, np.ndarray] | None = None
        self.point_forces_N = np.zeros((len(self.points), 2))
        self.point_status = np.zeros(len(self.points), dtype=np.int8)
        #: Sum over a foot's points: (2 feet) × (P points).
        self._foot_of_point = np.array(
            [[point.side == side for point in self.points] for side in SIDES], dtype=float
        )

    # -- construction ------------------------------------------------------------------

    @classmethod
    @abstractmethod
    def settings_from(cls, options: PlantOptions) -> Any:
        """This contact model's settings from a scenario's ``[plant]`` table.

        Raises:
            ConfigurationError: A setting it does not know, or a bad value.
        """

    @classmethod
    @abstractmethod
    def build(cls, robot: Robot, options: PlantOptions) -> Plant:
        """The contact model on ``robot`` with the settings of ``options``."""

    # -- contact model -------------------------------------------------------------

    @abstractmethod
    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) after dt_s with the generalized force τ held [N, N·m]."""

    @abstractmethod
    def hold(self, q: np.ndarray, sides: Iterable[str]) -> None:
        """The feet on ``sides`` are on the ground at q, at rest (a run's start).

        The ideal plant holds them there; the frictional plant needs no telling.
        """

    @abstractmethod
    def touch_down(
        self, q: np.ndarray, v: np.ndarray, sides: Iterable[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The phase machine puts the feet on ``sides`` down at (q, v).

        Returns:
            (v⁺, impulses) with the ground impulse on each foot [N·s], rows (left,
            right), columns (x, z): the ideal plant's plastic impact; the frictional
            plant changes nothing here (its impacts happen inside :meth:`step`).
        """

    def with_core(self, core: ModuleType) -> Plant:
        """This plant (not yet stepped) on the compiled core, where it has a compiled twin.

        A contact model without one (MuJoCo's, a plug-in's) returns itself.
        """
        return self

    @abstractmethod
    def with_robot(self, robot: Robot) -> Plant:
        """The same plant, in the same contact state, on a changed robot (a payload)."""

    @abstractmethod
    def lift(self, side: str) -> None:
        """The phase machine takes the foot on ``side`` off the ground (ideal: releases it)."""

    @property
    def backend(self) -> str:
        """What steps this plant: "compiled" (its twin in the compiled core) or "python"."""
        return "python" if self.core is None else "compiled"

    # -- forces --------------------------------------------------------------------

    def solver_record(self) -> SolverRecord | None:
        """The contact solver's record over the run; None for a plant without one."""
        return None

    def contact_report(self) -> ContactReport:
        """The last step's ground forces and statuses per point and moments per foot."""
        return ContactReport(self.point_forces_N, self.point_status, self.foot_moments_Nm())

    def foot_forces_N(self) -> np.ndarray:
        """Ground force on each foot of the last step, rows (left, right), (x, z) [N]."""
        return self._foot_of_point.dot(self.point_forces_N)

    @abstractmethod
    def foot_moments_Nm(self) -> np.ndarray:
        """Ground moment about +y on each foot about its foot frame origin (ankle) [N·m].

        Σ over the foot's contact points of (r_p − r_ankle) × f_p (y component), of the
        last step; zero for a point foot, whose contact point is its foot frame.
        """

    # -- kinematics and energy -----------------------------------------------------

    def point_positions_m(self, q: np.ndarray) -> np.ndarray:
        """World (x, z) of every contact point, rows in :attr:`points` order [m]."""
        data = self._kin_data
        pin.forwardKinematics(self.model, data, q)
        return np.array(
            [data.oMi[p.joint_id].act(p.placement.translation)[_XZ] for p in self.points]
        )

    def foot_state(self, q: np.ndarray, v: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
        """World (x, z) position [m] and velocity [m/s] of the foot frame on ``side``."""
        pin.forwardKinematics(self.model, self._kin_data, q, v)
        frame = self._foot_ids[side]
        position = pin.updateFramePlacement(self.model, self._kin_data, frame).translation
        velocity = pin.getFrameVelocity(self.model, self._kin_data, frame, _LWA).linear
        return position[_XZ].copy(), velocity[_XZ].copy()

    def foot_height_m(self, q: np.ndarray, side: str) -> float:
        """World z of the foot frame on ``side`` [m] (the touchdown guard's cheap path)."""
        pin.forwardKinematics(self.model, self._kin_data, q)
        frame = self._foot_ids[side]
        return float(pin.updateFramePlacement(self.model, self._kin_data, frame).translation[2])

    def landmarks_m(self, q: np.ndarray) -> np.ndarray:
        """World (x, z) of the left foot, the right foot and the hip point, rows in that order [m].

        One kinematics pass: the simulator's touchdown guard and its log share it.
        The hip point is shared by both hip joints in the sagittal plane; it is the
        torso origin only for URDFs drawn that way (the seed robot, not Bolt).
        """
        if self._landmarks is not None:
            known = self._landmarks_at
            if known is not None and known[0] is q:  # the compiled step found them already
                return known[1]
            landmarks: np.ndarray = self._landmarks.at(q)
            return landmarks
        model, data = self.model, self._kin_data
        pin.forwardKinematics(model, data, q)
        left, right, hip = self._landmark_frames
        return np.concatenate(
            (
                pin.updateFramePlacement(model, data, left).translation,
                pin.updateFramePlacement(model, data, right).translation,
                pin.updateFramePlacement(model, data, hip).translation,
            )
        )[_LANDMARK_XZ].reshape(3, 2)

    def remember_landmarks(self, q: np.ndarray, landmarks: np.ndarray) -> None:
        """A compiled step's landmarks at the q it returned: :meth:`landmarks_m` of that q."""
        self._landmarks_at = (q, landmarks)

    def feet_positions_m(self, q: np.ndarray) -> np.ndarray:
        """World (x, z) of both foot frames, rows (left, right) [m]."""
        return self.landmarks_m(q)[:2]

    def energy(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential energy [J] (potential zero at z = 0)."""
        kinetic = pin.computeKineticEnergy(self.model, self._kin_data, q, v)
        potential = pin.computePotentialEnergy(self.model, self._kin_data, q)
        return float(kinetic), float(potential)

    def link_torque(self, link: str, torque_Nm: float) -> np.ndarray:
        """Generalized force of an external torque about +y on ``link`` [N·m].

        Raises:
            URDFError: ``link`` is not a link of the robot ("torso" names its torso).
        """
        frame = self.model.getFrameId(self.robot.resolve_link(link))
        q = self.robot.neutral_configuration()
        pin.computeJointJacobians(self.model, self._kin_data, q)
        pin.updateFramePlacements(self.model, self._kin_data)
        angular_y = pin.getFrameJacobian(self.model, self._kin_data, frame, _LWA)[4]
        return np.asarray(angular_y) * torque_Nm
