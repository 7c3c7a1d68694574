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

    \min_x\ (θ̈ - θ̈_c)^T D\, (θ̈ - θ̈_c) + ε \|x\|^2 \quad \text{s.t.} \quad
    F_z \ge F_{min}, \ |F_x| \le μ' F_z,\
    x_{heel} + m \le x_c \le x_{toe} - m \ \text{(every foot down)}, \ |u| \le u_{max},

θ̈_c being the motion Tθ itself would give under the phase's contacts (in DSP the
constrained, Gauss-principle motion), μ' = ``friction_fraction`` · μ, m the CoP
margin. The D-weighted acceleration error is the metric of Gauss's principle
(errata §4: D θ̈ − Tθ's residual measured in D⁻¹); the small ε (``effort_weight``
× the scale of the first term) fixes the three free directions of DSP by least
effort. When the exact solution (SSP: the one u with that motion; DSP: the one of
least norm over every free actuator) meets every constraint, it is returned as is,
without a QP: the command's motion passes unchanged.

**Infeasible** (no u meets them all, e.g. a CoP the sole cannot reach): each
contact constraint gets a slack s ≥ 0, in newtons (CoP rows divided by the sole's
length); the least-violation answer minimises ‖s‖², then the objective with each
row relaxed by its slack (:meth:`FeasibilityLayer._least_violation`), with the row
that binds most named. Torque limits stay hard: a motor cannot exceed them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import quadprog

from bipedctl.actuation.torque_maps import allocate_double_support, single_support_torques
from bipedctl.errors import ConfigurationError
from bipedctl.model import SIDES, NominalModel, Robot, other_side
from bipedctl.model.linalg import solve

#: A command meeting every constraint to this slack [N, N·m] passes unchanged.
FEASIBLE_SLACK = 1e-9
#: A least-violation answer violating no row by more than this counts as feasible [N]
#: (quadprog can call a problem inconsistent on a constraint that is tight to rounding).
INFEASIBLE_SLACK_N = 1e-6
#: Singular values of the motion map below this fraction of the largest span its null space.
RANK_TOLERANCE = 1e-10


