r"""Actuation: the controller's Tθ → joint torques u the motors apply.

Controllers command the generalized torque Tθ (paper coordinates); the motors
apply u (``robot.actuator_names``: hips, knees, ankles; an ankle torque is the
torque about +y on the shank, from the ground for a point foot, from the foot for
a foot body), with Tθ = B u (``StanceCoordinates.actuation_matrix``). This module
is the paper-literal path from one to the other:

* **Single support** (:func:`single_support_torques`): hips, knees and the
  stance ankle are five actuators for five degrees of freedom, so u is B's
  5×5 restriction inverted (errata §2: u_ankle = Σ σ_i Tθ_i for the seed robot).
  The swing ankle is not the controller's: a swing foot body is held level by
  :func:`foot_servo_torques`, a point swing foot takes no torque.
* **Double support** (:func:`allocate_double_support`): the minimum-norm split
  below, with the rear ankle free.
* **Motors** (:func:`saturate`): every torque clipped to its limit.

Double support. The rear foot roots the chain (pre-swap labels) and the front
foot is held by the ground, with Jacobian J = ∂p_front/∂θ (2×5). The plant moves
under P Tθ (paper (43), P = I − L₁L₂), and P Jᵀ = 0: adding a generalized force
Jᵀν (ν ∈ R², a force at the front foot) to Tθ changes only how the ground
reaction splits between the feet, not the constrained motion. Five actuators for
three degrees of freedom leave that split free; the paper-literal allocation
picks the joint torques of least norm, with the rear ankle free (zero torque, as
in the paper, errata §4):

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
five generalized directions (B_F B_Fᵀ is constant per stance). Nothing here asks
whether the ground can deliver the split: the feasibility layer does.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from bipedctl.errors import ActuationError, ConfigurationError, ControllerError
from bipedctl.model.linalg import solve

if TYPE_CHECKING:
    from bipedctl.model.coordinates import StanceCoordinates

#: Relative residual above which Tθ is declared not realizable by the actuators.
_RESIDUAL_TOLERANCE = 1e-9
#: A stance-ankle torque without a motor above this fraction of max(1, |Tθ|) is refused.
ANKLE_TOLERANCE = 1e-9
#: J's rows count as independent when sin² of their angle exceeds this.
ROW_RANK_TOLERANCE = 1e-12


def single_support_torques(
    coords: StanceCoordinates, T_theta: np.ndarray, swing_ankle_Nm: float = 0.0
) -> np.ndarray:
    """Joint torques u (6) producing Tθ in single support, the swing ankle's torque given.

    Solves the 5×5 system B_F u_F = Tθ − B_swing u_swing over hips, knees and the
    stance ankle (u1 = Σ σ_i Tθ_i for the seed robot with a point swing foot): the
    swing ankle's torque (a foot body's servo, :class:`FootServo`; 0 for a point
    foot) also acts on the swing shank, and the other motors make up for it.

    Raises:
        ConfigurationError: Tθ is not 5 numbers.
        ActuationError: The robot has no ankle motor and Tθ needs a stance-ankle torque.
    """
    T_theta = np.asarray(T_theta, dtype=float)
    if T_theta.shape != (5,):
        raise ConfigurationError(f"Tθ has shape {T_theta.shape}, expected (5,)")
    plan = single_support_plan(coords)
    if swing_ankle_Nm:
        u = plan.torque_map.dot(T_theta - plan.swing_column * swing_ankle_Nm)
        u[plan.swing_ankle] = swing_ankle_Nm
    else:
        u = plan.torque_map.dot(T_theta)
    if plan.ankle_actuated:
        return u
    ankle = u[plan.stance_ankle]
    if abs(ankle) > ANKLE_TOLERANCE * max(1.0, abs(T_theta).max()):
        robot = coords.robot
        raise ActuationError(
            f"robot '{robot.name}' has no ankle motor (spec ankle_actuated = false) but"
            f" this Tθ needs {ankle:.4g} N·m at the {coords.stance} ankle in single support",
            "a fully actuated control law cannot run on it as is: set"
            " virtual_ankle_torque = true under [plant] in the scenario to accept a virtual"
            " ankle torque (docs/robots.md), or use an underactuated controller",
        )
    u[plan.stance_ankle] = 0.0  # no motor: exactly nothing, not the map's rounding
    return u


class _SSPPlan(NamedTuple):
    torque_map: np.ndarray  # 6×5: u = U Tθ, zero row for the swing ankle
    stance_ankle: int
    swing_ankle: int
    swing_column: np.ndarray  # B's swing-ankle column
    ankle_actuated: bool


_SSP_PLANS: weakref.WeakKeyDictionary[StanceCoordinates, _SSPPlan] = weakref.WeakKeyDictionary()


def single_support_plan(coords: StanceCoordinates) -> _SSPPlan:
    """Single support's maps for one stance, built once: u = U Tθ, the swing ankle's column."""
    plan = _SSP_PLANS.get(coords)
    if plan is None:
        names = coords.robot.actuator_names
        columns = [i for i, name in enumerate(names) if name != f"{coords.swing}_ankle"]
        torque_map = np.zeros((len(names), 5))
        torque_map[columns] = np.linalg.inv(coords.actuation_matrix[:, columns])
        swing = names.index(f"{coords.swing}_ankle")
        plan = _SSP_PLANS[coords] = _SSPPlan(
            torque_map, names.index(f"{coords.stance}_ankle"), swing,
            coords.actuation_matrix[:, swing], coords.robot.spec.ankle_actuated,
        )  # fmt: skip
    return plan


def allocate_double_support(
    coords: StanceCoordinates,
    theta: np.ndarray,
    T_theta: np.ndarray,
    *,
    jacobian: np.ndarray | None = None,
    free: tuple[int, ...] | None = None,
) -> np.ndarray:
    """Minimum-norm joint torques u (6, actuator order) with P B u = P Tθ.

    Args:
        coords: Stance coordinates rooted at the REAR foot (nominal or plant
            robot: B and J are kinematic, equal for both).
        theta: Paper coordinates [rad] (J depends on them).
        T_theta: Commanded generalized torque Tθ (5) [N·m].
        jacobian: Front-foot Jacobian J (2×5) [m/rad] if already evaluated at θ.
        free: The actuators to use (indices); default :func:`free_actuators`, the
            paper's choice with the rear ankle free.

    Returns:
        u [N·m] in ``robot.actuator_names`` order, zero outside ``free``: by
        default the rear ankle's entry, and the front ankle's too if the robot's
        ankles are not actuated.

    Raises:
        ControllerError: Tθ has the wrong shape, or the free actuators cannot
            realize P Tθ (a robot whose legs are not two actuated segments).
    """
    T_theta = np.asarray(T_theta, dtype=float)
    if T_theta.shape != (5,):
        raise ControllerError(f"Tθ has shape {T_theta.shape}, expected (5,)")
    if jacobian is None:
        jacobian = coords.swing_foot(theta, np.zeros(5))[1]
    plan = _plan(coords, free)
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
    """Whether the two rows of J are independent (sin² of their angle above the tolerance)."""
    (xx, xz), (_, zz) = jacobian.dot(jacobian.T).tolist()
    return xx * zz - xz * xz > ROW_RANK_TOLERANCE * xx * zz > 0.0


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


_PLANS: weakref.WeakKeyDictionary[StanceCoordinates, dict[tuple[int, ...] | None, _Plan]] = (
    weakref.WeakKeyDictionary()
)
_ZERO_2 = np.zeros(2)


def double_support_plan(coords: StanceCoordinates) -> _Plan:
    """Double support's allocation for one stance over the paper's actuators, built once."""
    return _plan(coords, None)


def _plan(coords: StanceCoordinates, free: tuple[int, ...] | None) -> _Plan:
    plans = _PLANS.setdefault(coords, {})
    plan = plans.get(free)
    if plan is None:
        columns = free_actuators(coords) if free is None else np.array(free)
        actuation = coords.actuation_matrix[:, columns]
        kkt = np.zeros((7, 7))
        kkt[:5, :5] = actuation @ actuation.T
        torque_map = np.zeros((len(coords.robot.actuator_names), 5))
        torque_map[columns] = actuation.T
        plan = plans[free] = _Plan(columns, actuation, kkt, torque_map)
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


# -- the motors ------------------------------------------------------------------------


def saturate(u: np.ndarray, limits_Nm: np.ndarray) -> np.ndarray:
    """U clipped to ±limit per actuator: what the motors deliver [N·m]."""
    return np.clip(u, -limits_Nm, limits_Nm)
