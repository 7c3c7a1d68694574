r"""Hybrid plant dynamics: contact-constrained forward dynamics and the impact map.

Each foot in contact is a bilateral point constraint in x and z, anchored where it
touched down. With the stacked contact Jacobian J (x–z rows of each foot),

.. math::

    M \ddot q + n = τ + J^T λ, \qquad
    J \ddot q + \dot J \dot q = -K_p (p - p^*) - K_d \dot p,

the second equation being Baumgarte's stabilisation of the position-level
constraint p = p*. Every generalized force, including external torques on a
link, is part of τ, so it enters inside the constraint solve. Pinocchio solves
the system (``constraintDynamics``); λ is the ground force on each foot in world
axes. The plastic double impact solves

.. math:: M (v^+ - v^-) = J^T Λ, \qquad J v^+ = 0,

so v⁺ is the M-weighted projection of v⁻ onto the constraint and Λ [N·s] the
foot impulses. Contact sets are {left}, {right} and {left, right}; the empty set
(flight) is allowed for falls.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bipedctl.errors import ConfigurationError
from bipedctl.robot import SIDES, Robot, check_side

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_XZ = slice(0, 3, 2)  # the x and z rows (a view: fancy indexing costs ~2 µs per call)
#: Proximal damping of the constraint solve. Planar models need μ > 0 (the y rows
#: of a 3-D contact Jacobian are zero); with 10 iterations the solution is exact
#: to ~1e-13 (measured against a hand-written KKT solve).
_PROXIMAL = pin.ProximalSettings(1e-14, 1e-10, 10)
#: Default plant integration step [s]: one RK4 step per 1 kHz control sample; relative
#: energy drift 1.2e-6 over 0.5 s of passive fall (tests/test_dynamics.py).
DEFAULT_PLANT_DT_S = 1e-3
_SIDE_INDEX = {side: i for i, side in enumerate(SIDES)}
_LANDMARK_XZ = np.array([0, 2, 3, 5, 6, 8])  # x, z of three stacked 3-D points


@dataclass(frozen=True)
class Contact:
    """A foot held at a ground point.

    Attributes:
        side: "left" or "right".
        anchor_m: World position the foot is held at [m] (its touchdown point).
    """

    side: str
    anchor_m: tuple[float, float, float]


@dataclass(frozen=True)
class BaumgarteGains:
    """Baumgarte stabilisation gains of the contact constraints.

    Attributes:
        kp_per_s2: Position gain [1/s²].
        kd_per_s: Velocity gain [1/s].
    """

    kp_per_s2: float = 400.0
    kd_per_s: float = 40.0


class PlantDynamics:
    """Constrained forward dynamics, impact map and integration of one Robot.

    The instance keeps Pinocchio workspaces; use one per simulated plant.

    Args:
        robot: The plant robot (true parameters).
        baumgarte: Stabilisation gains.
    """

    def __init__(self, robot: Robot, baumgarte: BaumgarteGains | None = None) -> None:
        """Create workspaces for ``robot``."""
        self.robot = robot
        self.model = robot.model
        self.baumgarte = baumgarte or BaumgarteGains()
        self._data = self.model.createData()
        self._kin_data = self.model.createData()
        self._foot_ids = {side: robot.leg(side).foot_frame_id for side in SIDES}
        self._foot_frames = [self._foot_ids[side] for side in SIDES]
        # The hip joint's own JOINT frame (identity placement): its placement is oMi of
        # the hip, read through updateFramePlacement, cheaper than data.oMi[...].
        self._hip_frame = self.model.getFrameId(self.model.names[robot.leg("left").hip_joint_id])
        self._landmark_frames = (*self._foot_frames, self._hip_frame)
        self._contacts: tuple[Contact, ...] | None = None
        self._models = pin.StdVec_RigidConstraintModel()
        self._datas = pin.StdVec_RigidConstraintData()
        self._forces = np.zeros(4)
        #: Scatter of data.lambda_c (x, y, z per contact, in the contacts' order) into
        #: the (left x, left z, right x, right z) forces: one product per forward().
        self._force_map = np.zeros((4, 0))
        self._weights: dict[float, tuple[np.ndarray, ...]] = {}

    # -- contact sets ------------------------------------------------------------

    def contact_at(self, q: np.ndarray, sides: Iterable[str]) -> tuple[Contact, ...]:
        """Contacts anchoring the feet on ``sides`` where they are in configuration q."""
        pin.framesForwardKinematics(self.model, self._kin_data, q)
        contacts = []
        for side in sides:
            check_side(side)
            anchor = self._kin_data.oMf[self._foot_ids[side]].translation
            contacts.append(Contact(side, (float(anchor[0]), float(anchor[1]), float(anchor[2]))))
        return tuple(sorted(contacts, key=lambda c: _SIDE_INDEX[c.side]))

    def _use(self, contacts: tuple[Contact, ...]) -> None:
        if contacts == self._contacts:
            self._contacts = contacts
            return
        models = pin.StdVec_RigidConstraintModel()
        datas = pin.StdVec_RigidConstraintData()
        gains = pin.BaumgarteCorrectorParameters(self.baumgarte.kp_per_s2, self.baumgarte.kd_per_s)
        for contact in contacts:
            frame = self.model.frames[self._foot_ids[contact.side]]
            constraint = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D,
                self.model,
                frame.parentJoint,
                frame.placement,
                0,
                pin.SE3(np.eye(3), np.asarray(contact.anchor_m, dtype=float)),
                _LWA,
            )
            constraint.setBaumgarteCorrectorParameters(gains)
            models.append(constraint)
            datas.append(constraint.createData())
        self._models, self._datas, self._contacts = models, datas, contacts
        self._force_map = np.zeros((4, 3 * len(contacts)))
        for k, contact in enumerate(contacts):
            row = 2 * _SIDE_INDEX[contact.side]
            self._force_map[row, 3 * k] = self._force_map[row + 1, 3 * k + 2] = 1.0
        if contacts:
            pin.initConstraintDynamics(self.model, self._data, models, datas)

    # -- dynamics ----------------------------------------------------------------

    def forward(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, contacts: tuple[Contact, ...]
    ) -> np.ndarray:
        """Accelerations q̈ with the ``contacts`` held; forces in :attr:`contact_forces_N`.

        Args:
            q: Generalized configuration.
            v: Generalized velocity.
            tau: Generalized force of actuators and external loads [N, N·m].
            contacts: Feet held on the ground (may be empty: free fall).

        Returns:
            q̈ [m/s², rad/s²].
        """
        ddq = self._acceleration(q, v, tau, contacts)
        # Flat (left x, left z, right x, right z); contact_forces_N shapes it.
        self._forces = self._force_map.dot(self._data.lambda_c) if contacts else np.zeros(4)
        return ddq

    def _acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, contacts: tuple[Contact, ...]
    ) -> np.ndarray:
        if contacts is not self._contacts:
            self._use(contacts)
        if not contacts:
            return pin.aba(self.model, self._data, q, v, tau)
        return pin.constraintDynamics(
            self.model, self._data, q, v, tau, self._models, self._datas, _PROXIMAL
        )

    @property
    def contact_forces_N(self) -> np.ndarray:
        """Ground force on each foot of the last :meth:`forward`, rows (left, right), (x, z) [N]."""
        return self._forces.reshape(2, 2).copy()

    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt_s: float,
        contacts: tuple[Contact, ...],
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""One classical RK4 step of (q̇, v̇) = (v, q̈) with τ held and contacts fixed.

        The planar root has plain coordinates, so q integrates as q + v·dt. With the
        stage accelerations a₁…a₄ as the rows of A, RK4's update written out for
        q̇ = v (its q⁺ = q + dt/6 (v + 2v₂ + 2v₃ + v₄), v_i = v + c_i dt a_{i−1}) is

        .. math:: v^+ = v + \tfrac{dt}{6} [1, 2, 2, 1]\, A, \qquad
                  q^+ = q + dt\, v + \tfrac{dt^2}{6} [1, 1, 1, 0]\, A .

        After the step :attr:`contact_forces_N` holds the forces at the step's start.
        """
        half, full, v_weights, q_weights = self._rk4_weights(dt_s)
        acceleration = self._acceleration
        a1 = self.forward(q, v, tau, contacts)
        v2 = v + half * a1
        a2 = acceleration(q + half * v, v2, tau, contacts)
        v3 = v + half * a2
        a3 = acceleration(q + half * v2, v3, tau, contacts)
        a4 = acceleration(q + full * v3, v + full * a3, tau, contacts)
        stages = np.array((a1, a2, a3, a4))
        return q + full * v + q_weights.dot(stages), v + v_weights.dot(stages)

    def _rk4_weights(self, dt_s: float) -> tuple[np.ndarray, ...]:
        """dt/2 and dt as 0-d arrays and the update weights, kept per step size.

        NumPy 2 multiplies an array by a Python float 40 % slower than by a 0-d
        array (the float goes through scalar promotion on every call). Kept for the
        few step sizes a run repeats (the control period's), not for every
        bisection step.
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
        stacked = np.asarray(self._kin_data.impulse_c).reshape(len(sides), 2)
        for side, impulse in zip(sides, stacked, strict=True):
            impulses[_SIDE_INDEX[side]] = impulse
        return np.asarray(v_plus).copy(), impulses

    # -- kinematics and energy ---------------------------------------------------

    def contact_jacobian(self, q: np.ndarray, sides: Iterable[str]) -> np.ndarray:
        """Stacked x–z rows of the foot Jacobians (world axes), 2·len(sides) × nv."""
        pin.computeJointJacobians(self.model, self._kin_data, q)
        pin.updateFramePlacements(self.model, self._kin_data)
        rows = [
            pin.getFrameJacobian(self.model, self._kin_data, self._foot_ids[s], _LWA)[_XZ]
            for s in sides
        ]
        return np.vstack(rows)

    def foot_state(self, q: np.ndarray, v: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
        """World (x, z) position [m] and velocity [m/s] of the foot on ``side``."""
        pin.forwardKinematics(self.model, self._kin_data, q, v)
        frame = self._foot_ids[side]
        position = pin.updateFramePlacement(self.model, self._kin_data, frame).translation
        velocity = pin.getFrameVelocity(self.model, self._kin_data, frame, _LWA).linear
        return position[_XZ].copy(), velocity[_XZ].copy()

    def foot_height_m(self, q: np.ndarray, side: str) -> float:
        """World z of the foot on ``side`` [m] (the touchdown guard's cheap path)."""
        pin.forwardKinematics(self.model, self._kin_data, q)
        frame = self._foot_ids[side]
        return float(pin.updateFramePlacement(self.model, self._kin_data, frame).translation[2])

    def landmarks_m(self, q: np.ndarray) -> np.ndarray:
        """World (x, z) of the left foot, the right foot and the hip point, rows in that order [m].

        One kinematics pass: the simulator's touchdown guard and its log share it.
        The hip point is shared by both hip joints in the sagittal plane; it is the
        torso origin only for URDFs drawn that way (the seed robot, not Bolt).
        """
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

    def feet_positions_m(self, q: np.ndarray) -> np.ndarray:
        """World (x, z) of both feet, rows (left, right) [m]."""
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
