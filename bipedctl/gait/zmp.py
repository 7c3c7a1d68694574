r"""Zero-moment point (ZMP) of a planar biped: contact-force and whole-body forms.

**Contact-force form.** With ground forces F_i = (F_x, F_z) at feet (x_i, z_i)
and ground moments u_i about +y about those points (a point foot's ankle torque,
applied by the ground to the shank; a sole's contact forces' moment about the
ankle), the moment about +y of the ground reaction about the ground point (p, 0),
:math:`\sum_i [z_i F_{x,i} - (x_i - p) F_{z,i} + u_i]`, vanishes at

.. math:: p = \frac{\sum_i (x_i F_{z,i} - z_i F_{x,i} - u_i)}{\sum_i F_{z,i}},

which for one point foot on the ground (z = 0) is the ankle-torque form
p = x_foot − u_ankle / F_z. The feet of the paper are massless points; the
sole used to judge the ZMP is the spec's (``[sole]``), an assumption stated there.

**Whole-body form.** The ground reaction follows from the motion alone. With
total mass m, centre of mass c, gravity g (``model.gravity``, (0, −9.81) in x–z)
and L̇_y the rate of the angular momentum about the COM (Pinocchio's centroidal
momentum rate ``data.dhg``, world axes), Newton and Euler about the COM give

.. math:: f = m(\ddot c - g), \qquad
          \dot L_y = \sum_i [(z_i - c_z) F_{x,i} - (x_i - c_x) F_{z,i} + u_i],

and the moment of the ground reaction about (p, 0) is
:math:`\dot L_y + c_z f_x - (c_x - p) f_z`, zero at

.. math:: p = c_x - \frac{c_z f_x + \dot L_y}{f_z}.

Both forms agree whenever the only external loads are gravity, the foot forces
and the ankle torques (tested to ~1e-10 m on random states, one and two feet).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bipedctl.model import Robot
from bipedctl.robot.spec import SoleSpec

_XZ = slice(0, 3, 2)
#: Index of the y component of the angular part of a Pinocchio force (linear first).
_ANGULAR_Y = 4
#: A normal force below this fraction of the weight counts as no support.
_NO_SUPPORT_FRACTION = 1e-9


def zmp_x(
    feet_position_m: np.ndarray,
    forces_N: np.ndarray,
    moments_Nm: np.ndarray,
    in_contact: np.ndarray,
) -> np.ndarray:
    """ZMP x [m] of each sample (NaN where no normal force acts).

    Args:
        feet_position_m: (N, 2, 2) world (x, z) of each foot frame (ankle).
        forces_N: (N, 2, 2) ground force (x, z) on each foot.
        moments_Nm: (N, 2) ground moment about +y on each foot about its foot frame
            (a point foot: its ankle torque).
        in_contact: (N, 2) whether each foot is on the ground.
    """
    fx, fz = forces_N[..., 0] * in_contact, forces_N[..., 1] * in_contact
    x, z = feet_position_m[..., 0], feet_position_m[..., 1]
    moment = (x * fz - z * fx - moments_Nm * in_contact).sum(axis=1)
    total = fz.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, moment / total, np.nan)


def support_interval_m(
    feet_x_m: np.ndarray, in_contact: np.ndarray, sole: SoleSpec
) -> tuple[np.ndarray, np.ndarray]:
    """(heel, toe) x [m] of the support polygon of each sample: hull of the soles down."""
    heel, toe = sole.support_interval_m(feet_x_m)
    lower = np.where(in_contact, heel, np.inf).min(axis=1)
    upper = np.where(in_contact, toe, -np.inf).max(axis=1)
    return lower, upper


def zmp_margin_m(zmp: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Signed distance of the ZMP inside the support interval [m] (negative: outside)."""
    return np.minimum(zmp - lower, upper - zmp)


@dataclass(frozen=True)
class GroundReaction:
    """Total ground reaction implied by the whole-body motion, world axes.

    Attributes:
        force_N: f = m(c̈ − g), (x, z) [N].
        com_position_m: c, (x, z) [m].
        com_acceleration_mps2: c̈, (x, z) [m/s²].
        angular_momentum_rate_Nm: L̇_y about the COM [N·m].
        mass_kg: Total mass m [kg].
        weight_N: m |g| [N].
    """

    force_N: np.ndarray
    com_position_m: np.ndarray
    com_acceleration_mps2: np.ndarray
    angular_momentum_rate_Nm: float
    mass_kg: float
    weight_N: float

    @property
    def zmp_x_m(self) -> float:
        """ZMP x on z = 0, p = c_x − (c_z f_x + L̇_y)/f_z [m]; NaN without support.

        "Without support" is f_z ≤ 1e-9 m|g| (free fall gives f_z ~ 1e-13 N by rounding).
        """
        f_x, f_z = self.force_N
        if f_z <= _NO_SUPPORT_FRACTION * self.weight_N:
            return float("nan")
        c_x, c_z = self.com_position_m
        return float(c_x - (c_z * f_x + self.angular_momentum_rate_Nm) / f_z)


def ground_reaction(
    robot_or_model: Robot | pin.Model,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    *,
    data: pin.Data | None = None,
) -> GroundReaction:
    """The ground reaction implied by (q, v, q̈) through the centroidal dynamics.

    Args:
        robot_or_model: The robot, or its Pinocchio model.
        q: Generalized configuration.
        v: Generalized velocity.
        a: Generalized acceleration q̈.
        data: Workspace of the model to reuse (one is created if None).

    Returns:
        f = m(c̈ − g), c, c̈ and L̇_y (``pin.computeCentroidalMomentumTimeVariation``).
    """
    model = robot_or_model.model if isinstance(robot_or_model, Robot) else robot_or_model
    data = model.createData() if data is None else data
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    pin.centerOfMass(model, data, q, v, a)
    com = np.array(data.com[0][_XZ])
    com_acceleration = np.array(data.acom[0][_XZ])
    mass = float(data.mass[0])
    pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
    gravity = np.asarray(model.gravity.linear)[_XZ]
    return GroundReaction(
        force_N=mass * (com_acceleration - gravity),
        com_position_m=com,
        com_acceleration_mps2=com_acceleration,
        angular_momentum_rate_Nm=float(data.dhg.vector[_ANGULAR_Y]),
        mass_kg=mass,
        weight_N=mass * float(np.linalg.norm(gravity)),
    )


def whole_body_zmp_x(
    robot_or_model: Robot | pin.Model,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    *,
    data: pin.Data | None = None,
) -> float:
    """ZMP x on z = 0 from the whole-body motion, p = c_x − (c_z f_x + L̇_y)/f_z [m].

    Independent of any contact model: it needs only (q, v, q̈). NaN if the
    implied normal force f_z = m(c̈_z + 9.81) is not positive (1e-9 of the weight).

    Args:
        robot_or_model: The robot, or its Pinocchio model.
        q: Generalized configuration.
        v: Generalized velocity.
        a: Generalized acceleration q̈.
        data: Workspace of the model to reuse (one is created if None).
    """
    return ground_reaction(robot_or_model, q, v, a, data=data).zmp_x_m