class FeasibilityStatus:
    """What the layer did at a sample (logged as these codes)."""

    EXACT = 0  #: the command's motion was deliverable and is delivered unchanged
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
        self.gravity_mps2 = robot.gravity_mps2
        weight_N = self.total_mass_kg * self.gravity_mps2
        self.min_normal_N = self.settings.min_normal_force_fraction * weight_N
        names = robot.actuator_names
        self.ankles = {side: names.index(f"{side}_ankle") for side in SIDES}
        sole = robot.spec.sole
        self.soles = robot.has_soles
        self.heel_m, self.toe_m, self.sole_z_m = sole.heel_m[0], sole.toe_m[0], sole.height_m
        self.sole_length_m = sole.length_m
        #: Each foot body's weight moment about its ankle [N·m] (0 for a point foot).
        self.foot_weight_moment_Nm = {side: 0.0 for side in SIDES}
        for side in SIDES:
            foot = robot.foot(side)
            if self.soles and foot is not None:
                self.foot_weight_moment_Nm[side] = foot.mass_kg * self.gravity_mps2 * foot.com_m[0]
        self.ankle_actuated = robot.spec.ankle_actuated
        self._plans: dict[tuple[str, str, tuple[int, ...]], _Plan] = {}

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
        plan, problem, C, b, u_fixed = self._problem(phase, model, T_theta, fixed)
        exact = self._exact(phase, model, T_theta, plan.free, u_fixed)
        x = exact[plan.free]
        if (C.dot(x) - b).min() >= -FEASIBLE_SLACK and (plan.upper - np.abs(x)).min() >= 0:
            return FeasibleTorques(exact, FeasibilityStatus.EXACT, None, 0.0)
        same_motion = self._same_motion(plan, problem, C, b, x)
        if same_motion is not None:
            exact[plan.free] = same_motion
            return FeasibleTorques(exact, FeasibilityStatus.EXACT, None, 0.0)
        return self._solve(plan, problem, C, b, u_fixed)

    def margins(
        self,
        phase: str,
        model: NominalModel,
        u: np.ndarray,
        fixed: dict[int, float] | None = None,
    ) -> dict[str, float]:
        """How far joint torques u are inside each constraint: {name: margin} [N], ≥ 0 inside.

        Contact rows are in newtons (a CoP row is its moment over the sole's length),
        torque rows in N·m. For checking an answer, e.g. in tests.
        """
        plan, _, C, b, _ = self._problem(phase, model, np.zeros(5), fixed)
        x = np.asarray(u, dtype=float)[plan.free]
        values = np.concatenate((C.dot(x) - b, plan.bounds_C.dot(x) - plan.bounds_b))
        return dict(zip(plan.names, values.tolist(), strict=True))

    def ground_wrenches(
        self,
        phase: str,
        model: NominalModel,
        u: np.ndarray,
        fixed: dict[int, float] | None = None,
    ) -> np.ndarray:
        """The ground's (F_x, F_z, M) on each foot the phase has down under u [N, N·m].

        Rows: the stance foot (SSP), or the rear then the front foot (DSP); M is about
        the foot frame origin (the ankle): a point foot's ankle torque, a foot body's
        ankle torque less its weight's moment.
        """
        plan, problem, _, _, _ = self._problem(phase, model, np.zeros(5), fixed)
        quantities, offsets = _stacked(problem, plan, phase)
        x = np.asarray(u, dtype=float)[plan.free]
        return (quantities.dot(x) + offsets).reshape(-1, 3)

    def _problem(
        self,
        phase: str,
        model: NominalModel,
        T_theta: np.ndarray,
        fixed: dict[int, float] | None,
    ) -> tuple[_Plan, _Problem, np.ndarray, np.ndarray, np.ndarray]:
        """The plan, the affine maps and the contact rows C x ≥ b at this state."""
        coords = model.coordinates
        fixed = fixed or {}
        plan = self.plan(phase, coords.stance, tuple(sorted(fixed)))
        u_fixed = np.zeros(len(self.limits))
        for index, value in fixed.items():
            u_fixed[index] = value
        problem = _affine_problem(self, phase, model, T_theta, plan.free, u_fixed)
        quantities, offsets = _stacked(problem, plan, phase)
        C = plan.coefficients.dot(quantities)
        b = plan.constants - plan.coefficients.dot(offsets)
        return plan, problem, C, b, u_fixed

    def plan(self, phase: str, stance: str, fixed: tuple[int, ...]) -> _Plan:
        """What does not change from sample to sample: the actuators free, the rows' shapes.

        Args:
            phase: "ssp" or "dsp".
            stance: The stance (DSP: rear) side.
            fixed: The actuators whose torque is given (sorted indices).
        """
        key = (phase, stance, fixed)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._make_plan(phase, stance, fixed)
        return plan

    def _make_plan(self, phase: str, stance: str, fixed: tuple[int, ...]) -> _Plan:
        swing = other_side(stance)
        held = set(fixed)
        if not self.ankle_actuated:
            held |= {self.ankles[stance], self.ankles[swing]}
        if phase == "ssp":
            held.add(self.ankles[swing])  # the servo's (given) or a point foot's (zero)
        free = np.array([i for i in range(len(self.limits)) if i not in held])
        feet = [("stance" if phase == "ssp" else "rear", stance)]
        if phase == "dsp":
            feet.append(("front", swing))
        mu, margin = self.mu, self.settings.cop_margin_m
        scale = 1.0 / self.sole_length_m
        heel, toe, z = self.heel_m + margin, self.toe_m - margin, self.sole_z_m
        blocks, constants, names, moment_rows = [], [], [], []
        for role, side in feet:
            label = f"{role} foot ({side})"
            # Rows over the foot's (F_x, F_z, M): F_z ≥ F_min, μ F_z ∓ F_x ≥ 0, and for a
            # sole the CoP (z F_x − M)/F_z in [heel, toe], times F_z and over the length.
            rows = [[0.0, 1.0, 0.0], [-1.0, mu, 0.0], [1.0, mu, 0.0]]
            constants += [self.min_normal_N, 0.0, 0.0]
            names += [f"{label} normal force ≥ {self.min_normal_N:.0f} N",
                      f"{label} friction |F_x| ≤ {mu:.2g} F_z (backward)",
                      f"{label} friction |F_x| ≤ {mu:.2g} F_z (forward)"]  # fmt: skip
            ankle = self.ankles[side]
            select = (free == ankle).astype(float)
            if self.soles and ankle in free:  # a point foot's (virtual) ankle: any moment
                rows += [[scale * z, -scale * heel, -scale], [-scale * z, scale * toe, scale]]
                constants += [0.0, 0.0]
                names += [f"{label} CoP behind its heel", f"{label} CoP beyond its toe"]
            blocks.append(np.array(rows))
            moment_rows.append(select)
        coefficients = np.zeros((sum(len(r) for r in blocks), 3 * len(blocks)))
        row = 0
        for k, block in enumerate(blocks):
            coefficients[row : row + len(block), 3 * k : 3 * k + 3] = block
            row += len(block)
        upper = self.limits[free]
        n = len(free)
        return _Plan(
            free=free,
            coefficients=coefficients,
            constants=np.array(constants),
            moment_rows=np.array(moment_rows),
            # M = u_ankle − m_f g c_x: the weight's moment is the offset.
            moment_offsets=np.array([-self.foot_weight_moment_Nm[side] for _, side in feet]),
            names=names + [f"{self.robot.actuator_names[i]} torque limit" for i in free] * 2,
            upper=upper,
            bounds_C=np.vstack((np.eye(n), -np.eye(n))),
            bounds_b=np.concatenate((-upper, -upper)),
        )

    def _exact(
        self,
        phase: str,
        model: NominalModel,
        T_theta: np.ndarray,
        free: np.ndarray,
        u_fixed: np.ndarray,
    ) -> np.ndarray:
        """The torques with exactly Tθ's motion: the one (SSP), the least-norm one (DSP)."""
        coords = model.coordinates
        if phase == "ssp":  # raises ActuationError if Tθ needs an ankle the robot lacks
            swing_ankle = u_fixed[self.ankles[other_side(coords.stance)]]
            return single_support_torques(coords, T_theta, swing_ankle)
        target = T_theta - coords.actuation_matrix.dot(u_fixed)
        u = allocate_double_support(
            coords, model.theta, target, jacobian=model.swing_foot_jacobian, free=tuple(free)
        )
        return u + u_fixed

    def _same_motion(
        self, plan: _Plan, problem: _Problem, C: np.ndarray, b: np.ndarray, x_exact: np.ndarray
    ) -> np.ndarray | None:
        """Tθ's motion with another split, if one meets every constraint (else None).

        The torques with the commanded motion are x_e + N z, N an orthonormal basis of
        the motion map's null space (the free directions of double support; none in
        single support): the one of least norm among those meeting every row.
        """
        _, singular, vt = np.linalg.svd(problem.acceleration)
        rank = int(np.sum(singular > RANK_TOLERANCE * singular.max()))
        null = vt[rank:].T
        if null.shape[1] == 0:
            return None
        k = null.shape[1]
        rows = np.vstack((C, plan.bounds_C)).dot(null)
        bounds = np.concatenate((b, plan.bounds_b)) - np.vstack((C, plan.bounds_C)).dot(x_exact)
        try:
            z = quadprog.solve_qp(np.eye(k), -null.T.dot(x_exact), rows.T, bounds)[0]
        except ValueError:  # no split with this motion meets them all
            return None
        result: np.ndarray = x_exact + null.dot(z)
        return result

    def _solve(
        self, plan: _Plan, problem: _Problem, C: np.ndarray, b: np.ndarray, u_fixed: np.ndarray
    ) -> FeasibleTorques:
        """The QP; its least-violation relaxation if it has no solution."""
        n = len(plan.free)
        G, r, D = problem.acceleration, problem.acceleration_0 - problem.commanded, problem.D
        GtD = G.T.dot(D)
        hessian = GtD.dot(G)
        scale = max(np.trace(hessian) / n, 1e-12)
        hessian = 0.5 * (hessian + hessian.T) + self.settings.effort_weight * scale * np.eye(n)
        linear = -GtD.dot(r)
        u = u_fixed.copy()
        try:
            x, _, _, _, multipliers, _ = quadprog.solve_qp(
                hessian, linear, np.vstack((C, plan.bounds_C)).T,
                np.concatenate((b, plan.bounds_b)),
            )  # fmt: skip
        except ValueError:  # "constraints are inconsistent, no solution"
            x, name, violation = self._least_violation(plan, C, b, hessian, linear)
            u[plan.free] = x
            status = (FeasibilityStatus.INFEASIBLE if violation > INFEASIBLE_SLACK_N
                      else FeasibilityStatus.MODIFIED)  # fmt: skip
            return FeasibleTorques(u, status, name, violation)
        binding = plan.names[int(np.argmax(multipliers))] if multipliers.max() > 0 else None
        u[plan.free] = x
        return FeasibleTorques(u, FeasibilityStatus.MODIFIED, binding, 0.0)

    def _least_violation(
        self, plan: _Plan, C: np.ndarray, b: np.ndarray, hessian: np.ndarray, linear: np.ndarray
    ) -> tuple[np.ndarray, str, float]:
        """The least violation of the contact rows (torque limits hard), then Tθ's closest.

        1. min ‖s‖² + δ‖x‖² s.t. C x + s ≥ b, s ≥ 0, |x| ≤ u_max: the smallest violation
           in the least-squares sense (δ, 1e-8 of the rows' scale, only makes it
           strictly convex). A single weighted QP (objective + ρ‖s‖²) would need
           ρ ≫ 1e6 against ε of the objective and is too ill-conditioned for quadprog.
        2. min the layer's objective s.t. each row relaxed by its violation from 1: among
           the torques violating no row more, the motion closest to Tθ's.

        Returns:
            (x, the row violated most, by how much [N]).
        """
        n, m = len(plan.free), len(b)
        delta = 1e-8 * max(float(np.mean(np.sum(C * C, axis=0))), 1e-12)
        rows = np.block([
            [C, np.eye(m)],
            [np.zeros((m, n)), np.eye(m)],
            [plan.bounds_C, np.zeros((2 * n, m))],
        ])  # fmt: skip
        bounds = np.concatenate((b, np.zeros(m), plan.bounds_b))
        weights = np.concatenate((np.full(n, delta), np.ones(m)))
        solution = quadprog.solve_qp(np.diag(weights), np.zeros(n + m), rows.T, bounds)[0]
        x, slack = solution[:n], solution[n:]
        relaxed = b - slack - 1e-9 * (1.0 + np.abs(b))
        try:
            x = quadprog.solve_qp(hessian, linear, np.vstack((C, plan.bounds_C)).T,
                                  np.concatenate((relaxed, plan.bounds_b)))[0]  # fmt: skip
        except ValueError:  # tight to rounding: keep step 1's torques
            pass
        violation = np.maximum(b - C.dot(x), 0.0)
        worst = int(np.argmax(violation))
        return x, plan.names[worst], float(violation[worst])


