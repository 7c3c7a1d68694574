r"""The frictional plant: unilateral contact points with Coulomb friction, time-stepped.

A real floor. Every contact point (a point foot, or the heel and toe of a sole)
may touch the flat ground z = 0; none is ever held. One step of length dt is
the semi-implicit (Moreau–Jean) scheme at the velocity level:

.. math::

    v^* = v + dt\, M^{-1}(τ - n), \qquad
    v^+ = v^* + M^{-1} J^T λ, \qquad q^+ = q + dt\, v^+,

with λ the contact impulses [N·s] of all points, J their stacked 3-row Jacobians
(x, y, z in world axes; y is zero in the plane) and, for each point i with
normal velocity σ_n = J_n v⁺ + φ_i/dt (φ_i its height) and tangential velocity
σ_t = J_t v⁺, the Coulomb conditions

.. math::

    0 \le λ_n \perp σ_n \ge 0, \qquad |λ_t| \le μ λ_n, \qquad
    σ_t \ne 0 \Rightarrow λ_t = -μ λ_n\, σ_t/|σ_t| .

The φ/dt term asks only that the point be above the ground at the end of the
step, so a point in the air takes no force (whatever its height, all points are
always in the problem) and a point that penetrated is pushed back within one
step. Impacts are plastic (σ_n = 0 after a landing), and lift-off, slip, stick
and foot roll all come out of these conditions. Pinocchio solves the nonlinear
complementarity problem (``ADMMConstraintSolver`` with ``solve_ncp``, De Saxcé's
correction) on the Delassus operator J M⁻¹ Jᵀ of ``ConstraintCholeskyDecomposition``,
warm-started from the previous step's impulses.

What it cannot do: compliance (contacts are rigid), rolling resistance, a ground
other than the plane z = 0, friction anisotropy, or restitution.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from bipedctl.errors import ConfigurationError
from bipedctl.model import SIDES, Robot
from bipedctl.plant.interface import (
    DEFAULT_FRICTION_COEFFICIENT,
    ContactPoint,
    ContactStatus,
    Plant,
    PlantOptions,
    SolverRecord,
    plant_settings,
)
from bipedctl.plant.registry import register_plant

_XZ = slice(0, 3, 2)
_STICK = int(ContactStatus.STICK)
#: A point is loaded when its normal impulse exceeds this many solver tolerances.
_LOADED_TOLERANCES = 10.0


@dataclass(frozen=True)
class FrictionalSettings:
    """The contact model's constants: ``plant.friction_coefficient`` and ``[plant.settings]``.

    Attributes:
        friction_coefficient: Coulomb μ, the same for every point (``plant.friction_coefficient``).
        tolerance_Ns: Absolute feasibility and complementarity tolerance of the
            solver [N·s]. At the default 1e-8 N·s a step's v⁺ is within 4e-7 of the
            1e-12 step's and a body's contact force within 1.2e-4 N, in 28 ADMM
            iterations instead of 70 (docs/simulation.md, "Contact solver tolerance").
        max_iterations: Solver iteration limit per step (a step that reaches it is
            counted: :attr:`CoulombContacts.unconverged_steps`).
        damping: Regularisation added to M and to the Delassus operator's diagonal.
        slip_speed_mps: A loaded point moving faster than this along the ground is
            SLIP, else STICK [m/s].
    """

    friction_coefficient: float = DEFAULT_FRICTION_COEFFICIENT
    tolerance_Ns: float = 1e-8
    max_iterations: int = 500
    damping: float = 1e-10
    slip_speed_mps: float = 1e-4


class CoulombContacts:
    """The time-stepper of the module docstring, for any Pinocchio model and contact points.

    After each :meth:`step`: :attr:`impulses_Ns` (x, y, z per point, world axes),
    :attr:`point_forces_N` (x, z per point: λ/dt, the mean force over the step),
    :attr:`point_status` (:class:`ContactStatus` codes), :attr:`heights_m` (each
    point's height at the step's start), :attr:`point_velocities_mps` (J v⁺, x, y, z
    per point), :attr:`free_velocity`
    (v*), :attr:`iterations` and :attr:`converged`. Over all steps: :attr:`steps`,
    :attr:`unconverged_steps` (the solver hit ``max_iterations`` before the tolerance)
    and :attr:`worst_residual` (the largest of their primal, dual and
    complementarity residuals: the quantities the solver's absolute tolerance,
    ``tolerance_Ns``, bounds; they mix impulse and velocity units).

    Args:
        model: The Pinocchio model (its own workspace is created here).
        points: Contact points (joint and placement of each).
        settings: Friction coefficient and solver settings.

    Raises:
        ConfigurationError: A friction coefficient that is not a finite number >= 0.
    """

    def __init__(
        self,
        model: pin.Model,
        points: Sequence[ContactPoint],
        settings: FrictionalSettings | None = None,
    ) -> None:
        """Build one point-contact constraint per point, the Delassus factorisation and solver."""
        self.settings = _checked(settings)
        mu = self.settings.friction_coefficient
        self.model = model
        self.points = tuple(points)
        self._data = model.createData()
        self._models = pin.StdVec_ConstraintModel()
        self._datas = pin.StdVec_ConstraintData()
        for point in self.points:
            # Ground first: the constraint frame is the world's, its z axis the normal.
            contact = pin.PointContactConstraintModel(
                model, 0, pin.SE3.Identity(), point.joint_id, point.placement
            )
            contact.setFriction(mu)
            constraint = pin.ConstraintModel(contact)
            self._models.append(constraint)
            self._datas.append(constraint.createData())
        # The variant wrapper's calc costs 5× the typed one (it throws and catches inside);
        # extract() gives the typed objects stored in the vectors, updated in place.
        pairs = zip(self._models, self._datas, strict=True)
        self._typed = [(model.extract(), data.extract()) for model, data in pairs]
        size = 3 * len(self.points)
        self._cholesky = pin.ConstraintCholeskyDecomposition(
            model, self._data, self._models, self._datas
        )
        self._solver = pin.ADMMConstraintSolver(size)
        self._solver_settings = pin.ADMMSolverSettings()
        self._solver_settings.solve_ncp = True
        # The default OSQP rule of ρ stalls on sliding contacts (a quarter of the steps
        # of a sliding point ran out of iterations); the spectral rule converges in ~10.
        self._solver_settings.admm_update_rule = pin.ADMMUpdateRule.SPECTRAL
        self._solver_settings.max_iterations = self.settings.max_iterations
        for name in ("absolute_feasibility_tol", "absolute_complementarity_tol"):
            setattr(self._solver_settings, name, self.settings.tolerance_Ns)
        for name in ("relative_feasibility_tol", "relative_complementarity_tol"):
            setattr(self._solver_settings, name, 0.0)
        self._result = pin.ADMMSolverResult()
        self._normal_rows = np.arange(2, size, 3)
        self._tangent_rows = np.arange(0, size, 3)
        # Positions from one placement per joint: the joint's points are contiguous rows
        # (contact_points lists them so), each (x, y, z, 1) mapped by the joint's 4×4.
        self._point_groups = [
            (joint, rows, np.array([[*self.points[k].placement.translation, 1.0]
                                    for k in range(rows.start, rows.stop)]).T)
            for joint, rows in _point_groups(self.points)
        ]  # fmt: skip
        self.heights_m = np.zeros(len(self.points))
        self._positions = np.zeros((len(self.points), 4))
        self._placements = [np.eye(4) for _ in self._point_groups]
        self.impulses_Ns = np.zeros(size)
        self.point_forces_N = np.zeros((len(self.points), 2))
        self.point_status = np.zeros(len(self.points), dtype=np.int8)
        self.point_velocities_mps = np.zeros(size)
        self.free_velocity = np.zeros(model.nv)
        self.iterations = 0
        self.converged = True
        self.steps = 0
        self.unconverged_steps = 0
        self.worst_residual = 0.0

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q⁺, v⁺) after one time step of dt_s with the generalized force τ held."""
        model, data = self.model, self._data
        models, datas = self._models, self._datas
        # The WORLD convention: the kinematics and spatial inertias the constraints read.
        pin.crba(model, data, q, pin.Convention.WORLD)
        v_free = v + dt_s * pin.aba(model, data, q, v, tau)
        for constraint, constraint_data in self._typed:
            constraint.calc(model, data, constraint_data)
        positions, oMi, placements = self._positions, data.oMi, self._placements
        for group, (joint, rows, local) in enumerate(self._point_groups):
            placements[group] = placement = oMi[joint].homogeneous
            positions[rows] = placement.dot(local).T
        heights = self.heights_m = positions[:, 2]
        self._cholesky.compute(model, data, models, datas, self.settings.damping)
        jacobian = pin.getConstraintsJacobian(model, data, models, datas)
        drift = jacobian.dot(v_free)
        drift[self._normal_rows] += heights / dt_s
        self._result.setConstraintImpulseGuess(self.impulses_Ns)
        delassus = self._cholesky.getDelassusOperatorCholeskyExpression()
        self.converged = bool(
            self._solver.solve(delassus, drift, models, datas, self._solver_settings, self._result)
        )
        self.iterations = int(self._result.iterations)
        self.steps += 1
        if not self.converged:
            result = self._result
            self.unconverged_steps += 1
            residuals = (result.primal_feasibility, result.dual_feasibility,
                         result.complementarity)  # fmt: skip
            self.worst_residual = max(self.worst_residual, *residuals)
        impulses = np.asarray(self._result.retrieveConstraintImpulses()).copy()
        v_next = v_free + self._cholesky.getInverseMassMatrix().dot(jacobian.T.dot(impulses))
        self.impulses_Ns, self.free_velocity = impulses, v_free
        self.point_velocities_mps = jacobian.dot(v_next)
        self._record(impulses, dt_s)
        return q + dt_s * v_next, v_next

    def moments_about_joints_Nm(self) -> np.ndarray:
        """Per group of points on one joint: Σ (r − r_joint) × f, y component [N·m].

        The moment of the last step's point forces about each carrying joint's origin
        (its placement at the step's start), groups in :attr:`point_groups` order.
        """
        forces = self.point_forces_N
        moments = np.zeros(len(self._point_groups))
        for group, (_, rows, _) in enumerate(self._point_groups):
            levers = self._positions[rows, :3] - self._placements[group][:3, 3]
            moments[group] = levers[:, 2].dot(forces[rows, 0]) - levers[:, 0].dot(forces[rows, 1])
        return moments

    @property
    def point_groups(self) -> list[tuple[int, slice]]:
        """(joint id, rows) of the points each joint carries."""
        return [(joint, rows) for joint, rows, _ in self._point_groups]

    def _record(self, impulses: np.ndarray, dt_s: float) -> None:
        """Point forces (x, z) [N] and each point's status from its impulse and velocity.

        A point is loaded when its normal impulse exceeds ``_LOADED_TOLERANCES`` solver
        tolerances.
        """
        per_point = impulses.reshape(-1, 3)
        self.point_forces_N = per_point[:, _XZ] / dt_s
        loaded = per_point[:, 2] > _LOADED_TOLERANCES * self.settings.tolerance_Ns
        sliding = (
            np.abs(self.point_velocities_mps[self._tangent_rows]) > self.settings.slip_speed_mps
        )
        # OPEN, STICK, SLIP = 0, 1, 2 (ContactStatus), without per-element enum lookups.
        self.point_status = (loaded * (_STICK + sliding)).astype(np.int8)


