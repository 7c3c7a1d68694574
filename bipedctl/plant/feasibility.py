r"""The feasibility layer: the controller's Tθ made into torques the feet and motors can deliver.

A control law commands a generalized torque Tθ and knows nothing of floors or
motors. Between it and the plant, for the nominal robot at the measured state and
the phase's contact set (the stance foot in SSP; both feet in DSP, the rear one
rooting the chain), this layer finds joint torques u whose motion is as close to
the commanded one as the feet and motors allow.

**Affine maps.** With the free actuators' torques x (the rest fixed: a swing foot
body's servo, ankles without motors), u = Sx + u_fix and, from the reduced model
(D, h, B, the front foot's J and J̇θ̇), everything is affine in x:

* SSP: D θ̈ + h = B u, so θ̈ = G x + g;
* DSP: D θ̈ + h = B u + Jᵀ F_front and J θ̈ + J̇θ̇ = 0: one 7×7 solve gives θ̈ and
  the front foot's ground force F_front;
* the ground force on the stance (rear) foot from the moving bodies' COM
  (``StanceCoordinates.center_of_mass``): F = m c̈ − m_total g (− F_front in DSP),
  c̈ = J_c θ̈ + J̇_c θ̇;
* the ground moment on a foot body about its ankle: M = u_ankle − m_f g c_x (its
  weight's moment), so its CoP is x_c = (z_s F_x − M)/F_z, z_s the sole's height
  under the ankle. A point foot has no CoP constraint: its (virtual) ankle takes any
  moment, the assumption that makes it walk on the ideal plant.

**The problem** (a QP in at most 6 variables, solved by ``quadprog``):

.. math::

    \min_x\ (θ̈ - θ̈_c)^T D\, (θ̈ - θ̈_c) + ε \|u\|^2 \quad \text{s.t.} \quad
    F_z \ge F_{min}, \ |F_x| \le μ' F_z,\
    x_{heel} + m \le x_c \le x_{toe} - m \ \text{(every foot down)}, \ |u| \le u_{max},

θ̈_c being the motion Tθ itself would give under the phase's contacts (in DSP the
constrained, Gauss-principle motion), μ' = ``friction_fraction`` · μ, m the CoP
margin. The D-weighted acceleration error is the metric of Gauss's principle
(errata §4: D θ̈ − Tθ's residual measured in D⁻¹); the small ε (``effort_weight``
× the scale of the first term) fixes the three free directions of DSP by least
effort. When the exact solution (SSP: the one u with that motion; DSP: the one of
least norm over every free actuator) meets every constraint, it is returned as is,
without a QP: the command passes unchanged.

**Infeasible** (no u meets them all, e.g. a CoP the sole cannot reach): each
contact constraint gets a slack s ≥ 0, in newtons (CoP rows divided by the sole's
length), weighted by ρ ≫ 1: the least-violation answer, with the row that binds
most named. Torque limits stay hard: a motor cannot exceed them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bipedctl.controllers.observation import NominalModel
from bipedctl.errors import ConfigurationError
from bipedctl.linalg import solve
from bipedctl.plant.actuation import allocate_double_support, single_support_torques
from bipedctl.robot import SIDES, Robot, other_side

GRAVITY_MPS2 = 9.81
#: A command meeting every constraint to this slack [N, N·m] passes unchanged.
_FEASIBLE_SLACK = 1e-9
#: A least-violation answer violating no row by more than this counts as feasible [N]
#: (quadprog can call a problem inconsistent on a constraint that is tight to rounding).
_INFEASIBLE_SLACK_N = 1e-6
#: Weight of the constraint slacks against the (scaled) objective.
_VIOLATION_WEIGHT = 1e6


class FeasibilityStatus:
    """What the layer did at a sample (logged as these codes)."""

    EXACT = 0  #: the command was deliverable and passed unchanged
    MODIFIED = 1  #: the closest deliverable command (some constraint active)
    INFEASIBLE = 2  #: none was: the least-violation command


@dataclass(frozen=True)
class FeasibilitySettings:
    """The layer's margins.

    Attributes:
        min_normal_force_fraction: Every foot down carries at least this fraction of
            the robot's weight.
        friction_fraction: The QP's friction coefficient μ' as a fraction of the
            floor's μ (a margin for the model's errors).
        cop_margin_m: The CoP stays this far inside the heel and the toe [m].
        effort_weight: ε relative to the acceleration term's scale.
    """

    min_normal_force_fraction: float = 0.03
    friction_fraction: float = 0.9
    cop_margin_m: float = 0.01
    effort_weight: float = 1e-6

    def __post_init__(self) -> None:
        """Reject margins that are not margins."""
        checks = {
            "min_normal_force_fraction": 0.0 <= self.min_normal_force_fraction < 1.0,
            "friction_fraction": 0.0 < self.friction_fraction <= 1.0,
            "cop_margin_m": math.isfinite(self.cop_margin_m) and self.cop_margin_m >= 0.0,
            "effort_weight": math.isfinite(self.effort_weight) and self.effort_weight > 0.0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigurationError(
                    f"actuation.{name} = {getattr(self, name)} is out of range",
                    "min_normal_force_fraction in [0, 1), friction_fraction in (0, 1],"
                    " cop_margin_m >= 0, effort_weight > 0",
                )


class FeasibleTorques(NamedTuple):
    """The layer's answer at one sample.

    Attributes:
        u: Joint torques (6, actuator order) [N·m], within the torque limits.
        status: :class:`FeasibilityStatus` code.
        binding: The constraint that binds most (None when exact).
        violation: How far the binding constraint is violated [N] (0 unless infeasible).
    """

    u: np.ndarray
    status: int
    binding: str | None
    violation: float


class _Row(NamedTuple):
    """Constraint rows of one kind: C x ≥ b, scaled to newtons."""

    C: np.ndarray
    b: np.ndarray
    names: list[str]


class FeasibilityLayer:
    """Joint torques the feet and motors can deliver, as close as possible to Tθ.

    Args:
        robot: The robot the controller knows (nominal), with the feet it walks on.
        torque_limits_Nm: The motors' limits (6, actuator order) [N·m].
        friction_coefficient: The floor's μ.
        settings: Margins.
    """

    def __init__(
        self,
        robot: Robot,
        torque_limits_Nm: np.ndarray,
        friction_coefficient: float,
        settings: FeasibilitySettings | None = None,
    ) -> None:
        """Geometry and masses of the feet; which actuators each phase may use."""
        self.robot = robot
        self.settings = settings or FeasibilitySettings()
        self.limits = np.asarray(torque_limits_Nm, dtype=float)
        self.mu = self.settings.friction_fraction * friction_coefficient
        self.total_mass_kg = robot.total_mass_kg
        weight_N = self.total_mass_kg * GRAVITY_MPS2
        self.min_normal_N = self.settings.min_normal_force_fraction * weight_N
        names = robot.actuator_names
        self.ankles = {side: names.index(f"{side}_ankle") for side in SIDES}
        sole = robot.spec.sole
        foot = robot.spec.foot
        self.soles = robot.has_soles
        self.heel_m, self.toe_m, self.sole_z_m = sole.heel_m[0], sole.toe_m[0], sole.height_m
        self.sole_length_m = sole.length_m
        #: A foot body's weight moment about its ankle [N·m] (0 for a point foot).
        self.foot_weight_moment_Nm = (
            foot.mass_kg * GRAVITY_MPS2 * foot.com_m[0] if self.soles and foot else 0.0
        )
        self.ankle_actuated = robot.spec.ankle_actuated

    # -- the layer -----------------------------------------------------------------

    def joint_torques(
        self,
        phase: str,
        model: NominalModel,
        T_theta: np.ndarray,
        fixed: dict[int, float] | None = None,
    ) -> FeasibleTorques:
        """The deliverable torques closest to Tθ at the state of ``model``.

        Args:
            phase: "ssp" or "dsp".
            model: The nominal reduced model at the measured state (the observation's).
            T_theta: The controller's generalized torque (5) [N·m].
            fixed: Actuators whose torque is not the layer's to choose (index →
                torque [N·m]): a swing foot body's servo. Ankles without motors are
                fixed at 0 anyway.
        """
        coords = model.coordinates
        stance, swing = coords.stance, other_side(coords.stance)
        fixed = dict(fixed or {})
        if not self.ankle_actuated:
            fixed.update({self.ankles[stance]: 0.0, self.ankles[swing]: 0.0})
        if phase == "ssp" and self.ankles[swing] not in fixed:
            fixed[self.ankles[swing]] = 0.0  # a point swing foot takes no torque
        free = tuple(i for i in range(len(self.limits)) if i not in fixed)
        u_fixed = np.zeros(len(self.limits))
        for index, value in fixed.items():
            u_fixed[index] = value
        problem = _affine_problem(self, phase, model, T_theta, free, u_fixed)
        exact = self._exact(phase, model, T_theta, free, u_fixed)
        x_exact = exact[list(free)]
        rows = self._constraints(problem, stance, swing, phase, free)
        lower, upper = -self.limits[list(free)], self.limits[list(free)]
        slack = np.concatenate(
            (rows.C.dot(x_exact) - rows.b, x_exact - lower, upper - x_exact)
        )  # fmt: skip
        if slack.min() >= -_FEASIBLE_SLACK:
            return FeasibleTorques(exact, FeasibilityStatus.EXACT, None, 0.0)
        return self._solve(problem, rows, free, u_fixed, lower, upper)

    def _exact(
        self,
        phase: str,
        model: NominalModel,
        T_theta: np.ndarray,
        free: tuple[int, ...],
        u_fixed: np.ndarray,
    ) -> np.ndarray:
        """The torques with exactly Tθ's motion: the one (SSP), the least-norm one (DSP)."""
        coords = model.coordinates
        if phase == "ssp":  # raises ActuationError if Tθ needs an ankle the robot lacks
            swing_ankle = u_fixed[self.ankles[other_side(coords.stance)]]
            return single_support_torques(coords, T_theta, swing_ankle)
        target = T_theta - coords.actuation_matrix.dot(u_fixed)
        u = allocate_double_support(
            coords, model.theta, target, jacobian=model.swing_foot_jacobian, free=free
        )
        return u + u_fixed

    def _constraints(
        self, problem: _Problem, stance: str, swing: str, phase: str, free: tuple[int, ...]
    ) -> _Row:
        """Normal force, friction and CoP rows of every foot the phase has down."""
        feet = [("stance", stance, problem.stance_force, problem.stance_force_0)]
        if phase == "dsp":
            feet = [("rear", stance, problem.stance_force, problem.stance_force_0),
                    ("front", swing, problem.front_force, problem.front_force_0)]  # fmt: skip
        C, b, names = [], [], []
        mu, margin = self.mu, self.settings.cop_margin_m
        for role, side, F, F0 in feet:
            fx, fz, fx0, fz0 = F[0], F[1], F0[0], F0[1]
            label = f"{role} foot ({side})"
            C += [fz, mu * fz - fx, mu * fz + fx]
            b += [self.min_normal_N - fz0, -(mu * fz0 - fx0), -(mu * fz0 + fx0)]
            names += [f"{label} normal force ≥ {self.min_normal_N:.0f} N",
                      f"{label} friction |F_x| ≤ {mu:.2g} F_z",
                      f"{label} friction |F_x| ≤ {mu:.2g} F_z"]  # fmt: skip
            ankle = self.ankles[side]
            if self.soles and ankle in free:  # a point foot's (virtual) ankle: any moment
                # M = u_ankle − w: the CoP x_c = (z_s F_x − M)/F_z inside [heel + m, toe − m].
                select = np.zeros(len(free))
                select[free.index(ankle)] = 1.0
                lever = self.sole_z_m * fx - select
                lever0 = self.sole_z_m * fx0 + self.foot_weight_moment_Nm
                scale = 1.0 / self.sole_length_m
                heel, toe = self.heel_m + margin, self.toe_m - margin
                C += [scale * (lever - heel * fz), scale * (toe * fz - lever)]
                b += [-scale * (lever0 - heel * fz0), -scale * (toe * fz0 - lever0)]
                names += [f"{label} CoP behind its heel", f"{label} CoP beyond its toe"]
        return _Row(np.array(C), np.array(b), names)

    def _solve(
        self,
        problem: _Problem,
        rows: _Row,
        free: tuple[int, ...],
        u_fixed: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> FeasibleTorques:
        """The QP; its least-violation relaxation if it has no solution."""
        import quadprog

        n = len(free)
        G, r, D = problem.acceleration, problem.acceleration_0 - problem.commanded, problem.D
        hessian = G.T.dot(D).dot(G)
        scale = max(np.trace(hessian) / n, 1e-12)
        hessian = 0.5 * (hessian + hessian.T) + self.settings.effort_weight * scale * np.eye(n)
        linear = -G.T.dot(D).dot(r)
        bounds_C = np.vstack((np.eye(n), -np.eye(n)))
        bounds_b = np.concatenate((lower, -upper))
        try:
            x, _, _, _, multipliers, active = quadprog.solve_qp(
                hessian, linear, np.vstack((rows.C, bounds_C)).T,
                np.concatenate((rows.b, bounds_b)),
            )  # fmt: skip
        except ValueError:  # "constraints are inconsistent, no solution"
            return self._least_violation(problem, rows, free, u_fixed, hessian, linear,
                                         bounds_C, bounds_b, scale)  # fmt: skip
        names = rows.names + [f"{self.robot.actuator_names[i]} torque limit" for i in free] * 2
        binding = names[int(np.argmax(multipliers))] if multipliers.max() > 0 else None
        u = u_fixed.copy()
        u[list(free)] = x
        return FeasibleTorques(u, FeasibilityStatus.MODIFIED, binding, 0.0)

    def _least_violation(
        self,
        problem: _Problem,
        rows: _Row,
        free: tuple[int, ...],
        u_fixed: np.ndarray,
        hessian: np.ndarray,
        linear: np.ndarray,
        bounds_C: np.ndarray,
        bounds_b: np.ndarray,
        scale: float,
    ) -> FeasibleTorques:
        """Slack s ≥ 0 on every contact row (torque limits hard), ρ‖s‖² ≫ the objective."""
        import quadprog

        n, m = len(free), len(rows.b)
        weight = _VIOLATION_WEIGHT * scale
        big_hessian = np.block(
            [[hessian, np.zeros((n, m))], [np.zeros((m, n)), weight * np.eye(m)]]
        )
        big_linear = np.concatenate((linear, np.zeros(m)))
        C = np.block([
            [rows.C, np.eye(m)],
            [np.zeros((m, n)), np.eye(m)],
            [bounds_C, np.zeros((2 * n, m))],
        ])  # fmt: skip
        b = np.concatenate((rows.b, np.zeros(m), bounds_b))
        solution = quadprog.solve_qp(big_hessian, big_linear, C.T, b)[0]
        x, slack = solution[:n], solution[n:]
        worst = int(np.argmax(slack))
        u = u_fixed.copy()
        u[list(free)] = x
        status = (FeasibilityStatus.INFEASIBLE if slack[worst] > _INFEASIBLE_SLACK_N
                  else FeasibilityStatus.MODIFIED)  # fmt: skip
        return FeasibleTorques(u, status, rows.names[worst], float(slack[worst]))


class _Problem(NamedTuple):
    """Everything affine in the free torques x, at one state."""

    D: np.ndarray
    commanded: np.ndarray  # θ̈_c, the motion of Tθ itself
    acceleration: np.ndarray  # θ̈ = acceleration x + acceleration_0
    acceleration_0: np.ndarray
    stance_force: np.ndarray  # F_stance = stance_force x + stance_force_0 (x, z) [N]
    stance_force_0: np.ndarray
    front_force: np.ndarray  # DSP: F_front likewise (zeros in SSP)
    front_force_0: np.ndarray


def _affine_problem(
    layer: FeasibilityLayer,
    phase: str,
    model: NominalModel,
    T_theta: np.ndarray,
    free: tuple[int, ...],
    u_fixed: np.ndarray,
) -> _Problem:
    """θ̈, the stance and front forces as affine functions of the free torques."""
    coords = model.coordinates
    D, h = model.D, model.h
    B = coords.actuation_matrix
    B_free = B[:, list(free)]
    base = B.dot(u_fixed) - h
    n = len(free)
    # One solve for every right-hand side: the free torques' columns, the fixed part,
    # and the commanded motion.
    if phase == "ssp":
        rhs = np.column_stack((B_free, base, T_theta - h))
        solution = solve(D, rhs)
        G, g0, commanded = solution[:, :n], solution[:, n], solution[:, n + 1]
        front, front0 = np.zeros((2, n)), np.zeros(2)
    else:
        J, drift = model.swing_foot_jacobian, model.swing_foot_drift
        kkt = np.zeros((7, 7))
        kkt[:5, :5], kkt[:5, 5:], kkt[5:, :5] = D, -J.T, J
        rhs = np.zeros((7, n + 2))
        rhs[:5, :n], rhs[:5, n], rhs[:5, n + 1] = B_free, base, T_theta - h
        rhs[5:, n] = rhs[5:, n + 1] = -drift
        solution = solve(kkt, rhs)
        G, g0, commanded = solution[:5, :n], solution[:5, n], solution[:5, n + 1]
        front, front0 = solution[5:, :n], solution[5:, n]
    _, com_jacobian, com_drift = coords.center_of_mass(model.theta, model.dtheta)
    mass = coords.moving_mass_kg
    weight = np.array([0.0, layer.total_mass_kg * GRAVITY_MPS2])
    stance = mass * com_jacobian.dot(G) - front
    stance0 = mass * (com_jacobian.dot(g0) + com_drift) + weight - front0
    return _Problem(D, commanded, G, g0, stance, stance0, front, front0)
