r"""Inverse kinematics of one two-segment leg in paper coordinates.

A leg is a shank (foot–knee, length :math:`l_s`) and a thigh (knee–hip,
:math:`l_t`). Paper coordinates (docs/errata.md §1) give every link the
unit vector :math:`e(θ) = (\sin θ, σ \cos θ)` along the chain away from the
stance foot:

* **stance** leg, chain foot → knee → hip, σ = +1 (angles from the upward
  vertical): :math:`r = p_{hip} - p_{foot} = l_s e(θ_1) + l_t e(θ_2)`;
* **swing** leg, chain hip → knee → foot, σ = −1 (angles from the downward
  vertical): :math:`r = p_{foot} - p_{hip} = l_t e(θ_4) + l_s e(θ_5)`.

**Knee branch.** Of the two solutions the knee is put *ahead* of the hip–foot
line on both legs: with :math:`d = p_{hip} - p_{foot}` and the forward normal
:math:`n = (d_z, -d_x)/|d|`, the knee is
:math:`p_{foot} + a\,\hat d + b\,n` with
:math:`a = (l_s^2 - l_t^2 + |d|^2)/(2|d|)` and :math:`b = +\sqrt{l_s^2 - a^2} \ge 0`.
This is the paper's "+√" branch of (19); the knee bend (θ1 − θ2 on the stance
leg, θ4 − θ5 on the swing leg) is then ≥ 0, which is also what the seed URDF's
knee limits [0, 3] rad allow.

**Rates.** With the 2×2 chain Jacobian
:math:`J = [\,l_a e'(θ_a)\;\; l_b e'(θ_b)\,]`, :math:`e'(θ) = (\cos θ, -σ\sin θ)`,

.. math:: \dot θ = J^{-1}\dot r, \qquad
          \ddot θ = J^{-1}(\ddot r - \dot J\dot θ), \qquad
          \dot J\dot θ = -\textstyle\sum_i l_i \dot θ_i^2\, e(θ_i).

**Reach.** A target is reachable iff :math:`|l_s - l_t| \le |d| \le l_s + l_t`.
The reach margin :math:`\min(l_s + l_t - |d|,\; |d| - |l_s - l_t|)` is returned
in metres; a negative margin is the shortfall. Out of reach the leg is returned
straight (pointing at the target), never NaN, and its rates use the
pseudo-inverse of the then singular J.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Role = Literal["stance", "swing"]
_SIGMA: dict[str, float] = {"stance": 1.0, "swing": -1.0}


@dataclass(frozen=True)
class PointMotion:
    """Position, velocity and acceleration of a point in the x–z plane.

    Each array has shape (..., 2), (x, z), relative to the stance foot.

    Attributes:
        position_m: Position [m].
        velocity_mps: Velocity [m/s].
        acceleration_mps2: Acceleration [m/s²].
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray


@dataclass(frozen=True)
class LegSolution:
    """Paper angles of one leg and their rates, in chain order.

    ``[..., 0]`` is the link at the chain's start: θ1 (stance shank) or θ4
    (swing thigh); ``[..., 1]`` is θ2 (stance thigh) or θ5 (swing shank).

    Attributes:
        angles_rad: Link angles, (..., 2) [rad].
        rates_rad_s: Their rates, (..., 2) [rad/s].
        accelerations_rad_s2: Their accelerations, (..., 2) [rad/s²].
        reach_margin_m: Distance to the edge of the reachable annulus, (...) [m];
            negative: the target is out of reach by that much.
    """

    angles_rad: np.ndarray
    rates_rad_s: np.ndarray
    accelerations_rad_s2: np.ndarray
    reach_margin_m: np.ndarray

    @property
    def knee_bend_rad(self) -> np.ndarray:
        """Forward knee bend θ_a − θ_b (θ1 − θ2 or θ4 − θ5), wrapped to (−π, π] [rad]."""
        bend = self.angles_rad[..., 0] - self.angles_rad[..., 1]
        return np.asarray(np.pi - np.mod(np.pi - bend, 2.0 * np.pi))


