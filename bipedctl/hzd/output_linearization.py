r"""Input–output linearisation of virtual constraints: the torque that drives y to zero.

With the outputs y = H₀θ − h_d(s), ÿ = J_y θ̈ − h_d''(s) ṡ² and the model
D θ̈ + h = B_a u (B_a: the hip and knee columns of Tθ = B u),

.. math:: \ddot y = \underbrace{J_y D^{-1} B_a}_{A(θ)} u - J_y D^{-1} h - h_d''\dot s^2,
          \qquad u = A^{-1}\left(v + J_y D^{-1} h + h_d''\dot s^2\right),
          \qquad v = -K_p y - K_d \dot y,

so ÿ + K_d ẏ + K_p y = 0 on the model. A is the decoupling matrix. The ``hzd``
law (:mod:`bipedctl.controllers.hzd`) and the full-order Poincaré map
(:mod:`bipedctl.hzd.poincare`) share this function; a loop on the compiled core
gives the law its compiled twin (:class:`CompiledHzdTorque`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from bipedctl.compiled import core
from bipedctl.errors import ControllerError
from bipedctl.model.linalg import solve

if TYPE_CHECKING:
    from bipedctl.hzd.virtual_constraints import VirtualConstraints

#: (Tθ, y, ẏ, cond(A)) of the law at one state.
HzdTorque = tuple[np.ndarray, np.ndarray, np.ndarray, float]


def hzd_torque(
    constraints: VirtualConstraints,
    actuated: np.ndarray,
    theta: np.ndarray,
    dtheta: np.ndarray,
    D: np.ndarray,
    h: np.ndarray,
    kp_per_s2: float,
    kd_per_s: float,
    max_condition: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Tθ = B_a u of the law (module docstring), with y, ẏ and cond(A).

    Args:
        constraints: The virtual constraints.
        actuated: B_a (5×4).
        theta: θ [rad].
        dtheta: θ̇ [rad/s].
        D: The model's D(θ) [kg·m²].
        h: The model's h(θ, θ̇) [N·m].
        kp_per_s2: Output stiffness K_p [1/s²].
        kd_per_s: Output damping K_d [1/s].
        max_condition: Largest cond(A) accepted.

    Raises:
        ControllerError: cond(A) > ``max_condition`` (a singular decoupling matrix).
    """
    out = constraints.outputs(theta, dtheta)
    decoupling = out.jacobian.dot(solve(D, actuated))
    condition = _condition_number(decoupling)
    check_condition(out.s, condition, max_condition)
    v = -kp_per_s2 * out.y - kd_per_s * out.dy
    u = np.linalg.solve(decoupling, v + out.jacobian.dot(solve(D, h)) - out.drift)
    return actuated.dot(u), out.y, out.dy, condition


def check_condition(s: float, condition: float, max_condition: float) -> None:
    """Refuse a decoupling matrix A whose condition number exceeds ``max_condition``.

    Raises:
        ControllerError: cond(A) > ``max_condition`` (or not a number), naming s.
    """
    if not condition <= max_condition:
        raise ControllerError(
            f"hzd: the decoupling matrix is singular at s = {s:.3f} (condition number"
            f" {condition:.3g} > max_condition = {max_condition:g})",
            "the outputs cannot be driven by the hips and knees here: redesign the gait"
            " (`bipedctl hzd design`, which keeps the condition bounded along the orbit)"
            " or start the robot closer to it",
        )


#: The law's torque of one gait's constraints: (B_a, θ, θ̇, D, h, K_p, K_d, max cond) → HzdTorque.
HzdTorqueFunction = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float, float], HzdTorque
]


class CompiledHzdTorque:
    """:func:`hzd_torque` of one gait's constraints in the compiled core (``cpp/hzd.cpp``).

    The same operations in the same order; D⁻¹ and A⁻¹ by LU with partial pivoting
    (LAPACK's gesv in the reference) and cond(A) from Jacobi singular values (LAPACK's
    gesdd), so Tθ, y, ẏ and cond(A) agree to rounding. Where cond(A) is not finite (A
    exactly singular) the reference answers, raising what it raises.

    Args:
        constraints: The gait's virtual constraints, handed to the core once.
    """

    def __init__(self, constraints: VirtualConstraints) -> None:
        """Hand H₀, c, θ⁺, δ and the Bézier coefficients to the compiled core."""
        compiled = core()
        assert compiled is not None, "use_compiled_core(True) is said only by a compiled loop"
        self.constraints = constraints
        self._core = compiled.VirtualConstraints(
            constraints.output_matrix, constraints.phase_weights,
            float(constraints.theta_plus_rad), constraints.phase_span_rad,
            constraints.bezier.alpha,
        )  # fmt: skip

    def __call__(
        self,
        actuated: np.ndarray,
        theta: np.ndarray,
        dtheta: np.ndarray,
        D: np.ndarray,
        h: np.ndarray,
        kp_per_s2: float,
        kd_per_s: float,
        max_condition: float = np.inf,
    ) -> HzdTorque:
        """:func:`hzd_torque` (the same arguments after ``constraints``), compiled."""
        T_theta, y, dy, condition, s = self._core.torque(actuated, theta, dtheta, D, h,
                                                         kp_per_s2, kd_per_s)  # fmt: skip
        if not math.isfinite(condition):
            return hzd_torque(self.constraints, actuated, theta, dtheta, D, h, kp_per_s2,
                              kd_per_s, max_condition)  # fmt: skip
        check_condition(s, condition, max_condition)
        return T_theta, y, dy, condition


def hzd_torque_function(constraints: VirtualConstraints, compiled: bool) -> HzdTorqueFunction:
    """The law's torque of ``constraints``: :class:`CompiledHzdTorque` or the reference."""
    if compiled:
        return CompiledHzdTorque(constraints)
    return partial(hzd_torque, constraints)


def _condition_number(matrix: np.ndarray) -> float:
    """cond₂ = σ_max/σ_min, as ``np.linalg.cond`` computes it, without its per-call overhead.

    The same singular values (``svd``) and the same division; σ_min = 0 gives ∞, as there.
    """
    singular_values = np.linalg.svd(matrix, compute_uv=False)
    smallest = float(singular_values[-1])
    return float(singular_values[0]) / smallest if smallest > 0.0 else math.inf
