r"""Stance (paper) coordinates θ and the reduced dynamics D(θ) θ̈ + h(θ, θ̇) = Tθ.

Paper coordinates are the five absolute link angles rooted at the stance foot
(docs/errata.md §1): links 1 stance shank, 2 stance thigh, 3 torso,
4 swing thigh, 5 swing shank. With σ = (+1, +1, +1, −1, −1) the unit vector of
link i, pointing along the chain away from the stance foot, is

.. math:: e_i = (\sin θ_i,\; σ_i \cos θ_i) \quad \text{in } (x, z),

so θ1..θ3 are measured from the upward vertical, θ4, θ5 from the downward one,
and a positive angle puts the far end of the link ahead (+x). The torso's
direction is hip → torso COM. For a URDF whose links are not drawn along their
frame's z axis the constant offsets are read off the neutral configuration, so
the same code serves any planar biped with two-segment legs.

With the stance foot fixed, the generalized velocity is q̇ = Φ(q) θ̇ and
q̈ = Φ θ̈ + q̈₀, where q̈₀ (base rows only) cancels the stance foot's drift
acceleration J̇ q̇. Projecting the floating-base equations M q̈ + n = τ gives

.. math:: D = Φ^T M Φ, \qquad h = Φ^T (n + M q̈_0), \qquad T_θ = Φ^T τ .

D and h are evaluated on an equivalent model instead (same numbers, to ~1e-14 in
the tests, with a third of the work per sample): the **stance-rooted** model, a
fixed-base Pinocchio model of the same five bodies whose root is a hinge at the
stance foot, then hinges at the stance knee, the hip, the swing hip and the swing
knee, with frames aligned with the world at the neutral configuration. Its joint
angles are the differences of successive absolute pitches ψ_i = σ_i (θ_i − c_i),
so q_r = L (θ − c) with a constant L, and

.. math:: D = L^T M_r L, \qquad h = L^T n_r, \qquad J_θ = J_r L,

with no drift term (L is constant). Every body of the URDF is lumped, at the
neutral configuration, into the link whose hinge moves it; with foot bodies
(``robot.with_feet()``) the stance foot, at rest on the ground, is left out and the
swing foot, held level by its servo, is a point mass at the swing ankle.

The per-sample paths use ``ndarray.dot``: on these 5×7 operands ``@`` costs 70 %
more (its generalized-ufunc dispatch), and they run at every control sample.
"""

from __future__ import annotations

from types import ModuleType
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from bipedctl.errors import ConfigurationError
from bipedctl.model.robot import ROOT_PITCH, ROOT_X, ROOT_Z, Robot, check_side, other_side

#: Sign σ_i of the vertical component of e_i (link i's direction).
SIGMA = np.array([1.0, 1.0, 1.0, -1.0, -1.0])
#: Paper relabel matrix T_switch of eq. (12): θ after the legs swap roles.
T_SWITCH = np.array(
    [
        [0, 0, 0, 0, -1],
        [0, 0, 0, -1, 0],
        [0, 0, 1, 0, 0],
        [0, -1, 0, 0, 0],
        [-1, 0, 0, 0, 0],
    ],
    dtype=float,
)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_XZ = slice(0, 3, 2)  # x and z rows as a view (fancy indexing costs ~2 µs per call)


class ReducedState(NamedTuple):
    """Everything the reduced model gives at one (θ, θ̇) (a NamedTuple: built every sample).

    Attributes:
        D: Inertia matrix D(θ), 5×5 [kg·m²].
        h: Bias h(θ, θ̇) (Coriolis, centrifugal, gravity), 5 [N·m].
        swing_foot_position_m: Swing foot minus stance foot, world (x, z) [m].
        swing_foot_jacobian: ∂(swing foot position)/∂θ, 2×5 [m/rad].
        swing_foot_drift: J̇ θ̇, the swing-foot acceleration at θ̈ = 0, 2 [m/s²].
    """

    D: np.ndarray
    h: np.ndarray
    swing_foot_position_m: np.ndarray
    swing_foot_jacobian: np.ndarray
    swing_foot_drift: np.ndarray


