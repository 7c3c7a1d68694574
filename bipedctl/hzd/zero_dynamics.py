r"""The hybrid zero dynamics: the motion left on the constraint surface, and its periodic orbit.

On y = 0 the robot moves as θ = Θ(s) (:mod:`bipedctl.hzd.virtual_constraints`).
The actuators (hips, knees) cannot act along the row w with w B_a = 0 (B_a the
hip and knee columns of Tθ = B u; for these robots w = σ = (1, 1, 1, −1, −1), the
stance ankle's row). Projecting D θ̈ + h = Tθ on w removes the torques and leaves
one second-order equation in s. With h(θ, θ̇) = C(θ, θ̇)θ̇ + G(θ) quadratic in θ̇,

.. math:: m(s)\, \ddot s + A(s)\, \dot s^2 + B(s) = 0, \quad
          m = w D Θ', \; A = w (D Θ'' + h(Θ, Θ') - G(Θ)), \; B = w G(Θ),

and with ζ = ṡ²/2 it is linear in s:

.. math:: \frac{dζ}{ds} = -\frac{2 A(s) ζ + B(s)}{m(s)} .

So ζ(1) = Φ ζ(0) + Ψ exactly (Φ > 0, Ψ the solution from ζ(0) = 0), computed here
by RK4 on a fixed grid of s. The impact multiplies ṡ by κ (:mod:`bipedctl.hzd.impact`),
so the **restricted Poincaré map** of the zero dynamics, from one post-impact ζ to
the next, is affine:

.. math:: ζ^+_{k+1} = κ^2 (Φ ζ^+_k + Ψ), \qquad
          ζ^* = \frac{κ^2 Ψ}{1 - κ^2 Φ}, \qquad λ_{zd} = κ^2 Φ,

its fixed point ζ* (a periodic walk if ζ* > 0 and ζ(s) > 0 on the whole step)
and its eigenvalue λ_zd (the orbit is exponentially stable in the zero dynamics
when 0 < λ_zd < 1; with outputs driven to zero fast enough, so is the full
robot: Westervelt, Grizzle & Koditschek 2003).

Along the orbit the torques are u = B_a⁺ (D θ̈ + h) (exact: w (D θ̈ + h) = 0), and
the ground's force on the stance foot is F = m_c (c̈ − g), c the COM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipedctl.errors import BipedctlError, ConfigurationError
from bipedctl.hzd.impact import ImpactMap, ImpactResult
from bipedctl.hzd.virtual_constraints import SurfacePoint, VirtualConstraints
from bipedctl.model.coordinates import StanceCoordinates


class NoPeriodicWalk(BipedctlError):
    """A gait's zero dynamics have no periodic walk (s stalls, or they are singular)."""


def actuated_columns(coords: StanceCoordinates) -> np.ndarray:
    """B_a: the hip and knee columns of Tθ = B u (5×4), in actuator order."""
    names = coords.robot.actuator_names
    keep = [i for i, name in enumerate(names) if not name.endswith("_ankle")]
    return coords.actuation_matrix[:, keep]


def unactuated_row(coords: StanceCoordinates) -> np.ndarray:
    """The row w with w B_a = 0, its first entry 1 (the stance ankle's row of B⁻¹)."""
    _, _, vt = np.linalg.svd(actuated_columns(coords).T)
    w = vt[-1]
    return w / w[0]