class CompiledCoulombContacts:
    """:class:`CoulombContacts` with its step in C++ (``bipedctl.compiled``): same attributes.

    The same Pinocchio calls in the same order on the same model (serialised to the
    compiled core), so the two agree to rounding (tests/test_compiled.py).

    Args:
        model: The Pinocchio model.
        points: Contact points (joint and placement of each).
        settings: Friction coefficient and solver settings.
        core: The compiled core module (:func:`bipedctl.compiled.core`).

    Raises:
        ConfigurationError: A friction coefficient that is not a finite number >= 0.
    """

    def __init__(
        self,
        model: pin.Model,
        points: Sequence[ContactPoint],
        settings: FrictionalSettings | None,
        core: ModuleType,
    ) -> None:
        """Hand the model, the points and the settings to the compiled stepper."""
        self.settings = _checked(settings)
        self.model = model
        self.points = tuple(points)
        self._groups = _point_groups(self.points)
        settings = self.settings
        self._stepper = core.CoulombStepper(
            model.saveToString(), [point.joint_id for point in self.points],
            np.array([point.placement.translation for point in self.points]),
            settings.friction_coefficient, settings.tolerance_Ns, settings.max_iterations,
            settings.damping, settings.slip_speed_mps, _LOADED_TOLERANCES,
        )  # fmt: skip
        self.point_forces_N = np.zeros((len(self.points), 2))
        self.point_status = np.zeros(len(self.points), dtype=np.int8)

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q⁺, v⁺) after one time step of dt_s with the generalized force τ held."""
        stepper = self._stepper
        q_next, v_next = stepper.step(q, v, tau, dt_s)
        self.point_forces_N = stepper.point_forces
        self.point_status = stepper.point_status
        return q_next, v_next

    def report(
        self, foot_of_point: np.ndarray, sole_of_group: np.ndarray, landmark_frames: Sequence[int]
    ) -> None:
        """Let :meth:`step_and_report` sum the feet's forces and moments and find the landmarks."""
        self._stepper.report(foot_of_point, sole_of_group, list(landmark_frames))

    def step_and_report(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, ...]:
        """:meth:`step` and what the plant reports of it, in one call.

        Returns:
            (q⁺, v⁺, point forces, statuses, foot forces, foot moments, landmarks at q⁺),
            as :meth:`report` set them up.
        """
        result: tuple[np.ndarray, ...] = self._stepper.step_and_report(q, v, tau, dt_s)
        self.point_forces_N, self.point_status = result[2], result[3]
        return result

    def moments_about_joints_Nm(self) -> np.ndarray:
        """:meth:`CoulombContacts.moments_about_joints_Nm` of the last step [N·m]."""
        moments: np.ndarray = self._stepper.group_moments
        return moments

    @property
    def point_groups(self) -> list[tuple[int, slice]]:
        """(joint id, rows) of the points each joint carries."""
        return list(self._groups)

    @property
    def stepper(self) -> Any:
        """The compiled core's ``CoulombStepper`` (a quiet stretch steps it directly)."""
        return self._stepper

    @property
    def impulses_Ns(self) -> np.ndarray:
        """The last step's impulses (x, y, z per point) [N·s]: the next step's warm start."""
        impulses: np.ndarray = self._stepper.impulses
        return impulses

    @impulses_Ns.setter
    def impulses_Ns(self, value: np.ndarray) -> None:
        self._stepper.impulses = value

    @property
    def heights_m(self) -> np.ndarray:
        """Each point's height at the last step's start [m]."""
        heights: np.ndarray = self._stepper.heights
        return heights

    @property
    def point_velocities_mps(self) -> np.ndarray:
        """J v⁺ of the last step, x, y, z per point [m/s]."""
        velocities: np.ndarray = self._stepper.point_velocities
        return velocities

    @property
    def free_velocity(self) -> np.ndarray:
        """v* of the last step."""
        velocity: np.ndarray = self._stepper.free_velocity
        return velocity

    @property
    def iterations(self) -> int:
        """The solver's iterations in the last step."""
        return int(self._stepper.iterations)

    @property
    def converged(self) -> bool:
        """Whether the last step's solve reached the tolerance."""
        return bool(self._stepper.converged)

    @property
    def steps(self) -> int:
        """Steps solved."""
        return int(self._stepper.steps)

    @steps.setter
    def steps(self, value: int) -> None:
        self._stepper.steps = value

    @property
    def unconverged_steps(self) -> int:
        """Steps that hit the iteration limit first."""
        return int(self._stepper.unconverged_steps)

    @unconverged_steps.setter
    def unconverged_steps(self, value: int) -> None:
        self._stepper.unconverged_steps = value

    @property
    def worst_residual(self) -> float:
        """The largest residual of the unconverged steps."""
        return float(self._stepper.worst_residual)

    @worst_residual.setter
    def worst_residual(self, value: float) -> None:
        self._stepper.worst_residual = value


