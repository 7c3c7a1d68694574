r"""Poincaré maps of an HZD walk: restricted (zero dynamics) and full order.

**Restricted.** On the zero dynamics the step-to-step map of ζ = ṡ²/2 just after
the impact is affine, ζ⁺_{k+1} = κ²(Φ ζ⁺_k + Ψ) (:mod:`bipedctl.hzd.zero_dynamics`):
its one eigenvalue is λ_zd = κ²Φ.

**Full order.** P maps a post-impact state x⁺ = (θ⁺, θ̇⁺) (new stance coordinates)
to the next one: the closed loop D θ̈ + h = Tθ(θ, θ̇) under the ``hzd`` law on the
exact model, integrated (SciPy DOP853, tight tolerances) until the swing foot comes
down to the ground (after mid-step), then the impact map Δ. Its Jacobian is taken
by central differences around the fixed point x* of the designed orbit, and its
eigenvalues are reported. As the output gains grow, the eigenvalues other than
λ_zd shrink like exp(−ω T) and the largest tends to λ_zd (Westervelt, Grizzle &
Koditschek 2003); one is 0 (the impact's image is a lower-dimensional set).

Both maps use the left stance for every step: the gait is symmetric, and so are
the robots (the right stance's D and h are the left's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from bipedctl.compiled import core
from bipedctl.errors import BipedctlError, ConfigurationError
from bipedctl.hzd.hzd_gait import HZDGait
from bipedctl.hzd.impact import ImpactMap
from bipedctl.hzd.output_linearization import hzd_torque_function
from bipedctl.hzd.zero_dynamics import actuated_columns
from bipedctl.model import CompiledStanceCoordinates, Robot

#: What evaluates the model and the law: the compiled core's twins, or the Python reference.
BACKENDS = ("compiled", "python")


class StepFailed(BipedctlError):
    """The closed loop did not reach the next impact (the robot stalled or fell back)."""


@dataclass(frozen=True)
class Step:
    """One closed-loop step from a post-impact state.

    Attributes:
        t_s: Sample times [s].
        theta, dtheta: States at those times (len(t) × 5).
        y: Outputs at those times (len(t) × 4) [rad].
        post_impact: The next post-impact state (θ⁺, θ̇⁺) stacked (10).
        duration_s: Time to the impact [s].
    """

    t_s: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    y: np.ndarray
    post_impact: np.ndarray
    duration_s: float


class FullOrderMap:
    """P: post-impact state → next post-impact state under the ``hzd`` law, exact model.

    Args:
        robot: The robot (point feet).
        gait: Its HZD gait.
        kp_per_s2, kd_per_s: The law's output gains.
        rtol: Relative tolerance of the integration.
        backend: "compiled": the reduced model and the law's torque by their compiled
            twins (the Python reference, with a warning, where the core is not built);
            "python": the reference. They agree to rounding, far below ``rtol``.

    Raises:
        ConfigurationError: An unknown backend.
    """

    def __init__(self, robot: Robot, gait: HZDGait, kp_per_s2: float = 400.0,
                 kd_per_s: float = 40.0, rtol: float = 1e-11,
                 backend: str = "compiled") -> None:  # fmt: skip
        """Model pieces for the left stance."""
        if backend not in BACKENDS:
            raise ConfigurationError(f"backend {backend!r} is not one of {BACKENDS}",
                                     "use 'compiled' (the default) or 'python'")  # fmt: skip
        gait.check_robot(robot)
        self.gait = gait
        self.impact = ImpactMap(robot, "left")
        self.coords = self.impact.before
        self.actuated = actuated_columns(self.coords)
        self.gains = (kp_per_s2, kd_per_s)
        self.rtol = rtol
        self._max_duration_s = 5.0
        compiled = core() if backend == "compiled" else None
        if compiled is not None:
            self._evaluate = CompiledStanceCoordinates(robot, "left", compiled).evaluate
        else:
            self._evaluate = self.coords.evaluate
        self._torque = hzd_torque_function(gait.constraints, compiled is not None)

    def _rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        theta, dtheta = x[:5], x[5:]
        state = self._evaluate(theta, dtheta)
        T_theta, *_ = self._torque(self.actuated, theta, dtheta, state.D, state.h, *self.gains,
                                   np.inf)  # fmt: skip
        return np.concatenate([dtheta, np.linalg.solve(state.D, T_theta - state.h)])

    def _landing(self, t: float, x: np.ndarray) -> float:
        """Swing-foot height [m] once past mid-step (before it: +1, no event)."""
        if self.gait.constraints.phase(x[:5]) < 0.5:
            return 1.0
        return float(self.coords.swing_foot(x[:5], x[5:])[0][1])

    def step(self, post_impact: np.ndarray, samples: int = 0) -> Step:
        """Integrate one step from ``post_impact`` = (θ⁺, θ̇⁺); ``samples`` dense outputs.

        Raises:
            StepFailed: No impact within 5 s.
        """

        def landing(t: float, x: np.ndarray) -> float:
            return self._landing(t, x)

        landing.terminal = True  # type: ignore[attr-defined]
        landing.direction = -1  # type: ignore[attr-defined]
        solution = solve_ivp(self._rhs, (0.0, self._max_duration_s), np.asarray(post_impact),
                             method="DOP853", rtol=self.rtol, atol=self.rtol * 1e-2,
                             events=landing, dense_output=samples > 0)  # fmt: skip
        if solution.status != 1:
            raise StepFailed(
                f"no impact within {self._max_duration_s} s from this state ({solution.message})",
                "start closer to the gait's orbit (the robot stalled or fell back)",
            )
        duration = float(solution.t_events[0][0])
        x_minus = solution.y_events[0][0]
        after = self.impact(x_minus[:5], x_minus[5:])
        t = np.linspace(0.0, duration, samples) if samples else np.array([0.0, duration])
        states = solution.sol(t).T if samples else np.vstack([post_impact, x_minus])
        y = np.array([self.gait.constraints.outputs(x[:5], x[5:]).y for x in states])
        return Step(t, states[:, :5], states[:, 5:], y,
                    np.concatenate([after.theta_plus, after.dtheta_plus]), duration)  # fmt: skip

    def __call__(self, post_impact: np.ndarray) -> np.ndarray:
        """P(x⁺)."""
        return self.step(post_impact).post_impact

    def jacobian(self, x: np.ndarray, epsilon: float = 1e-6) -> np.ndarray:
        """∂P/∂x at x by central differences (10×10)."""
        columns = []
        for i in range(len(x)):
            dx = np.zeros(len(x))
            dx[i] = epsilon
            columns.append((self(x + dx) - self(x - dx)) / (2.0 * epsilon))
        return np.column_stack(columns)


@dataclass(frozen=True)
class StabilityReport:
    """What ``bipedctl hzd check`` prints.

    Attributes:
        restricted_eigenvalue: λ_zd of the restricted map.
        full_order_eigenvalues: The full-order map's eigenvalues, by decreasing magnitude.
        fixed_point_residual: ‖P(x*) − x*‖∞ at the designed orbit's x*.
        fixed_point: x* = (θ⁺, θ̇⁺).
    """

    restricted_eigenvalue: float
    full_order_eigenvalues: np.ndarray
    fixed_point_residual: float
    fixed_point: np.ndarray

    @property
    def stable(self) -> bool:
        """Every full-order eigenvalue inside the unit circle."""
        return bool(np.abs(self.full_order_eigenvalues).max() < 1.0)


def stability(robot: Robot, gait: HZDGait, kp_per_s2: float = 400.0,
              kd_per_s: float = 40.0, backend: str = "compiled") -> StabilityReport:  # fmt: skip
    """Both Poincaré maps of ``gait`` on ``robot`` around its designed fixed point.

    ``backend`` is :class:`FullOrderMap`'s.
    """
    orbit = gait.orbit(robot)
    x_star = np.concatenate([orbit.theta_plus, orbit.dtheta_plus])
    full = FullOrderMap(robot, gait, kp_per_s2, kd_per_s, backend=backend)
    residual = float(np.abs(full(x_star) - x_star).max())
    eigenvalues = np.linalg.eigvals(full.jacobian(x_star))
    order = np.argsort(-np.abs(eigenvalues))
    return StabilityReport(orbit.restricted_eigenvalue, eigenvalues[order], residual, x_star)