class _Plan(NamedTuple):
    """A phase's fixed structure: free actuators, constraint coefficients, names."""

    free: np.ndarray
    coefficients: np.ndarray  # rows over each foot's stacked (F_x, F_z, M)
    constants: np.ndarray
    moment_rows: np.ndarray  # per foot: its ankle's torque among the free ones
    moment_offsets: np.ndarray  # per foot: M's constant part (−m_f g c_x)
    names: list[str]  # the contact rows, then the torque limits (x ≥ −u_max, −x ≥ −u_max)
    upper: np.ndarray
    bounds_C: np.ndarray
    bounds_b: np.ndarray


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


def _stacked(problem: _Problem, plan: _Plan, phase: str) -> tuple[np.ndarray, np.ndarray]:
    """Every foot's (F_x, F_z, M) as rows over the free torques, and their offsets."""
    if phase == "ssp":
        quantities = np.vstack((problem.stance_force, plan.moment_rows[:1]))
        offsets = np.concatenate((problem.stance_force_0, plan.moment_offsets[:1]))
    else:
        quantities = np.vstack((problem.stance_force, plan.moment_rows[:1],
                                problem.front_force, plan.moment_rows[1:]))  # fmt: skip
        offsets = np.concatenate((problem.stance_force_0, plan.moment_offsets[:1],
                                  problem.front_force_0, plan.moment_offsets[1:]))  # fmt: skip
    return quantities, offsets


def _affine_problem(
    layer: FeasibilityLayer,
    phase: str,
    model: NominalModel,
    T_theta: np.ndarray,
    free: np.ndarray,
    u_fixed: np.ndarray,
) -> _Problem:
    """θ̈, the stance and front forces as affine functions of the free torques."""
    coords = model.coordinates
    D, h = model.D, model.h
    B = coords.actuation_matrix
    B_free = B[:, free]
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
    weight = np.array([0.0, layer.total_mass_kg * layer.gravity_mps2])
    stance = mass * com_jacobian.dot(G) - front
    stance0 = mass * (com_jacobian.dot(g0) + com_drift) + weight - front0
    return _Problem(D, commanded, G, g0, stance, stance0, front, front0)
