r"""The ideal plant: bilateral feet, constrained forward dynamics and a plastic impact.

The paper's assumption, exact: a foot the phase machine puts down is held where
it landed. A point foot is held in x and z; a foot body (``robot.with_feet()``)
is held flat, in x, z and pitch. With the stacked contact Jacobian J of the held
feet (those rows of their frames),

.. math::

    M \ddot q + n = τ + J^T λ, \qquad
    J \ddot q + \dot J \dot q = -K_p (p - p^*) - K_d \dot p,

the second equation being Baumgarte's stabilisation of the position-level
constraint p = p*. Every generalized force, including external torques on a
link, is part of τ, so it enters inside the constraint solve. Pinocchio solves
the system (``constraintDynamics``); λ is the ground wrench on each held foot in
world axes. The plastic impact of the feet that touch down solves

.. math:: M (v^+ - v^-) = J^T Λ, \qquad J v^+ = 0,

so v⁺ is the M-weighted projection of v⁻ onto the constraint and Λ [N·s] the
foot impulses. The ground may pull: nothing here keeps λ_z ≥ 0 or |λ_x| ≤ μ λ_z,
which is why every run reports its forces. Held sets are {left}, {right},
{left, right} and the empty set (flight: no foot held).

Integration: classical RK4 with τ and the held set fixed over the step.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import pinocchio as pin

from bipedctl.errors import ConfigurationError
from bipedctl.model import SIDES, Robot, check_side
from bipedctl.plant.interface import ContactStatus, Plant, PlantOptions, no_settings
from bipedctl.plant.registry import register_plant

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Proximal damping of the constraint solve. Planar models need μ > 0 (the y rows
#: of a 3-D contact Jacobian are zero); with 10 iterations the solution is exact
#: to ~1e-13 (measured against a hand-written KKT solve).
_PROXIMAL = pin.ProximalSettings(1e-14, 1e-10, 10)
_SIDE_INDEX = {side: i for i, side in enumerate(SIDES)}
#: Rows of a held foot's constraint in Pinocchio's (linear, angular) order, LWA axes:
#: a point foot is CONTACT_3D (x, z of 3 rows), a foot body CONTACT_6D (x, z, pitch of 6).
_ROWS = {3: (0, 2), 6: (0, 2, 4)}


@dataclass(frozen=True)
class BaumgarteGains:
    """Baumgarte stabilisation gains of the contact constraints.

    Attributes:
        kp_per_s2: Position gain [1/s²].
        kd_per_s: Velocity gain [1/s].
    """

    kp_per_s2: float = 400.0
    kd_per_s: float = 40.0


@register_plant("ideal")
class IdealPlant(Plant):
    """Bilateral contacts held by the phase machine, integrated by RK4.

    The instance keeps Pinocchio workspaces; use one per simulated plant. Its
    settings are ``plant.baumgarte_kp_per_s2`` and ``plant.baumgarte_kd_per_s``; it
    takes no ``[plant.settings]``.

    Args:
        robot: The plant robot (true parameters).
        baumgarte: Stabilisation gains.
        core: The compiled core: the RK4 step in C++ (the same Pinocchio calls), or
            None for the Python reference.
    """

    holds_feet = True

    def __init__(
        self,
        robot: Robot,
        baumgarte: BaumgarteGains | None = None,
        core: ModuleType | None = None,
    ) -> None:
        """Create workspaces for ``robot``; no foot is held until :meth:`hold`."""
        super().__init__(robot, core)
        self._stepper = None if core is None else core.IdealStepper(
            self.model.saveToString(), _PROXIMAL.absolute_accuracy, _PROXIMAL.relative_accuracy,
            _PROXIMAL.mu, _PROXIMAL.max_iter,
        )  # fmt: skip
        self.baumgarte = baumgarte or BaumgarteGains()
        self._data = self.model.createData()
        #: The frame each foot is held by: the foot frame, or the sole frame of a foot body.
        self._held_frames = {
            side: robot.leg(side).sole_frame_id or robot.leg(side).foot_frame_id for side in SIDES
        }
        self._held: tuple[str, ...] = ()
        self._anchors: dict[str, pin.SE3] = {}
        self._models = pin.StdVec_RigidConstraintModel()
        self._datas = pin.StdVec_RigidConstraintData()
        #: Point forces (flattened (x, z) per point) = this map · data.lambda_c.
        self._force_map = np.zeros((2 * len(self.points), 0))
        self._moment_map = np.zeros((2, 0))
        self._weights: dict[float, tuple[np.ndarray, ...]] = {}

    @classmethod
    def settings_from(cls, options: PlantOptions) -> BaumgarteGains:
        """The Baumgarte gains of the scenario's ``[plant]`` table."""
        no_settings("ideal", options)
        return BaumgarteGains(options.baumgarte_kp_per_s2, options.baumgarte_kd_per_s)

    @classmethod
    def build(cls, robot: Robot, options: PlantOptions) -> IdealPlant:
        """The ideal plant of ``robot`` with the scenario's Baumgarte gains."""
        return cls(robot, cls.settings_from(options))

    # -- held feet -----------------------------------------------------------------

    def hold(self, q: np.ndarray, sides: Iterable[str]) -> None:
        """Hold the feet on ``sides`` where they are in configuration q (the others are free)."""
        sides = tuple(sides)
        for side in sides:
            check_side(side)
        pin.framesForwardKinematics(self.model, self._kin_data, q)
        anchors = {}
        for side in sides:
            anchor = pin.SE3(self._kin_data.oMf[self._held_frames[side]])
            if not self.robot.leg(side).has_sole:  # a point: hold its position only
                anchor = pin.SE3(np.eye(3), anchor.translation)
            anchors[side] = anchor
        self._build(anchors)

    def with_robot(self, robot: Robot) -> IdealPlant:
        """The same plant with a new robot (a payload was added), holding the same feet."""
        plant = IdealPlant(robot, self.baumgarte, self.core)
        plant._build(dict(self._anchors))
        return plant

    def with_core(self, core: ModuleType) -> IdealPlant:
        """This plant, holding the same feet, with its RK4 step and landmarks compiled."""
        plant = type(self)(self.robot, self.baumgarte, core)
        plant._build(dict(self._anchors))
        return plant

    def lift(self, side: str) -> None:
        """Release the foot on ``side``; the other held feet stay at their anchors."""
        check_side(side)
        self._build({s: a for s, a in self._anchors.items() if s != side})

    def _build(self, anchors: dict[str, pin.SE3]) -> None:
        """Constraint models for the feet held at ``anchors`` (the sole or foot frame's pose)."""
        sides = tuple(side for side in SIDES if side in anchors)
        models = pin.StdVec_RigidConstraintModel()
        datas = pin.StdVec_RigidConstraintData()
        gains = pin.BaumgarteCorrectorParameters(self.baumgarte.kp_per_s2, self.baumgarte.kd_per_s)
        columns, moment_columns = [], []
        for side in sides:
            frame = self.model.frames[self._held_frames[side]]
            flat = self.robot.leg(side).has_sole
            kind = pin.ContactType.CONTACT_6D if flat else pin.ContactType.CONTACT_3D
            constraint = pin.RigidConstraintModel(
                kind, self.model, frame.parentJoint, frame.placement, 0, anchors[side], _LWA
            )
            constraint.setBaumgarteCorrectorParameters(gains)
            models.append(constraint)
            datas.append(constraint.createData())
            columns.append(self._point_split(side, anchors[side].rotation, flat))
            moments = np.zeros((2, 6 if flat else 3))
            if flat:  # m_y of the sole frame's wrench, about the ankle
                moments[SIDES.index(side), 4] = 1.0
            moment_columns.append(moments)
        self._models, self._datas, self._held, self._anchors = models, datas, sides, anchors
        self._force_map = np.hstack(columns) if columns else np.zeros((2 * len(self.points), 0))
        self._moment_map = np.hstack(moment_columns) if columns else np.zeros((2, 0))
        if sides:
            pin.initConstraintDynamics(self.model, self._data, models, datas)
        if self._stepper is not None:
            frames = [self.model.frames[self._held_frames[side]] for side in sides]
            self._stepper.hold(
                [self.robot.leg(side).has_sole for side in sides],
                [frame.parentJoint for frame in frames],
                [frame.placement.homogeneous for frame in frames],
                [anchors[side].homogeneous for side in sides],
                self.baumgarte.kp_per_s2, self.baumgarte.kd_per_s,
                self._force_map, self._moment_map,
            )  # fmt: skip
        self.point_status = np.array(
            [ContactStatus.STICK if p.side in sides else ContactStatus.OPEN for p in self.points],
            dtype=np.int8,
        )

    def _point_split(self, side: str, rotation: np.ndarray, flat: bool) -> np.ndarray:
        """Columns mapping one held foot's λ to its points' (x, z) forces.

        A point foot's force is λ's x and z. A foot body's wrench (f_x, f_z, m_y
        about the sole frame origin, world axes) is shared by heel and toe: the
        normal forces from f_z = f_h + f_t and m_y = Σ (z_i f_x,i − x_i f_z,i) (the
        points relative to that origin), the tangential force in halves (a foot
        held flat does not fix that split).
        """
        columns = np.zeros((2 * len(self.points), 6 if flat else 3))
        indices = [i for i, p in enumerate(self.points) if p.side == side]
        if not flat:
            (i,) = indices
            columns[2 * i, 0] = columns[2 * i + 1, 2] = 1.0
            return columns
        sole = self.model.frames[self._held_frames[side]].placement
        heel, toe = (rotation @ (sole.actInv(self.points[i].placement.translation))
                     for i in indices)  # fmt: skip
        # f_h + f_t = f_z and x_h f_h + x_t f_t = z f_x − m_y (heel and toe share z).
        split = np.linalg.inv(np.array([[1.0, 1.0], [heel[0], toe[0]]]))
        normals = split @ np.array([[0.0, 1.0, 0.0], [heel[2], 0.0, -1.0]])  # of (f_x, f_z, m_y)
        for k, i in enumerate(indices):
            columns[2 * i, 0] = 0.5
            columns[2 * i + 1, list(_ROWS[6])] = normals[k]
        return columns

    # -- dynamics --------------------------------------------------------------------

    def forward(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations q̈ with the held feet; point forces in :attr:`point_forces_N`.

        Args:
            q: Generalized configuration.
            v: Generalized velocity.
            tau: Generalized force of actuators and external loads [N, N·m].

        Returns:
            q̈ [m/s², rad/s²].
        """
        ddq = self._acceleration(q, v, tau)
        if self._held:
            self.point_forces_N = self._force_map.dot(self._data.lambda_c).reshape(-1, 2)
        else:
            self.point_forces_N = np.zeros((len(self.points), 2))
        return ddq

    def foot_moments_Nm(self) -> np.ndarray:
        """Ground moment on each held foot body about its ankle: its wrench's m_y [N·m]."""
        moments = np.zeros(2)
        if self._held:
            moments[:] = (self._moment_map.dot(self._data.lambda_c) if self._stepper is None
                          else self._stepper.foot_moments)  # fmt: skip
        return moments

    def _acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if not self._held:
            return pin.aba(self.model, self._data, q, v, tau)
        return pin.constraintDynamics(
            self.model, self._data, q, v, tau, self._models, self._datas, _PROXIMAL
        )

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""One classical RK4 step of (q̇, v̇) = (v, q̈) with τ and the held feet fixed.

        The planar root has plain coordinates, so q integrates as q + v·dt. With the
        stage accelerations a₁…a₄ as the rows of A, RK4's update written out for
        q̇ = v (its q⁺ = q + dt/6 (v + 2v₂ + 2v₃ + v₄), v_i = v + c_i dt a_{i−1}) is

        .. math:: v^+ = v + \tfrac{dt}{6} [1, 2, 2, 1]\, A, \qquad
                  q^+ = q + dt\, v + \tfrac{dt^2}{6} [1, 1, 1, 0]\, A .

        After the step :attr:`point_forces_N` holds the forces at the step's start.
        """
        if self._stepper is not None:
            q_next, v_next = self._stepper.step(q, v, tau, dt_s)
            self.point_forces_N = self._stepper.point_forces
            return q_next, v_next
        half, full, v_weights, q_weights = self._rk4_weights(dt_s)
        acceleration = self._acceleration
        a1 = self.forward(q, v, tau)
        v2 = v + half * a1
        a2 = acceleration(q + half * v, v2, tau)
        v3 = v + half * a2
        a3 = acceleration(q + half * v2, v3, tau)
        a4 = acceleration(q + full * v3, v + full * a3, tau)
        stages = np.array((a1, a2, a3, a4))
        return q + full * v + q_weights.dot(stages), v + v_weights.dot(stages)

    def _rk4_weights(self, dt_s: float) -> tuple[np.ndarray, ...]:
        """dt/2 and dt as 0-d arrays and the update weights, kept per step size.

        Kept for the few step sizes a run repeats (the control period's), not for
        every bisection step (docs/simulation.md, Speed).
        """
        weights = self._weights.get(dt_s)
        if weights is None:
            weights = (
                np.array(0.5 * dt_s),
                np.array(dt_s),
                dt_s / 6.0 * np.array([1.0, 2.0, 2.0, 1.0]),
                dt_s**2 / 6.0 * np.array([1.0, 1.0, 1.0, 0.0]),
            )
            if len(self._weights) < 4:
                self._weights[dt_s] = weights
        return weights

    def impact(
        self, q: np.ndarray, v_minus: np.ndarray, sides: Iterable[str] = SIDES
    ) -> tuple[np.ndarray, np.ndarray]:
        """Plastic impact with the feet on ``sides`` (default both: the double impact).

        Returns:
            (v⁺, impulses) with impulses [N·s] on each foot, rows (left, right),
            columns (x, z); a negative z impulse would pull the foot into the ground.
        """
        sides = tuple(sides)
        for side in sides:
            check_side(side)
        if not sides:
            raise ConfigurationError("impact needs at least one foot", "pass sides=('left',...)")
        jac = self.contact_jacobian(q, sides)
        v_plus = pin.impulseDynamics(self.model, self._kin_data, q, v_minus, jac, 0.0, 0.0)
        impulses = np.zeros((2, 2))
        stacked = np.asarray(self._kin_data.impulse_c)
        start = 0
        for side in sides:
            rows = 3 if self.robot.leg(side).has_sole else 2
            impulses[_SIDE_INDEX[side]] = stacked[start : start + 2]
            start += rows
        return np.asarray(v_plus).copy(), impulses

    def touch_down(
        self, q: np.ndarray, v: np.ndarray, sides: Iterable[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Plastic impact of the feet on ``sides``, which are then held where they are."""
        sides = tuple(sides)
        v_plus, impulses = self.impact(q, v, sides)
        self.hold(q, sides)
        return v_plus, impulses

    # -- kinematics ------------------------------------------------------------------

    def contact_jacobian(self, q: np.ndarray, sides: Iterable[str]) -> np.ndarray:
        """Stacked contact rows of the feet on ``sides``, world axes.

        x, z for a point foot; x, z, pitch of the sole frame for a foot body.
        """
        pin.computeJointJacobians(self.model, self._kin_data, q)
        pin.updateFramePlacements(self.model, self._kin_data)
        rows = []
        for side in sides:
            rows_of = _ROWS[6] if self.robot.leg(side).has_sole else _ROWS[3]
            jac = pin.getFrameJacobian(self.model, self._kin_data, self._held_frames[side], _LWA)
            rows.append(jac[list(rows_of)])
        return np.vstack(rows)