def solve_leg(
    role: Role,
    hip: PointMotion,
    foot: PointMotion,
    thigh_length_m: float,
    shank_length_m: float,
) -> LegSolution:
    """Angles, rates and accelerations of a leg whose hip and foot follow ``hip`` and ``foot``.

    Args:
        role: "stance" (θ1, θ2, chain foot → hip) or "swing" (θ4, θ5, hip → foot).
        hip: Hip motion.
        foot: Foot motion.
        thigh_length_m: Knee–hip distance [m].
        shank_length_m: Foot–knee distance [m].

    Returns:
        The forward-knee solution with its reach margin.
    """
    sigma = _SIGMA[role]
    hip_m = np.asarray(hip.position_m, dtype=float)
    foot_m = np.asarray(foot.position_m, dtype=float)
    knee_m, margin = _knee(hip_m, foot_m, thigh_length_m, shank_length_m)
    if role == "stance":
        links = (knee_m - foot_m, hip_m - knee_m)
        lengths = (shank_length_m, thigh_length_m)
        sign = 1.0
    else:
        links = (knee_m - hip_m, foot_m - knee_m)
        lengths = (thigh_length_m, shank_length_m)
        sign = -1.0
    angles = np.stack([np.arctan2(w[..., 0], sigma * w[..., 1]) for w in links], axis=-1)
    relative_velocity = sign * (hip.velocity_mps - foot.velocity_mps)
    relative_acceleration = sign * (hip.acceleration_mps2 - foot.acceleration_mps2)
    rates, accelerations = _chain_rates(
        angles, lengths, sigma, relative_velocity, relative_acceleration, margin > 0
    )
    return LegSolution(angles, rates, accelerations, margin)


def _knee(
    hip_m: np.ndarray, foot_m: np.ndarray, thigh_length_m: float, shank_length_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Forward-branch knee position and reach margin; straight leg when out of reach."""
    d = hip_m - foot_m
    distance = np.hypot(d[..., 0], d[..., 1])
    margin = np.minimum(
        thigh_length_m + shank_length_m - distance, distance - abs(thigh_length_m - shank_length_m)
    )
    safe = np.where(distance > 0.0, distance, 1.0)
    unit = np.where(distance[..., None] > 0.0, d / safe[..., None], np.array([0.0, 1.0]))
    normal = np.stack([unit[..., 1], -unit[..., 0]], axis=-1)
    along = (shank_length_m**2 - thigh_length_m**2 + distance**2) / (2.0 * safe)
    along = np.clip(along, -shank_length_m, shank_length_m)
    across = np.sqrt(np.maximum(shank_length_m**2 - along**2, 0.0))
    return foot_m + along[..., None] * unit + across[..., None] * normal, margin


def _chain_rates(
    angles: np.ndarray,
    lengths: tuple[float, float],
    sigma: float,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    regular: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """θ̇ = J⁻¹ ṙ and θ̈ = J⁻¹(r̈ − J̇θ̇); pseudo-inverse where the leg is out of reach."""
    length = np.asarray(lengths)
    sin, cos = np.sin(angles), np.cos(angles)
    jacobian = np.stack([length * cos, -sigma * length * sin], axis=-2)  # (..., 2 rows, 2 cols)
    det = jacobian[..., 0, 0] * jacobian[..., 1, 1] - jacobian[..., 0, 1] * jacobian[..., 1, 0]
    safe = np.where(regular, det, 1.0)[..., None, None]
    adjugate = np.stack(
        [
            np.stack([jacobian[..., 1, 1], -jacobian[..., 0, 1]], axis=-1),
            np.stack([-jacobian[..., 1, 0], jacobian[..., 0, 0]], axis=-1),
        ],
        axis=-2,
    )
    inverse = adjugate / safe
    if not np.all(regular):  # the pseudo-inverse (an SVD per sample) only where it is needed
        irregular = ~np.broadcast_to(regular, det.shape)
        inverse[irregular] = np.linalg.pinv(jacobian[irregular], rcond=1e-9)
    rates = np.einsum("...ij,...j->...i", inverse, velocity)
    e = np.stack([sin, sigma * cos], axis=-1)  # (..., link, xz)
    drift = -np.einsum("i,...i,...ik->...k", length, rates**2, e)
    accelerations = np.einsum("...ij,...j->...i", inverse, acceleration - drift)
    return rates, accelerations