def _checked(settings: FrictionalSettings | None) -> FrictionalSettings:
    """The settings (default ones for None), with a friction coefficient that is one.

    Raises:
        ConfigurationError: μ is not a finite number >= 0.
    """
    settings = settings or FrictionalSettings()
    mu = settings.friction_coefficient
    if not (np.isfinite(mu) and mu >= 0):
        raise ConfigurationError(
            f"friction coefficient {mu} is not a number >= 0",
            "set plant.friction_coefficient to e.g. 0.7 (rubber on concrete ~0.6-0.9)",
        )
    return settings


def _point_groups(points: Sequence[ContactPoint]) -> list[tuple[int, slice]]:
    """(joint, rows) of the points each joint carries.

    Raises:
        ConfigurationError: One joint's points are not listed together.
    """
    joints = [point.joint_id for point in points]
    groups = []
    for joint in dict.fromkeys(joints):
        rows = [k for k, j in enumerate(joints) if j == joint]
        if rows != list(range(rows[0], rows[-1] + 1)):
            raise ConfigurationError("contact points of one joint must be listed together")
        groups.append((joint, slice(rows[0], rows[-1] + 1)))
    return groups


@register_plant("frictional")
class FrictionalPlant(Plant):
    """The robot on a real floor: :class:`CoulombContacts` at every contact point.

    After each :meth:`step`, :attr:`point_forces_N` is λ/dt (the mean force over
    the step) and :attr:`point_status` each point's state; :attr:`contacts` has the
    solver's details.

    Args:
        robot: The plant robot (true parameters).
        settings: Friction coefficient and solver settings.

    Raises:
        ConfigurationError: A friction coefficient that is not a finite number >= 0.
    """

    def __init__(
        self,
        robot: Robot,
        settings: FrictionalSettings | None = None,
        core: ModuleType | None = None,
    ) -> None:
        """Contact points of ``robot`` on the ground z = 0; with ``core``, its compiled step."""
        super().__init__(robot, core)
        self.contacts: CoulombContacts | CompiledCoulombContacts = (
            CoulombContacts(self.model, self.points, settings) if core is None
            else CompiledCoulombContacts(self.model, self.points, settings, core)
        )  # fmt: skip
        self.settings = self.contacts.settings
        #: Sums the point groups carried by each foot body's ankle into that foot's moment.
        ankles = [robot.leg(side).ankle_joint_id for side in SIDES]
        self._sole_of_group = np.array(
            [[float(joint == ankle) for joint, _ in self.contacts.point_groups] for ankle in ankles]
        )
        #: The compiled step's foot forces and moments (None on the Python path).
        self._reported: tuple[np.ndarray, np.ndarray] | None = None
        if isinstance(self.contacts, CompiledCoulombContacts):
            self.contacts.report(self._foot_of_point, self._sole_of_group, self._landmark_frames)

    @classmethod
    def settings_from(cls, options: PlantOptions) -> FrictionalSettings:
        """μ from ``[plant]``, the solver's settings from ``[plant.settings]``."""
        return plant_settings(
            FrictionalSettings, options, friction_coefficient=options.friction_coefficient
        )

    @classmethod
    def build(cls, robot: Robot, options: PlantOptions) -> FrictionalPlant:
        """The frictional plant of ``robot`` with the scenario's μ and solver settings."""
        return cls(robot, cls.settings_from(options))

    def with_robot(self, robot: Robot) -> FrictionalPlant:
        """The same contact model on a changed robot, warm-started from this one."""
        plant = FrictionalPlant(robot, self.settings, self.core)
        old, new = self.contacts, plant.contacts
        new.impulses_Ns = old.impulses_Ns.copy()
        new.steps, new.unconverged_steps = old.steps, old.unconverged_steps
        new.worst_residual = old.worst_residual
        return plant

    def with_core(self, core: ModuleType) -> FrictionalPlant:
        """This plant, not yet stepped, with its time step and landmarks compiled."""
        return type(self)(self.robot, self.settings, core)

    def solver_record(self) -> SolverRecord:
        """The contact solver's steps, unconverged steps, worst residual and tolerance."""
        contacts = self.contacts
        return SolverRecord(contacts.steps, contacts.unconverged_steps, contacts.worst_residual,
                            contacts.settings.tolerance_Ns)  # fmt: skip

    # -- the phase machine's view: contacts are not its to decide ---------------------

    def hold(self, q: np.ndarray, sides: Iterable[str]) -> None:
        """Nothing: a foot on the ground stays there as long as the contact model says."""

    def touch_down(
        self, q: np.ndarray, v: np.ndarray, sides: Iterable[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Nothing: the impact already happened inside :meth:`step` (zero impulses here)."""
        return v, np.zeros((2, 2))

    def lift(self, side: str) -> None:
        """Nothing: a foot leaves the ground when the contact model lets it."""

    def foot_moments_Nm(self) -> np.ndarray:
        """Ground moment on each foot about its ankle over the last step [N·m].

        A sole's points are on its ankle joint, whose origin is the ankle: the moment is
        Σ (r × f)_y = r_z f_x − r_x f_z over them; a point foot has none.
        """
        if self._reported is not None:
            return self._reported[1]
        return self._sole_of_group.dot(self.contacts.moments_about_joints_Nm())

    def foot_forces_N(self) -> np.ndarray:
        """Ground force on each foot of the last step, rows (left, right), (x, z) [N]."""
        if self._reported is not None:
            return self._reported[0]
        return super().foot_forces_N()

    @property
    def compiled_stepper(self) -> Any | None:
        """The compiled core's contact step (``core.CoulombStepper``); None on the Python path."""
        if isinstance(self.contacts, CompiledCoulombContacts):
            return self.contacts.stepper
        return None

    def stepped_in_core(self, q: np.ndarray) -> None:
        """The compiled stepper made the last steps itself (a quiet stretch) and ended at q.

        Its last step's point forces and statuses, the feet's forces and moments and the
        landmarks at q become this plant's, as :meth:`step` would have left them.
        """
        contacts = self.contacts
        assert isinstance(contacts, CompiledCoulombContacts)
        stepper = contacts.stepper
        self.point_forces_N = contacts.point_forces_N = stepper.point_forces
        self.point_status = contacts.point_status = stepper.point_status
        self._reported = (stepper.foot_forces, stepper.foot_moments)
        self.remember_landmarks(q, stepper.landmarks)

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One time step of the contact model; forces and status of it in the point arrays."""
        if isinstance(self.contacts, CompiledCoulombContacts):  # one call reports it all
            q_next, v_next, self.point_forces_N, self.point_status, forces, moments, landmarks = (
                self.contacts.step_and_report(q, v, tau, dt_s)
            )
            self._reported = (forces, moments)
            self.remember_landmarks(q_next, landmarks)
            return q_next, v_next
        q_next, v_next = self.contacts.step(q, v, tau, dt_s)
        self.point_forces_N = self.contacts.point_forces_N
        self.point_status = self.contacts.point_status
        return q_next, v_next
