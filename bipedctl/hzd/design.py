r"""HZD gait design: Bézier coefficients of a periodic, physical, efficient walk.

Decision variables: the pre-impact phase θ⁻ = cθ⁻ and the Bézier columns
α_2 … α_M (α_M = H₀θ⁻ fixes the pre-impact posture with θ⁻); α_0, α_1 and θ⁺ follow
from the impact (:func:`bipedctl.hzd.impact.invariant_constraints`), so **HZD
invariance holds by construction**, and the periodic orbit is the closed-form
fixed point of the restricted Poincaré map (:mod:`bipedctl.hzd.zero_dynamics`):
no shooting, no periodicity equality. The NLP is

.. math::

    \min_{θ^-, α_{2..M}} \frac{1}{L}\int_0^T \|u\|^2 dt
    \quad\text{s.t.}\quad
    \begin{cases}
      p^z_{sw}(1) = 0 \text{ (the swing foot lands)}, \quad L / T = V \text{ (the speed)},
      \quad L = L_d \text{ (if a step length is asked)}\\
      ζ(s) ≥ ζ_{min} \text{ (the robot keeps moving forward)}, \quad 0 < λ_{zd} ≤ λ_{max}\\
      F_z ≥ f_{min} m g, \quad |F_x| ≤ μ_d F_z \text{ (stance foot, along the step)}\\
      Λ_z ≥ 0, \quad |Λ_x| ≤ μ_d Λ_z \text{ (landing foot, at the impact)}, \quad
      \dot p^z_{rear}(0^+) ≥ v_{lift} \text{ (the rear foot leaves)}, \quad
      |\dot p^x_{sw}(1^-)| ≤ r_l V \text{ (a gentle strike)}\\
      |u_i| ≤ r_u\, u_{i,max}, \quad q_{min} + m_q ≤ q ≤ q_{max} − m_q \\
      p^z_{sw}(s) ≥ H_c\, 4 s (1 - s) \text{ (clearance)}, \quad
      \operatorname{cond} A(Θ(s)) ≤ κ_{max}
    \end{cases}

sampled on the grid of the orbit. Solver: SciPy's SLSQP with finite-difference
gradients. The NLP is small (1 + 4(M − 1) variables, a few hundred inequality
rows), each evaluation is one zero-dynamics quadrature (milliseconds), and
SLSQP is already a dependency; IPOPT through CasADi would need the dynamics in
CasADi symbols, which pip's Pinocchio (no ``pinocchio.casadi``) cannot give.

SLSQP sees two stacked constraints, c_eq(x) = 0 (the rows named ``eq:``) and
c_in(x) ≥ 0 (the others), each the concatenation of the named rows in the order
of :meth:`GaitProblem.rows` (:class:`RowLayout`), and the cost f(x); all three come
from one cached :class:`Evaluation` of x. SciPy differentiates each of f, c_eq
and c_in by forward differences, (f(x + h e_j) − f(x))/h for every column j, at
the same points x + h e_j, so one evaluation per point serves all three: n + 1
evaluations per gradient instead of one per point for every separate constraint.
Stacking changes no number SLSQP sees (SciPy stacks separate constraints in the
same order), so the gait is the same to the last bit.

After SLSQP, θ⁻ is moved (:func:`land_exactly`, ~1e-8 rad) so that the foot lands at
s = 1 to 1e-14 m. A run that ends with any constraint violated raises
:class:`GaitDesignFailed` naming each one: never a silent bad gait.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import minimize

from bipedctl.errors import BipedctlError
from bipedctl.hzd.hzd_gait import HZDGait
from bipedctl.hzd.impact import ImpactMap, invariant_constraints
from bipedctl.hzd.virtual_constraints import VirtualConstraints
from bipedctl.hzd.zero_dynamics import Orbit, ZeroDynamics, actuated_columns
from bipedctl.model import Robot
from bipedctl.model.coordinates import T_SWITCH, StanceCoordinates

#: Outputs: θ2 … θ5 (stance thigh, torso, swing thigh, swing shank).
OUTPUT_MATRIX = np.eye(5)[1:]

#: Every stacked row of an x without an orbit: violated as a NaN row is (``rows``).
UNDEFINED_ROW = -1e3


class GaitDesignFailed(BipedctlError):
    """The gait NLP ended without a gait meeting every constraint.

    Attributes:
        violations: {constraint: worst violation} of the last iterate.
    """

    def __init__(self, problem: str, fix: str, violations: dict[str, float]) -> None:
        """Keep the violations for callers."""
        super().__init__(problem, fix)
        self.violations = violations


@dataclass(frozen=True)
class DesignSettings:
    """Targets and margins of the gait NLP (module docstring).

    Attributes:
        speed_mps: V, the average walking speed [m/s].
        step_length_m: L_d, the step length; None: free (the optimiser picks it) [m].
        degree: M, the Bézier degree.
        intervals: RK4 steps of the zero-dynamics quadrature over a step.
        friction_design: μ_d, the friction ratio the design allows (below the floor's μ).
        min_normal_force_fraction: f_min, of the robot's weight.
        torque_fraction: r_u, of each motor's limit (room for the feedback).
        clearance_fraction: H_c, the swing foot's mid-step height, of the leg length.
        lift_velocity_mps: v_lift, the rear foot's upward velocity after the impact [m/s].
        landing_speed_ratio: r_l: the landing foot's horizontal speed at the strike, at
            most this multiple of the walking speed (inf: unbounded).
        joint_margin_rad: m_q, kept from every hip and knee limit [rad].
        min_zeta: ζ_min = ṡ²/2 [1/s²].
        max_eigenvalue: λ_max of the restricted Poincaré map.
        max_condition: κ_max of the decoupling matrix.
        max_iterations: SLSQP iterations.
    """

    speed_mps: float
    step_length_m: float | None = None
    degree: int = 5
    intervals: int = 30
    friction_design: float = 0.5
    min_normal_force_fraction: float = 0.2
    torque_fraction: float = 0.8
    clearance_fraction: float = 0.04
    lift_velocity_mps: float = 0.02
    landing_speed_ratio: float = 1.0
    joint_margin_rad: float = 0.05
    min_zeta: float = 0.05
    max_eigenvalue: float = 0.9
    max_condition: float = 1e3
    max_iterations: int = 150


@dataclass(frozen=True)
class Evaluation:
    """The NLP at one x: its virtual constraints and orbit, the cost and the named rows.

    Attributes:
        constraints: Θ's virtual constraints; None where x defines none.
        orbit: The periodic orbit of their zero dynamics; None where undefined.
        cost: f(x) = ∫‖u‖² dt / L / Σ u_max² (1e3 where no walk exists).
        rows: {name: rows ≥ 0, or = 0 for names 'eq:…'} (:meth:`GaitProblem.rows`).
    """

    constraints: VirtualConstraints | None
    orbit: Orbit | None
    cost: float
    rows: dict[str, np.ndarray]


@dataclass(frozen=True)
class RowLayout:
    """Where each named constraint sits in SLSQP's two stacked vectors c_eq and c_in.

    c_eq = [rows named 'eq:…'], c_in = [the other rows], each in the order of the
    named rows (the order SciPy stacks separate constraints in).

    Attributes:
        blocks: {name: (is an equality, its slice of c_eq or c_in)}, in the rows' order.
        equality_size: len(c_eq).
        inequality_size: len(c_in).
    """

    blocks: dict[str, tuple[bool, slice]]
    equality_size: int
    inequality_size: int

    @classmethod
    def of(cls, rows: dict[str, np.ndarray]) -> RowLayout:
        """The layout of the named rows of one defined evaluation."""
        blocks, sizes = {}, {True: 0, False: 0}
        for name, row in rows.items():
            equality = name.startswith("eq:")
            blocks[name] = (equality, slice(sizes[equality], sizes[equality] + len(row)))
            sizes[equality] += len(row)
        return cls(blocks, sizes[True], sizes[False])

    def stack(self, rows: dict[str, np.ndarray], equality: bool) -> np.ndarray:
        """c_eq (``equality``) or c_in of the named rows."""
        return np.concatenate(
            [rows[name] for name, (kind, _) in self.blocks.items() if kind == equality]
        )

    def named(self, equalities: np.ndarray, inequalities: np.ndarray) -> dict[str, np.ndarray]:
        """The named rows of stacked c_eq and c_in: each stacked row back to its constraint."""
        return {name: (equalities if kind else inequalities)[part]
                for name, (kind, part) in self.blocks.items()}  # fmt: skip


class GaitProblem:
    """The NLP of one robot and settings: variables ↔ constraints, cost, rows by name.

    Args:
        robot: The robot (point feet, symmetric legs).
        settings: Targets and margins.
    """

    def __init__(self, robot: Robot, settings: DesignSettings) -> None:
        """Model pieces and the phase weights c (the stance leg's mean angle)."""
        self.robot = robot
        self.settings = settings
        self.coords = StanceCoordinates(robot, "left")
        self.impact = ImpactMap(robot, "left")
        leg = robot.leg("left")
        self.leg_length_m = leg.thigh_length_m + leg.shank_length_m
        self.phase_weights = (
            np.array([leg.shank_length_m, leg.thigh_length_m, 0.0, 0.0, 0.0]) / self.leg_length_m
        )
        model = robot.model
        self._limits = []
        for side in ("left", "right"):
            for index in (robot.leg(side).hip_v, robot.leg(side).knee_v):
                self._limits.append((index, model.lowerPositionLimit[index],
                                     model.upperPositionLimit[index]))  # fmt: skip
        self.torque_limits_Nm = robot.torque_limits_Nm()[:4]
        self.evaluations = 0
        # x and the n points of one forward-difference gradient: f, c_eq and c_in are
        # differenced at the same points one after the other, each point evaluated once.
        self._cache_size = 1 + len(OUTPUT_MATRIX) * (settings.degree - 1) + 1
        self._cache: OrderedDict[bytes, Evaluation] = OrderedDict()
        self._layout: RowLayout | None = None

    # -- variables -----------------------------------------------------------------

    def constraints_of(self, x: np.ndarray) -> VirtualConstraints:
        """The virtual constraints of the variables x = (θ⁻, α_2 … α_M column-wise)."""
        tail = np.asarray(x[1:]).reshape(self.settings.degree - 1, 4).T
        return invariant_constraints(self.impact, OUTPUT_MATRIX, self.phase_weights,
                                     float(x[0]), tail)  # fmt: skip

    def variables_of(self, constraints: VirtualConstraints) -> np.ndarray:
        """The variables x of given virtual constraints (α_0, α_1 are dropped: they follow)."""
        return np.concatenate([[constraints.theta_minus_rad],
                               constraints.bezier.alpha[:, 2:].T.ravel()])  # fmt: skip

    def initial_guess(self) -> np.ndarray:
        """A symmetric start: legs at ±φ (the asked step, else half a leg), the swing knee folding.

        Both legs' knees bent by 0.1 rad, the torso leaning 0.05 rad forward; the swing
        leg's interior Bézier columns fold its knee by 0.6 rad for clearance.
        """
        step = (
            0.5
            if self.settings.step_length_m is None
            else (self.settings.step_length_m / self.leg_length_m)
        )
        phi, bend, lean = np.arcsin(min(step, 1.2) / 2.0), 0.1, 0.05
        theta_minus = np.array([phi + bend, phi - bend, lean, phi + bend, phi - bend])
        alpha_0 = OUTPUT_MATRIX.dot(T_SWITCH.dot(theta_minus))
        alpha_m = OUTPUT_MATRIX.dot(theta_minus)
        m = self.settings.degree
        columns = [alpha_0 + (alpha_m - alpha_0) * k / m for k in range(m + 1)]
        fold = np.array([0.0, 0.0, 0.3, -0.3])
        for k in range(2, m - 1):
            columns[k] = columns[k] + fold
        x = np.concatenate([[self.phase_weights.dot(theta_minus)],
                            np.concatenate(columns[2:])])  # fmt: skip
        return x

    # -- evaluation ----------------------------------------------------------------

    def evaluate(self, x: np.ndarray) -> Evaluation:
        """Constraints, orbit, cost and rows of x, computed once per x.

        The last n + 1 evaluations are kept (least recently used dropped): SciPy's
        finite differences of the cost, c_eq and c_in then cost one evaluation per point.
        """
        key = np.asarray(x, dtype=float).tobytes()
        cached = self._cache.get(key)
        if cached is not None:
            self._cache.move_to_end(key)
            return cached
        try:
            vc = self.constraints_of(x)
            with np.errstate(all="ignore"):
                orbit = ZeroDynamics(self.coords, vc).orbit(self.impact, self.settings.intervals)
        except (BipedctlError, np.linalg.LinAlgError):
            vc, orbit = None, None
        if vc is None or orbit is None:
            evaluation = Evaluation(None, None, 1e3, {"eq:defined": np.array([-1.0])})
        else:
            evaluation = Evaluation(vc, orbit, self._cost(orbit), self._rows(vc, orbit))
            if self._layout is None:
                self._layout = RowLayout.of(evaluation.rows)
        self.evaluations += 1
        self._cache[key] = evaluation
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return evaluation

    @property
    def layout(self) -> RowLayout:
        """The stacked rows' layout (from the first x with an orbit).

        Raises:
            GaitDesignFailed: No x evaluated so far has an orbit.
        """
        if self._layout is None:
            raise GaitDesignFailed(
                f"robot '{self.robot.name}': no evaluated posture has a zero-dynamics orbit",
                "start from another gait (--start) or check the robot's legs (docs/hzd.md)",
                {"defined": 1.0},
            )
        return self._layout

    def rows(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Every constraint as rows that must be ≥ 0 (inequalities) or = 0 (names 'eq:').

        Where x has no orbit the only row is 'eq:defined' = −1.
        """
        return self.evaluate(x).rows

    def equalities(self, x: np.ndarray) -> np.ndarray:
        """c_eq(x) = 0: the 'eq:' rows stacked (:class:`RowLayout`; −1e3 where undefined)."""
        return self._stacked(x, equality=True)

    def inequalities(self, x: np.ndarray) -> np.ndarray:
        """c_in(x) ≥ 0: the other rows stacked (:class:`RowLayout`; −1e3 where undefined)."""
        return self._stacked(x, equality=False)

    def _stacked(self, x: np.ndarray, equality: bool) -> np.ndarray:
        evaluation, layout = self.evaluate(x), self.layout
        if evaluation.orbit is None:
            size = layout.equality_size if equality else layout.inequality_size
            return np.full(size, UNDEFINED_ROW)
        return layout.stack(evaluation.rows, equality)

    def _rows(self, vc: VirtualConstraints, orbit: Orbit) -> dict[str, np.ndarray]:
        """The named rows of one orbit (module docstring; NaN rows count as −1e3)."""
        st = self.settings
        weight = self.robot.total_mass_kg * self.robot.gravity_mps2
        fx, fz = orbit.ground_force_N.T
        ix, iz = orbit.front_impulse_Ns
        s = orbit.s
        with np.errstate(all="ignore"):
            speed = orbit.speed_mps if orbit.exists else 0.0
        q = np.array([self.coords.to_generalized(t, np.zeros(5))[0] for t in orbit.theta])
        joint_rows = (
            np.concatenate(
                [np.concatenate([q[:, i] - lo, hi - q[:, i]]) for i, lo, hi in self._limits]
            )
            - st.joint_margin_rad
        )
        interior = slice(1, -1)
        rows = {
            "eq:landing": np.array([orbit.swing_foot_m[-1, 1] / self.leg_length_m]),
            "eq:speed": np.array([speed / st.speed_mps - 1.0]),
            "forward motion": (orbit.zeta - st.min_zeta) / max(st.min_zeta, 1e-9),
            "restricted eigenvalue": np.array([orbit.restricted_eigenvalue,
                                               st.max_eigenvalue - orbit.restricted_eigenvalue]),
            "normal force": fz / weight - st.min_normal_force_fraction,
            "friction": np.concatenate([st.friction_design * fz - fx,
                                        st.friction_design * fz + fx]) / weight,
            "impact impulse": np.array([iz, st.friction_design * iz - ix,
                                        st.friction_design * iz + ix]),
            "rear foot lift-off": np.array([orbit.rear_foot_velocity_mps[1]
                                            - st.lift_velocity_mps]),
            "torque": np.concatenate([1.0 - np.abs(orbit.torque_Nm[:, i])
                                      / (st.torque_fraction * limit)
                                      for i, limit in enumerate(self.torque_limits_Nm)]),
            "joint limits": joint_rows,
            "clearance": (orbit.swing_foot_m[interior, 1]
                          - st.clearance_fraction * self.leg_length_m * 4 * s[interior]
                          * (1 - s[interior])) / self.leg_length_m,
            "decoupling condition": np.log10(st.max_condition) - np.log10(
                decoupling_conditions(self.coords, vc, s)),
            "mass denominator": np.sign(orbit.mass_denominator[0]) * orbit.mass_denominator
            / np.abs(orbit.mass_denominator).max() - 0.05,
        }  # fmt: skip
        if np.isfinite(st.landing_speed_ratio):
            bound, vx = st.landing_speed_ratio * st.speed_mps, orbit.landing_foot_velocity_mps[0]
            rows["landing foot speed"] = np.array([bound - vx, bound + vx]) / st.speed_mps
        if st.step_length_m is not None:  # an equality only when asked (a zero row is singular)
            rows["eq:step length"] = np.array([orbit.step_length_m / st.step_length_m - 1.0])
        return {name: np.nan_to_num(value, nan=-1e3, posinf=1e3, neginf=-1e3)
                for name, value in rows.items()}  # fmt: skip

    def _cost(self, orbit: Orbit) -> float:
        """∫‖u‖² dt / L, scaled by the motors' limits (1e3 where no walk exists)."""
        if not orbit.exists:
            return 1e3
        scale = float(np.sum(self.torque_limits_Nm**2))
        value = orbit.torque_cost() / scale
        return float(value) if np.isfinite(value) else 1e3

    def cost(self, x: np.ndarray) -> float:
        """f(x) = ∫‖u‖² dt / L, scaled by the motors' limits (1e3 where undefined)."""
        return self.evaluate(x).cost

    def violations(self, x: np.ndarray, tolerance: float = 1e-6) -> dict[str, float]:
        """{constraint: worst violation} of the stacked rows violated beyond ``tolerance``.

        Each stacked row of c_eq(x) and c_in(x) is named back by the layout.
        """
        if self.evaluate(x).orbit is None:
            return {"defined": 1.0}
        named = self.layout.named(self.equalities(x), self.inequalities(x))
        out = {}
        for name, row in named.items():
            worst = float(np.abs(row).max()) if name.startswith("eq:") else float(-row.min())
            if worst > tolerance:
                out[name.removeprefix("eq:")] = worst
        return out


def decoupling_conditions(
    coords: StanceCoordinates, constraints: VirtualConstraints, s: np.ndarray
) -> np.ndarray:
    """Condition numbers of the decoupling matrix A = J_y D⁻¹ B_a along the surface Θ(s)."""
    actuated = actuated_columns(coords)
    out = []
    for x in s:
        point = constraints.surface(float(x))
        outputs = constraints.outputs(point.theta, point.dtheta_ds)
        D = coords.evaluate(point.theta, np.zeros(5)).D
        out.append(np.linalg.cond(outputs.jacobian.dot(np.linalg.solve(D, actuated))))
    return np.array(out)


def land_exactly(problem: GaitProblem, x: np.ndarray) -> np.ndarray:
    """The variables x with θ⁻ moved (secant method) so that the foot lands exactly at s = 1.

    SLSQP meets the landing equality to its tolerance (~1e-8 m); a foot a few
    nanometres up lands before s = 1 and shifts the next step's state by ~1e-7, so
    the posture is made to land exactly (to 1e-14 m) before the gait is written.
    """

    def height(theta_minus: float) -> float:
        vc = problem.constraints_of(np.concatenate([[theta_minus], x[1:]]))
        end = vc.surface(1.0).theta
        return float(problem.coords.swing_foot(end, np.zeros(5))[0][1])

    a, b = float(x[0]), float(x[0]) + 1e-6
    ha, hb = height(a), height(b)
    for _ in range(20):
        if abs(hb) < 1e-14 or hb == ha:
            break
        a, b, ha = b, b - hb * (b - a) / (hb - ha), hb
        hb = height(b)
    return np.concatenate([[b], x[1:]])


def design_gait(
    robot: Robot,
    settings: DesignSettings,
    *,
    start: VirtualConstraints | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> HZDGait:
    """Solve the gait NLP for ``robot`` (module docstring).

    Args:
        robot: The robot.
        settings: Targets and margins.
        start: Virtual constraints to start from (default: :meth:`GaitProblem.initial_guess`).
        progress: Called as ``progress(iteration, cost)``.

    Raises:
        GaitDesignFailed: The solver stopped with a constraint violated (named, with
            the worst violation) or without converging.
    """
    problem = GaitProblem(robot, settings)
    x0 = problem.initial_guess() if start is None else problem.variables_of(start)
    if problem.evaluate(x0).orbit is None:
        raise GaitDesignFailed(
            f"HZD gait design for '{robot.name}': the start has no zero-dynamics orbit",
            "start from another gait (--start GAIT) or another speed; no gait was written",
            {"defined": 1.0},
        )
    constraints = [{"type": "eq", "fun": problem.equalities},
                   {"type": "ineq", "fun": problem.inequalities}]  # fmt: skip
    iteration = [0]

    def callback(x: np.ndarray) -> None:
        iteration[0] += 1
        if progress is not None:
            progress(iteration[0], problem.cost(x))

    result = minimize(problem.cost, x0, method="SLSQP", constraints=constraints,
                      callback=callback, options={"maxiter": settings.max_iterations,
                                                  "ftol": 1e-7})  # fmt: skip
    x = land_exactly(problem, result.x)
    violations = problem.violations(x)
    if violations or not result.success:
        worst = max(violations, key=violations.get) if violations else "none"  # type: ignore[arg-type]
        raise GaitDesignFailed(
            f"HZD gait design for '{robot.name}' at {settings.speed_mps} m/s did not converge"
            f" ({result.message}; {result.nit} iterations); violated: "
            + (", ".join(f"{k} by {v:.3g}" for k, v in violations.items()) or "none"),
            f"the worst is '{worst}': try a lower or higher --speed, more iterations,"
            " or relax its margin (DesignSettings); no gait was written",
            violations,
        )
    final = problem.evaluate(x)
    assert final.constraints is not None and final.orbit is not None  # no violation ⇒ defined
    return HZDGait(robot.name, final.constraints,
                   design_summary(robot, final.orbit, settings, int(result.nit)))  # fmt: skip


def design_summary(
    robot: Robot, orbit: Orbit, settings: DesignSettings, iterations: int
) -> dict[str, object]:
    """What a gait file's [design] table records: the orbit's figures and the settings."""
    return {
        "speed_mps": orbit.speed_mps,
        "step_length_m": orbit.step_length_m,
        "step_duration_s": orbit.step_duration_s,
        "torque_cost": orbit.torque_cost(),
        "cost_of_transport": orbit.cost_of_transport(robot.total_mass_kg, robot.gravity_mps2),
        "restricted_eigenvalue": orbit.restricted_eigenvalue,
        "peak_torque_Nm": np.abs(orbit.torque_Nm).max(axis=0).tolist(),
        "iterations": iterations,
        "settings": asdict(settings),
    }
