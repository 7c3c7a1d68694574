r"""Virtual constraints y = H₀θ − h_d(s(θ)) and their constraint surface.

In paper coordinates θ (five absolute link angles rooted at the stance foot,
docs/model.md) a point-foot biped has four actuators (hips, knees) and one
unactuated degree of freedom. Four outputs are driven to zero,

.. math:: y = H_0 θ - h_d(s), \qquad s(θ) = \frac{c θ - θ^+}{θ^- - θ^+},

with H₀ (4×5) and the phase weights c (1×5) stacked into an invertible
H = [H₀; c]; h_d is a Bézier polynomial (:mod:`bipedctl.hzd.bezier`) and s a
phase variable that must increase monotonically from 0 (just after the impact,
cθ = θ⁺) to 1 (just before it, cθ = θ⁻). Its derivatives along a motion are

.. math:: \dot y = J_y \dot θ, \quad J_y = H_0 - h_d'(s)\, c / δ, \quad
          \ddot y = J_y \ddot θ - h_d''(s)\, \dot s^2, \quad \dot s = c\dot θ / δ,

with δ = θ⁻ − θ⁺. The surface y = 0 is the curve θ = Θ(s) = H⁻¹ [h_d(s); θ⁺ + sδ],
and a motion on it has θ̇ = Θ'(s) ṡ, θ̈ = Θ'(s) s̈ + Θ''(s) ṡ² with
Θ' = H⁻¹ [h_d'(s); δ], Θ'' = H⁻¹ [h_d''(s); 0].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bipedctl.errors import ConfigurationError
from bipedctl.hzd.bezier import Bezier


class Outputs(NamedTuple):
    """The outputs at one state.

    Attributes:
        y: H₀θ − h_d(s) [rad] (4).
        dy: ẏ [rad/s] (4).
        jacobian: J_y = ∂y/∂θ (4×5).
        drift: −h_d''(s) ṡ², so that ÿ = J_y θ̈ + drift [rad/s²] (4).
        s: The phase [-].
        ds: Its rate ṡ [1/s].
    """

    y: np.ndarray
    dy: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray
    s: float
    ds: float


class SurfacePoint(NamedTuple):
    """Θ(s), Θ'(s), Θ''(s): the constraint surface's curve and its derivatives."""

    theta: np.ndarray
    dtheta_ds: np.ndarray
    d2theta_ds2: np.ndarray


@dataclass(frozen=True)
class VirtualConstraints:
    """Outputs y = H₀θ − h_d(s) with a linear phase variable (module docstring).

    Attributes:
        output_matrix: H₀, 4×5.
        phase_weights: c, 5.
        theta_plus_rad: cθ at the start of the step (s = 0) [rad].
        theta_minus_rad: cθ at its end (s = 1) [rad].
        bezier: h_d, 4 outputs.
    """

    output_matrix: np.ndarray
    phase_weights: np.ndarray
    theta_plus_rad: float
    theta_minus_rad: float
    bezier: Bezier

    def __post_init__(self) -> None:
        """Check shapes, that H = [H₀; c] is invertible and that the phase range is not empty."""
        h0 = np.array(self.output_matrix, dtype=float)
        c = np.array(self.phase_weights, dtype=float)
        if h0.shape != (4, 5) or c.shape != (5,) or self.bezier.alpha.shape[0] != 4:
            raise ConfigurationError(
                f"virtual constraints need H₀ 4×5, c of 5 and 4 Bézier rows; got {h0.shape},"
                f" {c.shape}, {self.bezier.alpha.shape[0]}",
                "one output per actuator (hips and knees) and one phase variable",
            )
        stacked = np.vstack([h0, c])
        if np.linalg.cond(stacked) > 1e8:
            raise ConfigurationError(
                "H = [H₀; c] is singular: the outputs and the phase variable do not determine θ",
                "choose a phase variable that is not a combination of the outputs",
            )
        delta = float(self.theta_minus_rad) - float(self.theta_plus_rad)
        if not abs(delta) > 1e-9:
            raise ConfigurationError(
                f"the phase range θ⁺ = {self.theta_plus_rad} … θ⁻ = {self.theta_minus_rad} rad"
                " is empty",
                "the stance leg must sweep an angle over the step (a step length > 0)",
            )
        for array in (h0, c):
            array.setflags(write=False)
        object.__setattr__(self, "output_matrix", h0)
        object.__setattr__(self, "phase_weights", c)
        object.__setattr__(self, "_H_inv", np.linalg.inv(stacked))
        object.__setattr__(self, "_delta", delta)

    @property
    def phase_span_rad(self) -> float:
        """δ = θ⁻ − θ⁺ [rad]."""
        return float(self._delta)  # type: ignore[attr-defined]

    def phase(self, theta: np.ndarray) -> float:
        """s(θ) = (cθ − θ⁺)/δ."""
        return float((self.phase_weights.dot(theta) - self.theta_plus_rad) / self.phase_span_rad)

    def outputs(self, theta: np.ndarray, dtheta: np.ndarray) -> Outputs:
        """y, ẏ, J_y and the drift of ÿ at (θ, θ̇) (module docstring)."""
        delta = self.phase_span_rad
        s = self.phase(theta)
        ds = float(self.phase_weights.dot(dtheta) / delta)
        slope = self.bezier.derivative(s)
        # slope ⊗ c by broadcasting: np.outer's products, without its per-call overhead
        jacobian = self.output_matrix - slope[:, None] * self.phase_weights / delta
        y = self.output_matrix.dot(theta) - self.bezier.value(s)
        drift = -self.bezier.second_derivative(s) * ds**2
        return Outputs(y, jacobian.dot(dtheta), jacobian, drift, s, ds)

    def surface(self, s: float) -> SurfacePoint:
        """Θ(s), Θ'(s), Θ''(s) of the surface y = 0."""
        h_inv = self._H_inv  # type: ignore[attr-defined]
        b = self.bezier
        theta = h_inv.dot(np.append(b.value(s), self.theta_plus_rad + s * self.phase_span_rad))
        first = h_inv.dot(np.append(b.derivative(s), self.phase_span_rad))
        second = h_inv.dot(np.append(b.second_derivative(s), 0.0))
        return SurfacePoint(theta, first, second)
