r"""Double-support torque allocation: commanded Tθ → minimum-norm joint torques u.

In double support the rear foot roots the chain (pre-swap labels) and the front
foot is held by the ground, with Jacobian J = ∂p_front/∂θ (2×5). The plant moves
under P Tθ (paper (43), P = I − L₁L₂), and P Jᵀ = 0: adding a generalized force
Jᵀν (ν ∈ R², a force at the front foot) to Tθ changes only how the ground
reaction splits between the feet, not the constrained motion. Five actuators for
three degrees of freedom leave that split free; bipedctl picks the joint
torques of least norm, with the rear ankle free (zero torque, as in the paper,
errata §4):

.. math::

    u^\star = \arg\min_u \|u\| \quad \text{s.t.} \quad
    B u = T_θ + J^T ν \ \text{for some } ν, \quad u_{\text{rear ankle}} = 0 .

Over the free actuators F (|F| = 5, or 4 if the robot's ankles are not actuated,
``spec.ankle_actuated``) this is min ½‖u_F‖² subject to B_F u_F + Jᵀν = Tθ with ν
free. Its optimality conditions give u_F = B_Fᵀ λ and one 7×7 linear system,

.. math::

    \begin{bmatrix} B_F B_F^T & J^T \\ J & 0 \end{bmatrix}
    \begin{bmatrix} λ \\ ν \end{bmatrix} =
    \begin{bmatrix} T_θ \\ 0 \end{bmatrix},

which is regular exactly when the free actuators and the front-foot force span the
five generalized directions (B_F B_Fᵀ is constant per stance). The allocation is a
simulator step shared by every controller; controllers only command Tθ.
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import numpy as np

from bipedctl.coordinates import StanceCoordinates
from bipedctl.errors import ControllerError
from bipedctl.linalg import solve

#: Relative residual above which Tθ is declared not realizable by the actuators.
_RESIDUAL_TOLERANCE = 1e-9


def allocate_double_support(
    coords: StanceCoordinates,
    theta: np.ndarray,
    T_theta: np.ndarray,
    *,
    jacobian: np.ndarray | None = None,
) -> np.ndarray:
    """Minimum-norm joint torques u (6, actuator order) with P B u = P Tθ.

    Args:
        coords: Stance coordinates rooted at the REAR foot (nominal or plant
            robot: B and J are kinematic, equal for both).
        theta: Paper coordinates [rad] (J depends on them).
        T_theta: Commanded generalized torque Tθ (5) [N·m].
        jacobian: Front-foot Jacobian J (2×5) [m/rad] if already evaluated at θ.

    Returns:
        u [N·m] in ``robot.actuator_names`` order; the rear ankle's entry is 0,
        and the front ankle's too if the robot's ankles are not actuated.

    Raises:
        ControllerError: Tθ has the wrong shape, or the free actuators cannot
            realize P Tθ (a robot whose legs are not two actuated segments).
    """
    T_theta = np.asarray(T_theta, dtype=float)
    if T_theta.shape != (5,):
        raise ControllerError(f"Tθ has shape {T_theta.shape}, expected (5,)")
    if jacobian is None:
        jacobian = coords.swing_foot(theta, np.zeros(5))[1]
    plan = _plan(coords)
    if _full_row_rank(jacobian):
        kkt = plan.kkt.copy()
        kkt[:5, 5:] = jacobian.T
        kkt[5:, :5] = jacobian
        try:
            return plan.torque_map.dot(solve(kkt, np.concatenate((T_theta, _ZERO_2)))[:5])
        except np.linalg.LinAlgError:
            pass  # singular: the free actuators do not span; the fallback says by how much
    return _least_norm_in_null_space(plan, jacobian, T_theta)


def _full_row_rank(jacobian: np.ndarray) -> bool:
    """Whether the two rows of J are independent (sin² of their angle above 1e-12)."""
    (xx, xz), (_, zz) = jacobian.dot(jacobian.T).tolist()
    return xx * zz - xz * xz > 1e-12 * xx * zz > 0.0


def _least_norm_in_null_space(plan: _Plan, jacobian: np.ndarray, T_theta: np.ndarray) -> np.ndarray:
    """The same allocation through ker J, for a degenerate J (straight legs) or actuators.

    With Z an orthonormal basis of ker J (rank-revealing SVD), the constraint is
    Zᵀ(B_F u_F − Tθ) = 0 and u_F its least-norm solution; raises if it has none.
    """
    _, singular, vt = np.linalg.svd(jacobian)
    rank = int(np.sum(singular > 1e-10 * max(1.0, float(singular.max()))))
    null_basis = vt[rank:].T
    reduced = null_basis.T @ plan.actuation
    target = null_basis.T @ T_theta
    u_free = np.linalg.lstsq(reduced, target, rcond=None)[0]
    residual = float(np.linalg.norm(reduced @ u_free - target))
    if not residual <= _RESIDUAL_TOLERANCE * max(1.0, float(np.abs(T_theta).max())):
        raise ControllerError(
            f"double-support torque cannot be realized (residual {residual:.3g} N·m)",
            "the free actuators must span the closed chain's three degrees of freedom",
        )
    u = np.zeros(plan.torque_map.shape[0])
    u[plan.free] = u_free
    return u


class _Plan(NamedTuple):
    """What the allocation needs of one StanceCoordinates, fixed per stance."""

    free: np.ndarray  # indices of the free actuators F
    actuation: np.ndarray  # B_F, 5×|F|
    kkt: np.ndarray  # 7×7 with B_F B_Fᵀ in the top-left block, zeros elsewhere
    torque_map: np.ndarray  # 6×5: u = (B_Fᵀ on the free rows, zero rows elsewhere) λ


_PLANS: weakref.WeakKeyDictionary[StanceCoordinates, _Plan] = weakref.WeakKeyDictionary()
_ZERO_2 = np.zeros(2)


def _plan(coords: StanceCoordinates) -> _Plan:
    plan = _PLANS.get(coords)
    if plan is None:
        free = free_actuators(coords)
        actuation = coords.actuation_matrix[:, free]
        kkt = np.zeros((7, 7))
        kkt[:5, :5] = actuation @ actuation.T
        torque_map = np.zeros((len(coords.robot.actuator_names), 5))
        torque_map[free] = actuation.T
        plan = _PLANS[coords] = _Plan(free, actuation, kkt, torque_map)
    return plan


def free_actuators(coords: StanceCoordinates) -> np.ndarray:
    """Actuators used in double support: all but the rear ankle (and the front one if unactuated).

    The front ankle is used only if ``robot.spec.ankle_actuated``.
    """
    names = coords.robot.actuator_names
    excluded = {f"{coords.stance}_ankle"}
    if not coords.robot.spec.ankle_actuated:
        excluded.add(f"{coords.swing}_ankle")
    return np.array([i for i, name in enumerate(names) if name not in excluded])