class StanceCoordinates:
    """Paper coordinates rooted at the ``stance`` foot of ``robot``.

    Args:
        robot: The robot (its own Pinocchio model; nothing is shared).
        stance: "left" or "right", the leg whose foot roots the chain.
    """

    def __init__(self, robot: Robot, stance: str = "left") -> None:
        """Resolve indices and the constant parts of the maps for this stance."""
        check_side(stance)
        self.robot = robot
        self.stance = stance
        self.swing = other_side(stance)
        self._model = robot.model
        self._data = self._model.createData()
        st, sw = robot.leg(stance), robot.leg(self.swing)
        self._stance_foot = st.foot_frame_id
        #: v indices of (pitch, stance hip, stance knee, swing hip, swing knee).
        self._rot = np.array([ROOT_PITCH, st.hip_v, st.knee_v, sw.hip_v, sw.knee_v])
        self._base = np.array([ROOT_X, ROOT_Z])
        sh, sk, wh, wk = st.hip_axis_sign, st.knee_axis_sign, sw.hip_axis_sign, sw.knee_axis_sign
        # θ = A q_rot + c: absolute body pitches ψ are pitch + Σ(axis sign · joint angle)
        # along the chain; links 1..3 use +ψ, links 4, 5 use −ψ (they point down).
        self._A = np.array(
            [
                [1.0, sh, sk, 0.0, 0.0],
                [1.0, sh, 0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0, 0.0, 0.0],
                [-1.0, 0.0, 0.0, -wh, 0.0],
                [-1.0, 0.0, 0.0, -wh, -wk],
            ]
        )
        self._A_inv = np.linalg.inv(self._A)
        self._c = self._neutral_offsets()
        self._q_base_at_origin = robot.neutral_configuration()
        # The same maps on whole generalized vectors (nq = nv), so the hot paths are
        # single matrix products: θ = A_q q + c and q = q₀ + Φ_joints (θ − c).
        self._phi_joint_rows = np.zeros((self._model.nv, 5))
        self._phi_joint_rows[self._rot] = self._A_inv
        # A foot body (robot.with_feet) is held level: its ankle angle cancels the
        # shank's pitch, which is σ_i (θ_i − c_i) for the stance (i = 1) and swing (5) shank.
        for leg, i in ((st, 0), (sw, 4)):
            if leg.ankle_v is not None:
                self._phi_joint_rows[leg.ankle_v, i] = -SIGMA[i] / leg.ankle_axis_sign
        self._minus_phi_joint_rows = -self._phi_joint_rows
        self._q_at_zero_theta = self._q_base_at_origin - self._phi_joint_rows @ self._c
        self._A_q = np.zeros((5, self._model.nv))
        self._A_q[:, self._rot] = self._A
        self._selection = self._actuator_selection()
        # B = Φᵀ S: no actuator has a base-translation component, so only the
        # constant joint rows of Φ enter.
        self._actuation = self._phi_joint_rows.T @ self._selection
        self._rooted, self._rooted_swing_foot = _stance_rooted_model(robot, stance)
        self._rooted_data = self._rooted.createData()
        self._com_data = self._rooted.createData()
        #: Mass the chain moves (the stance foot body, at rest on the ground, excluded) [kg].
        self.moving_mass_kg = float(sum(inertia.mass for inertia in self._rooted.inertias))
        # q_r = L (θ − c): differences of successive absolute pitches ψ = σ (θ − c).
        self._to_rooted = (np.eye(5) - np.eye(5, k=-1)) @ np.diag(SIGMA)
        self._to_rooted_T = self._to_rooted.T.copy()
        self._rooted_offset = self._to_rooted @ self._c

    # -- state maps ---------------------------------------------------------------

    def from_generalized(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ, θ̇ of the generalized state (q, v): θ = A q_rot + c, θ̇ = A v_rot."""
        return self._A_q.dot(q) + self._c, self._A_q.dot(v)

    @property
    def generalized_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, c) of :meth:`from_generalized`: θ = A q + c, θ̇ = A v (A: 5 × nv)."""
        return self._A_q, self._c

    def to_generalized(
        self,
        theta: np.ndarray,
        dtheta: np.ndarray,
        stance_foot_position: np.ndarray | tuple[float, float] = (0.0, 0.0),
    ) -> tuple[np.ndarray, np.ndarray]:
        """Generalized (q, v) with the stance foot at ``stance_foot_position`` (x, z) [m], at rest.

        The base translation puts the stance foot at the given point and its
        velocity makes the stance foot's velocity zero.
        """
        theta, dtheta = self._check_state(theta, dtheta)
        q = self._configuration(theta)
        pin.framesForwardKinematics(self._model, self._data, q)
        foot = self._data.oMf[self._stance_foot].translation[_XZ]
        q[self._base] = np.asarray(stance_foot_position, dtype=float) - foot
        pin.computeJointJacobians(self._model, self._data, q)
        jac = pin.getFrameJacobian(self._model, self._data, self._stance_foot, _LWA)[_XZ]
        return q, self._phi(jac) @ dtheta

    def joint_configurations(self, theta: np.ndarray) -> np.ndarray:
        """Configurations q (N, nq) of N postures θ (N, 5), the base at the origin.

        The joint entries are those of :meth:`to_generalized`, which is linear in
        them: q = q₀ + Φ_joints (θ − c) row by row; the base translation that puts
        the stance foot at a point is not solved (use :meth:`to_generalized`).
        """
        theta = np.asarray(theta, dtype=float)
        if theta.ndim != 2 or theta.shape[1] != 5:
            raise ConfigurationError(
                f"θ must have shape (N, 5), got {theta.shape}",
                "pass one row of the five paper-coordinate angles per posture",
            )
        return theta @ self._phi_joint_rows.T + self._q_at_zero_theta

    # -- reduced dynamics ---------------------------------------------------------

    def dynamics(self, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """D(θ) and h(θ, θ̇) of D θ̈ + h = Tθ (stance foot pinned)."""
        state = self.evaluate(theta, dtheta)
        return state.D, state.h

    def swing_foot(
        self, theta: np.ndarray, dtheta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Swing-foot position relative to the stance foot [m], its θ-Jacobian and J̇θ̇."""
        state = self.evaluate(theta, dtheta)
        return state.swing_foot_position_m, state.swing_foot_jacobian, state.swing_foot_drift

    def evaluate(self, theta: np.ndarray, dtheta: np.ndarray) -> ReducedState:
        """D, h and the swing-foot kinematics at (θ, θ̇), from one pass of the stance-rooted model.

        D = Lᵀ M_r L and h = Lᵀ n_r at q_r = L (θ − c), v_r = L θ̇ (module docstring);
        the swing foot's position is relative to the stance foot (the rooted model's
        origin).
        """
        theta, dtheta = self._check_state(theta, dtheta)
        model, data, foot = self._rooted, self._rooted_data, self._rooted_swing_foot
        to_rooted = self._to_rooted
        q = to_rooted.dot(theta) - self._rooted_offset
        pin.computeAllTerms(model, data, q, to_rooted.dot(dtheta))  # M, nle, J, drift at q̈ = 0
        jac = pin.getFrameJacobian(model, data, foot, _LWA)[_XZ]
        return ReducedState(
            D=self._to_rooted_T.dot(data.M.dot(to_rooted)),
            h=self._to_rooted_T.dot(data.nle),
            swing_foot_position_m=pin.updateFramePlacement(model, data, foot).translation[_XZ],
            swing_foot_jacobian=jac.dot(to_rooted),
            swing_foot_drift=pin.getFrameClassicalAcceleration(model, data, foot, _LWA).linear[_XZ],
        )

    def center_of_mass(
        self, theta: np.ndarray, dtheta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The moving bodies' COM relative to the stance foot: (x, z) [m], ∂c/∂θ (2×5), J̇_c θ̇.

        So c̈ = J_c θ̈ + J̇_c θ̇: with the moving mass m (:attr:`moving_mass_kg`), the
        ground's total force on the robot is m c̈ − m_total g.
        """
        theta, dtheta = self._check_state(theta, dtheta)
        model, data, to_rooted = self._rooted, self._com_data, self._to_rooted
        q = to_rooted.dot(theta) - self._rooted_offset
        pin.centerOfMass(model, data, q, to_rooted.dot(dtheta), np.zeros(model.nv))
        jacobian = pin.jacobianCenterOfMass(model, data, q)[_XZ].dot(to_rooted)
        return data.com[0][_XZ].copy(), jacobian, data.acom[0][_XZ].copy()

    def phi(self, theta: np.ndarray) -> np.ndarray:
        """Φ(θ) = ∂q/∂θ with the stance foot fixed (and any foot body level), nv×5."""
        theta, _ = self._check_state(theta, np.zeros(5))
        q = self._configuration(theta)
        return self._phi(pin.computeFrameJacobian(self._model, self._data, q, self._stance_foot,
                                                  _LWA)[_XZ])  # fmt: skip

    # -- torques ------------------------------------------------------------------

    @property
    def actuation_matrix(self) -> np.ndarray:
        """B with Tθ = B u, 5×6, u in ``robot.actuator_names`` order.

        Hip and knee columns are the generalized forces of the joint torques; an
        ankle column is the generalized force of a torque about +y on that shank:
        applied by the ground to a point foot's (virtual) ankle, by the ankle motor
        for a foot body. B is constant for a planar biped: the base rows
        of Φ meet zero entries of every actuator's generalized force.
        """
        return self._actuation.copy()

    def generalized_torques(self, u: np.ndarray) -> np.ndarray:
        """Tθ = B u for joint torques u (6, actuator order) [N·m]."""
        return self._actuation @ np.asarray(u, dtype=float)

    @property
    def actuator_selection(self) -> np.ndarray:
        """S with τ = S u: the generalized force of each actuator, nv×6."""
        return self._selection.copy()

    def actuator_velocities(self, v: np.ndarray) -> np.ndarray:
        """φ̇ = Sᵀv conjugate to u: joint rates and the ankles' rates [rad/s].

        A point foot's ankle rate is its shank's absolute pitch rate; a foot body's is
        the shank's pitch rate relative to its foot.
        """
        return self._selection.T @ np.asarray(v, dtype=float)

    # -- internals ----------------------------------------------------------------

    def _check_state(self, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        dtheta = np.asarray(dtheta, dtype=float)
        if theta.shape != (5,) or dtheta.shape != (5,):
            raise ConfigurationError(
                f"θ and θ̇ must have shape (5,), got {theta.shape} and {dtheta.shape}",
                "pass the five paper-coordinate angles (stance shank .. swing shank)",
            )
        return theta, dtheta

    def _configuration(self, theta: np.ndarray) -> np.ndarray:
        """Configuration with the base at the origin (x = z = 0) and the joints of θ."""
        return self._phi_joint_rows.dot(theta) + self._q_at_zero_theta

    def _phi(self, jac_stance_xz: np.ndarray) -> np.ndarray:
        """Φ = ∂q/∂θ: joint rows A⁻¹, base rows −J_stance Φ (the stance foot stays put)."""
        phi = self._phi_joint_rows.copy()
        np.matmul(jac_stance_xz, self._minus_phi_joint_rows, out=phi[:2])
        return phi

    def _neutral_offsets(self) -> np.ndarray:
        """Offsets c in θ = A q_rot + c: link angles of the neutral configuration."""
        model, data = self._model, self._data
        pin.framesForwardKinematics(model, data, self.robot.neutral_configuration())
        st, sw = self.robot.leg(self.stance), self.robot.leg(self.swing)
        stance_foot = data.oMf[st.foot_frame_id].translation
        stance_knee = data.oMi[st.knee_joint_id].translation
        hip = data.oMi[st.hip_joint_id].translation
        swing_knee = data.oMi[sw.knee_joint_id].translation
        swing_foot = data.oMf[sw.foot_frame_id].translation
        torso = data.oMf[self.robot.torso_frame_id]
        torso_joint = model.frames[self.robot.torso_frame_id].parentJoint
        torso_com = data.oMi[torso_joint].act(model.inertias[torso_joint].lever)
        torso_dir = torso_com - hip
        if np.hypot(*torso_dir[_XZ]) < 1e-9:
            torso_dir = torso.rotation[:, 2]
        vectors = (stance_knee - stance_foot, hip - stance_knee, torso_dir,
                   swing_knee - hip, swing_foot - swing_knee)  # fmt: skip
        return np.array([np.arctan2(w[0], s * w[2]) for w, s in zip(vectors, SIGMA, strict=True)])

    def _actuator_selection(self) -> np.ndarray:
        """S with τ = S u: generalized force of each actuator (nv×6).

        Hip/knee columns are unit vectors. An ankle torque u is the torque about +y
        on the shank: for a point foot the ground applies it, and its column is the y
        row of the shank's angular Jacobian (constant for a planar chain); for a foot
        body the ankle joint applies it, −u on the foot, so its column is
        −(axis sign) on the ankle coordinate.
        """
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, self.robot.neutral_configuration())
        pin.updateFramePlacements(model, data)
        legs = [self.robot.leg(side) for side in ("left", "right")]
        columns = []
        for leg in legs:
            for index in (leg.hip_v, leg.knee_v):
                column = np.zeros(model.nv)
                column[index] = 1.0
                columns.append(column)
        for leg in legs:
            if leg.ankle_v is None:
                column = pin.getFrameJacobian(model, data, leg.foot_frame_id, _LWA)[4].copy()
            else:
                column = np.zeros(model.nv)
                column[leg.ankle_v] = -leg.ankle_axis_sign
            columns.append(column)
        return np.column_stack(columns)


class CompiledStanceCoordinates(StanceCoordinates):
    """:class:`StanceCoordinates` with the reduced model evaluated in C++ (``bipedctl.compiled``).

    :meth:`evaluate` and :meth:`center_of_mass` make the same Pinocchio calls on the
    same stance-rooted model in one call each; everything else is inherited.

    Args:
        robot: The robot.
        stance: "left" or "right".
        core: The compiled core module.
    """

    def __init__(self, robot: Robot, stance: str, core: ModuleType) -> None:
        """The Python coordinates, and the rooted model handed to the compiled core."""
        super().__init__(robot, stance)
        self.rooted_model = core.RootedModel(
            self._rooted.saveToString(), self._to_rooted, self._rooted_offset,
            self._rooted_swing_foot,
        )  # fmt: skip

    def evaluate(self, theta: np.ndarray, dtheta: np.ndarray) -> ReducedState:
        """:meth:`StanceCoordinates.evaluate`, compiled."""
        theta, dtheta = self._check_state(theta, dtheta)
        return ReducedState(*self.rooted_model.evaluate(theta, dtheta))

    def center_of_mass(
        self, theta: np.ndarray, dtheta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`StanceCoordinates.center_of_mass`, compiled."""
        theta, dtheta = self._check_state(theta, dtheta)
        position, jacobian, drift = self.rooted_model.center_of_mass(theta, dtheta)
        return position, jacobian, drift


def _stance_rooted_model(robot: Robot, stance: str) -> tuple[pin.Model, int]:
    """The fixed-base model of ``robot`` rooted at the ``stance`` foot, and its swing-foot frame.

    Five RY hinges in chain order (stance foot, stance knee, hip, swing hip, swing
    knee), their frames aligned with the world at the neutral configuration and the
    stance foot at the origin. Each link's inertia is the sum, at the neutral
    configuration, of the bodies its hinge moves: the stance knee's subtree (shank),
    the stance hip's subtree without it (thigh), the swing leg likewise, and every
    other body (the torso, the root's body and anything rigidly on it).

    A foot body (``robot.with_feet``) is held level by its ankle: the stance foot
    rests on the ground and takes no part in the motion; the swing foot translates
    with the swing ankle without turning, so its kinetic and potential energy are
    those of its mass at the ankle point, which is what the swing shank carries.
    """
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.neutral_configuration())
    st, sw = robot.leg(stance), robot.leg(other_side(stance))
    origin = np.array(data.oMf[st.foot_frame_id].translation)
    joints = (st.knee_joint_id, st.hip_joint_id, sw.hip_joint_id, sw.knee_joint_id)
    hinges = [np.zeros(3)] + [np.array(data.oMi[j].translation) - origin for j in joints]

    def subtree(joint: int) -> set[int]:
        return set(model.subtrees[joint])

    stance_foot = subtree(st.ankle_joint_id) if st.ankle_joint_id is not None else set()
    swing_foot = subtree(sw.ankle_joint_id) if sw.ankle_joint_id is not None else set()
    stance_shank = subtree(st.knee_joint_id) - stance_foot
    swing_shank = subtree(sw.knee_joint_id) - swing_foot
    stance_thigh = subtree(st.hip_joint_id) - subtree(st.knee_joint_id)
    swing_thigh = subtree(sw.hip_joint_id) - subtree(sw.knee_joint_id)
    torso = set(range(1, model.njoints)) - stance_shank - stance_thigh - swing_thigh - swing_shank
    torso = torso - stance_foot - swing_foot
    swing_ankle = np.array(data.oMf[sw.foot_frame_id].translation) - origin
    rooted = pin.Model()
    rooted.name = f"{model.name}_rooted_at_{stance}_foot"
    rooted.gravity = model.gravity
    parent, previous = 0, np.zeros(3)
    links = (stance_shank, stance_thigh, torso, swing_thigh, swing_shank)
    for number, (bodies, hinge) in enumerate(zip(links, hinges, strict=True), start=1):
        placement = pin.SE3(np.eye(3), hinge - previous)
        joint = rooted.addJoint(parent, pin.JointModelRY(), placement, f"link_{number}")
        inertia = pin.Inertia.Zero()
        for body in sorted(bodies):
            body_in_hinge = pin.SE3(
                data.oMi[body].rotation, data.oMi[body].translation - origin - hinge
            )
            inertia = inertia + body_in_hinge.act(model.inertias[body])
        if number == 5:
            foot_mass = sum(model.inertias[body].mass for body in swing_foot)
            if foot_mass > 0:
                inertia = inertia + pin.Inertia(foot_mass, swing_ankle - hinge, np.zeros((3, 3)))
        rooted.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        parent, previous = joint, hinge
    frame = pin.Frame("swing_foot", parent, pin.SE3(np.eye(3), swing_ankle - hinges[-1]),
                      pin.FrameType.OP_FRAME)  # fmt: skip
    return rooted, rooted.addFrame(frame)
