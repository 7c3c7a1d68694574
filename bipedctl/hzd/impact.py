r"""The impact map of a step, in paper coordinates, and the HZD invariance it imposes.

At touchdown the swing foot strikes the ground and the stance foot leaves it
without interaction (the impact model of Westervelt, Grizzle & Koditschek 2003):
the plastic impact of the landing foot alone,

.. math:: M (v^+ - v^-) = J_f^T Λ_f, \qquad J_f v^+ = 0,

with J_f the x, z rows of the landing foot (:meth:`bipedctl.plant.IdealPlant.impact`
with that one foot, the function the simulator calls), and the legs then swap
roles: in the new stance coordinates θ⁺ = T_switch θ⁻ and θ̇⁺ = Δ(θ⁻) θ̇⁻, linear
in θ̇⁻. For that to be physical the landing foot's impulse must press (Λ_z > 0)
inside the friction cone and the former stance foot must leave the ground
(its vertical velocity after the impact > 0); otherwise the ground would have had
to pull it down, and the gait design refuses the posture. (The ideal plant's other
impact, both feet held, is the right one when the rear foot's velocity would point
into the ground; an HZD gait is designed so that it does not.)

**HZD invariance.** For the constraint surface to be invariant through the impact,
the post-impact state must again satisfy y = 0 and ẏ = 0. On the surface θ̇⁻ =
Θ'(1) ṡ⁻, so θ̇⁺ = Δ(θ⁻) Θ'(1) ṡ⁻ =: w⁺ ṡ⁻, and with the Bézier end properties

.. math:: α_0 = H_0 θ^+, \qquad θ^+_c = c θ^+, \qquad
          α_1 = α_0 + \frac{δ}{M} \frac{H_0 w^+}{c\, w^+},

(Westervelt, Grizzle & Koditschek 2003, the conditions on the first two
coefficient columns), and the phase rate jumps by ṡ⁺ = κ ṡ⁻, κ = (c w⁺)/δ.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bipedctl.errors import ConfigurationError
from bipedctl.hzd.bezier import Bezier
from bipedctl.hzd.virtual_constraints import VirtualConstraints
from bipedctl.model import SIDES, Robot
from bipedctl.model.coordinates import StanceCoordinates
from bipedctl.plant.ideal import IdealPlant


class ImpactResult(NamedTuple):
    """The double impact at one pre-impact state.

    Attributes:
        theta_plus: θ after the impact, new stance coordinates [rad].
        dtheta_plus: θ̇ after it [rad/s].
        front_impulse_Ns: The landing (front) foot's impulse (x, z) [N·s].
        rear_foot_velocity_mps: The former stance foot's velocity after the impact
            (x, z) [m/s]; it must point up (z > 0) for it to leave the ground.
    """

    theta_plus: np.ndarray
    dtheta_plus: np.ndarray
    front_impulse_Ns: np.ndarray
    rear_foot_velocity_mps: np.ndarray


class ImpactMap:
    """Δ: pre-impact (θ⁻, θ̇⁻) in ``stance`` coordinates → post-impact, legs swapped.

    Args:
        robot: The robot (point feet).
        stance: The stance side before the impact.

    Attributes:
        before, after: Stance coordinates before the impact and after the legs swap.
    """

    def __init__(self, robot: Robot, stance: str = "left") -> None:
        """Build both stance coordinates and a plant to apply the impact with."""
        self.robot = robot
        self.before = StanceCoordinates(robot, stance)
        self.after = StanceCoordinates(robot, self.before.swing)
        self._plant = IdealPlant(robot)

    def __call__(self, theta_minus: np.ndarray, dtheta_minus: np.ndarray) -> ImpactResult:
        """The impact from (θ⁻, θ̇⁻): new coordinates, the landing impulse, the rear foot's rate."""
        q, v = self.before.to_generalized(theta_minus, dtheta_minus)
        landing = self.before.swing
        v_plus, impulses = self._plant.impact(q, v, (landing,))
        theta_plus, dtheta_plus = self.after.from_generalized(q, v_plus)
        _, jacobian, _ = self.after.swing_foot(theta_plus, dtheta_plus)
        return ImpactResult(
            theta_plus,
            dtheta_plus,
            impulses[SIDES.index(landing)].copy(),
            jacobian.dot(dtheta_plus),
        )


def invariant_constraints(
    impact: ImpactMap,
    output_matrix: np.ndarray,
    phase_weights: np.ndarray,
    theta_minus_rad: float,
    alpha_tail: np.ndarray,
) -> VirtualConstraints:
    """Virtual constraints whose surface the impact maps into itself (module docstring).

    Args:
        impact: The impact map.
        output_matrix: H₀ (4×5).
        phase_weights: c (5).
        theta_minus_rad: cθ at the end of the step [rad].
        alpha_tail: Bézier columns α_2 … α_M (4 × (M − 1)); α_0 and α_1 follow.

    Raises:
        ConfigurationError: The impact leaves the phase variable at rest (c w⁺ = 0),
            so no surface through it can be invariant.
    """
    alpha_tail = np.asarray(alpha_tail, dtype=float)
    degree = alpha_tail.shape[1] + 1
    h = np.vstack([output_matrix, phase_weights])
    h_inv = np.linalg.inv(h)
    theta_minus = h_inv.dot(np.append(alpha_tail[:, -1], theta_minus_rad))
    theta_plus_config = impact.after.from_generalized(
        *impact.before.to_generalized(theta_minus, np.zeros(5))
    )[0]
    theta_plus_rad = float(phase_weights.dot(theta_plus_config))
    delta = theta_minus_rad - theta_plus_rad
    slope_end = degree * (alpha_tail[:, -1] - alpha_tail[:, -2])
    dtheta_minus_unit = h_inv.dot(np.append(slope_end, delta))
    after = impact(theta_minus, dtheta_minus_unit)
    phase_rate = float(phase_weights.dot(after.dtheta_plus))
    if not abs(phase_rate) > 1e-12:
        raise ConfigurationError(
            "the impact stops the phase variable (c θ̇⁺ = 0): no invariant surface exists",
            "choose another phase variable or another pre-impact posture",
        )
    alpha_0 = output_matrix.dot(after.theta_plus)
    alpha_1 = alpha_0 + delta / degree * output_matrix.dot(after.dtheta_plus) / phase_rate
    alpha = np.column_stack([alpha_0, alpha_1, alpha_tail])
    return VirtualConstraints(output_matrix, phase_weights, theta_plus_rad, theta_minus_rad,
                              Bezier(alpha))  # fmt: skip