@dataclass(frozen=True)
class Orbit:
    """The periodic orbit of the hybrid zero dynamics, sampled on a grid of s.

    Attributes:
        s: Grid of the phase, 0 … 1.
        zeta: ζ = ṡ²/2 at the fixed point along the grid [1/s²]; the walk exists if all > 0.
        theta: Θ(s) (len(s) × 5) [rad].
        dtheta: Θ'(s) ṡ (len(s) × 5) [rad/s].
        torque_Nm: Hip and knee torques along the orbit (len(s) × 4) [N·m].
        ground_force_N: Stance foot's ground force (x, z) (len(s) × 2) [N].
        swing_foot_m: Swing foot relative to the stance foot (x, z) (len(s) × 2) [m].
        time_s: Time since the impact along the grid [s].
        mass_denominator: m(s) = w D Θ' along the grid; it must not vanish.
        restricted_eigenvalue: λ_zd = κ² Φ.
        impact_gain: κ = ṡ⁺ / ṡ⁻.
        front_impulse_Ns: Landing foot's impulse at the impact (x, z) [N·s].
        rear_foot_velocity_mps: The former stance foot's velocity after it (x, z) [m/s].
        landing_foot_velocity_mps: The swing foot's velocity just before it (x, z) [m/s].
        theta_minus, dtheta_minus: Pre-impact state of the orbit [rad], [rad/s].
        theta_plus, dtheta_plus: Post-impact state [rad], [rad/s].
        actuator_power_W: u · (B_aᵀ θ̇) per actuator along the grid (len(s) × 4) [W].
    """

    s: np.ndarray
    zeta: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    torque_Nm: np.ndarray
    ground_force_N: np.ndarray
    swing_foot_m: np.ndarray
    time_s: np.ndarray
    mass_denominator: np.ndarray
    restricted_eigenvalue: float
    impact_gain: float
    front_impulse_Ns: np.ndarray
    rear_foot_velocity_mps: np.ndarray
    landing_foot_velocity_mps: np.ndarray
    theta_minus: np.ndarray
    dtheta_minus: np.ndarray
    theta_plus: np.ndarray
    dtheta_plus: np.ndarray
    actuator_power_W: np.ndarray

    @property
    def exists(self) -> bool:
        """A periodic walk: ṡ > 0 all along the step and m(s) of one sign."""
        m = self.mass_denominator
        return bool(np.all(self.zeta > 0.0) and (np.all(m > 0.0) or np.all(m < 0.0)))

    def check(self, robot_name: str) -> None:
        """Raise :class:`NoPeriodicWalk` unless the orbit is a walk (:attr:`exists`)."""
        if self.exists:
            return
        m = self.mass_denominator
        if not (np.all(m > 0.0) or np.all(m < 0.0)):
            where = float(self.s[np.argmin(np.abs(m))])
            raise NoPeriodicWalk(
                f"robot '{robot_name}': the zero dynamics are singular at s = {where:.3f}"
                " (w D Θ' changes sign: the stance leg's angular momentum cannot drive s there)",
                "redesign the gait (`bipedctl hzd design`) or choose another phase variable",
            )
        where = float(self.s[np.argmin(self.zeta)])
        raise NoPeriodicWalk(
            f"robot '{robot_name}': the phase variable is not monotone along the gait: ṡ reaches"
            f" 0 at s = {where:.3f} (min ζ = ṡ²/2 = {self.zeta.min():.3g} 1/s²; restricted map"
            f" λ = {self.restricted_eigenvalue:.3g}): the robot stalls and falls back",
            "redesign the gait faster or with a shorter step (`bipedctl hzd design --speed`)",
        )

    @property
    def step_duration_s(self) -> float:
        """T, from impact to impact [s]."""
        return float(self.time_s[-1])

    @property
    def step_length_m(self) -> float:
        """The swing foot's x at the impact [m]."""
        return float(self.swing_foot_m[-1, 0])

    @property
    def speed_mps(self) -> float:
        """Average forward speed, step length / step duration [m/s]."""
        return self.step_length_m / self.step_duration_s

    def torque_cost(self) -> float:
        """∫ ‖u‖² dt / step length [N²·m·s]: the design's cost."""
        rate = np.sqrt(2.0 * self.zeta)
        return float(_simpson(np.sum(self.torque_Nm**2, axis=1) / rate, self.s)) / (
            self.step_length_m
        )

    def cost_of_transport(self, mass_kg: float, gravity_mps2: float) -> float:
        """∫ Σ|u_i φ̇_i| dt / (m g L): mechanical cost of transport [-]."""
        rate = np.sqrt(2.0 * self.zeta)
        work = float(_simpson(np.sum(np.abs(self.actuator_power_W), axis=1) / rate, self.s))
        return work / (mass_kg * gravity_mps2 * self.step_length_m)


class ZeroDynamics:
    """The zero dynamics of ``constraints`` on ``coords``' robot (module docstring).

    Args:
        coords: Stance coordinates (the left stance; the gait is symmetric).
        constraints: The virtual constraints.
    """

    def __init__(self, coords: StanceCoordinates, constraints: VirtualConstraints) -> None:
        """Keep the model pieces the equations need."""
        self.coords = coords
        self.constraints = constraints
        self.actuated = actuated_columns(coords)
        self.w = unactuated_row(coords)

    def coefficients(self, s: float) -> tuple[float, float, float]:
        """m(s), A(s), B(s) of m s̈ + A ṡ² + B = 0."""
        point = self.constraints.surface(s)
        state = self.coords.evaluate(point.theta, point.dtheta_ds)
        gravity = self.coords.evaluate(point.theta, np.zeros(5)).h
        w = self.w
        m = float(w.dot(state.D.dot(point.dtheta_ds)))
        a = float(w.dot(state.D.dot(point.d2theta_ds2) + state.h - gravity))
        return m, a, float(w.dot(gravity))

    def orbit(self, impact: ImpactMap, intervals: int = 50) -> Orbit:
        """The fixed point of the restricted Poincaré map and the orbit through it.

        Args:
            impact: The impact map (same robot, the left stance before it).
            intervals: RK4 steps over s ∈ [0, 1] (even; Simpson's rule for time).

        Raises:
            ConfigurationError: ``intervals`` is not a positive even number.
        """
        if intervals < 2 or intervals % 2:
            raise ConfigurationError(
                f"intervals = {intervals} is not a positive even number", "use e.g. 50"
            )
        vc = self.constraints
        nodes = np.linspace(0.0, 1.0, 2 * intervals + 1)
        coefficients = np.array([self.coefficients(float(s)) for s in nodes])
        m, a, b = coefficients.T
        with np.errstate(divide="ignore", invalid="ignore"):
            p, r = -2.0 * a / m, -b / m
        # ζ(s) = Φ(s) ζ(0) + Ψ(s): propagate the pair by RK4 on the linear equation
        # (step 2/(2·intervals), the odd nodes are the midpoints).
        h = 1.0 / intervals
        phi, psi = np.ones(intervals + 1), np.zeros(intervals + 1)
        for i in range(intervals):
            j = 2 * i
            for out, start, forced in ((phi, 1.0, 0.0), (psi, 0.0, 1.0)):
                z = out[i] if i else start
                k1 = p[j] * z + forced * r[j]
                k2 = p[j + 1] * (z + 0.5 * h * k1) + forced * r[j + 1]
                k3 = p[j + 1] * (z + 0.5 * h * k2) + forced * r[j + 1]
                k4 = p[j + 2] * (z + h * k3) + forced * r[j + 2]
                out[i + 1] = z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        s = nodes[::2]
        end = vc.surface(1.0)
        after = impact(end.theta, end.dtheta_ds)  # unit ṡ⁻: linear in it
        kappa = float(vc.phase_weights.dot(after.dtheta_plus) / vc.phase_span_rad)
        eigenvalue = kappa**2 * phi[-1]
        zeta_plus = kappa**2 * psi[-1] / (1.0 - eigenvalue) if eigenvalue != 1.0 else -np.inf
        zeta = phi * zeta_plus + psi
        # On the orbit s̈ = dζ/ds = p ζ + r.
        return self._sample(s, zeta, p[::2] * zeta + r[::2], m[::2], eigenvalue, kappa, after,
                            end)  # fmt: skip

    def _sample(self, s: np.ndarray, zeta: np.ndarray, accel: np.ndarray, m: np.ndarray,
                eigenvalue: float, kappa: float, after: ImpactResult,
                end: SurfacePoint) -> Orbit:  # fmt: skip
        coords, vc, actuated = self.coords, self.constraints, self.actuated
        rate = np.sqrt(np.maximum(2.0 * zeta, 0.0))
        theta, dtheta, torque, force, foot, power = [], [], [], [], [], []
        mass = coords.moving_mass_kg
        g = np.array([0.0, -coords.robot.gravity_mps2])
        pinv = np.linalg.pinv(actuated)
        for x, sd, sdd in zip(s, rate, accel, strict=True):
            point = vc.surface(float(x))
            state = coords.evaluate(point.theta, point.dtheta_ds)
            gravity = coords.evaluate(point.theta, np.zeros(5)).h
            ddtheta = point.dtheta_ds * sdd + point.d2theta_ds2 * sd**2
            T_theta = state.D.dot(ddtheta) + sd**2 * (state.h - gravity) + gravity
            u = pinv.dot(T_theta)
            _, jac_c, drift_c = coords.center_of_mass(point.theta, point.dtheta_ds)
            com_acc = jac_c.dot(ddtheta) + sd**2 * drift_c
            theta.append(point.theta)
            dtheta.append(point.dtheta_ds * sd)
            torque.append(u)
            force.append(mass * (com_acc - g))
            foot.append(state.swing_foot_position_m)
            power.append(u * actuated.T.dot(point.dtheta_ds * sd))
        with np.errstate(divide="ignore", invalid="ignore"):
            time = _cumulative_simpson(1.0 / rate, s)
        sd_minus = float(rate[-1])
        return Orbit(
            s=s, zeta=zeta, theta=np.array(theta), dtheta=np.array(dtheta),
            torque_Nm=np.array(torque), ground_force_N=np.array(force),
            swing_foot_m=np.array(foot), time_s=time, mass_denominator=m,
            restricted_eigenvalue=float(eigenvalue), impact_gain=kappa,
            front_impulse_Ns=after.front_impulse_Ns * sd_minus,
            rear_foot_velocity_mps=after.rear_foot_velocity_mps * sd_minus,
            landing_foot_velocity_mps=coords.swing_foot(end.theta, end.dtheta_ds)[1].dot(
                end.dtheta_ds) * sd_minus,
            theta_minus=end.theta, dtheta_minus=end.dtheta_ds * sd_minus,
            theta_plus=after.theta_plus, dtheta_plus=after.dtheta_plus * sd_minus,
            actuator_power_W=np.array(power),
        )  # fmt: skip


def _simpson(values: np.ndarray, s: np.ndarray) -> float:
    """Composite Simpson's rule over an odd number of equally spaced samples."""
    h = s[1] - s[0]
    return float(h / 3.0 * (values[0] + values[-1] + 4 * values[1:-1:2].sum()
                            + 2 * values[2:-1:2].sum()))  # fmt: skip


def _cumulative_simpson(values: np.ndarray, s: np.ndarray) -> np.ndarray:
    """∫₀^s values: Simpson on each pair of intervals, trapezoid-corrected in between."""
    out = np.zeros(len(s))
    h = s[1] - s[0]
    for i in range(1, len(s)):
        if i % 2 == 0:
            out[i] = out[i - 2] + h / 3.0 * (values[i - 2] + 4 * values[i - 1] + values[i])
        else:
            # one interval: the quadratic through i−1, i, i+1 (or i−2 … i at the end)
            lo = i - 1 if i + 1 < len(s) else i - 2
            f0, f1, f2 = values[lo : lo + 3]
            if lo == i - 1:
                part = h / 12.0 * (5 * f0 + 8 * f1 - f2)
            else:
                part = h / 12.0 * (-f0 + 8 * f1 + 5 * f2)
            out[i] = out[i - 1] + part
    return out
