"""A fixed-phase closed loop for controller tests (no phase transitions), on the public API.

``bc.closed_loop(robot, ...)`` held in one phase: SSP pins the
stance foot where it starts (the actuator map, plus the foot servo on a swing foot
body); DSP pins both feet (the minimum-norm split). On the frictional plant
nothing is pinned: the feet stay or not as the contact model says.
The controller sees the NOMINAL robot's model; the plant integrates the plant
robot with RK4 at ``plant_dt_s``; the controller runs every ``control_dt_s`` and
its output is held in between (zero-order hold).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import bipedctl as bc
from bipedctl.controllers import Controller

Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class FixedPhaseRun:
    """Samples at the control instants (state before the control is applied).

    Attributes:
        t_s: (N,) [s]; theta, dtheta, theta_d, dtheta_d: (N, 5); T_theta: (N, 5) [N·m];
        u: (N, 6) [N·m]; forces_N: (N, 2, 2) contact forces (left, right) × (x, z);
        moments_Nm: (N, 2) ground moment on each foot about its ankle;
        q: (N, nq) plant configurations; internals: each key stacked to (N, ...).
    """

    t_s: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    T_theta: np.ndarray
    u: np.ndarray
    forces_N: np.ndarray
    moments_Nm: np.ndarray
    q: np.ndarray
    internals: dict[str, np.ndarray]

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = θ − θ_d, (N, 5) [rad]."""
        return self.theta - self.theta_d


def constant_reference(theta_d: np.ndarray) -> Reference:
    zeros = np.zeros(5)
    return lambda t: (theta_d, zeros, zeros)


def sinusoidal_reference(theta_0: np.ndarray, amplitude: np.ndarray, freq_hz: float) -> Reference:
    """θ_d = θ₀ + a sin(2πft)."""
    omega = 2.0 * np.pi * freq_hz

    def reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = np.sin(omega * t), np.cos(omega * t)
        return theta_0 + amplitude * s, amplitude * omega * c, -amplitude * omega**2 * s

    return reference


def run_fixed_phase(
    controller: Controller,
    *,
    nominal: bc.Robot,
    plant_robot: bc.Robot,
    phase: str,
    theta_0: np.ndarray,
    dtheta_0: np.ndarray,
    reference: Reference,
    duration_s: float,
    stance: str = "left",
    control_dt_s: float = 1e-3,
    plant_dt_s: float = 5e-4,
    contact: str = "ideal",
) -> FixedPhaseRun:
    """Run ``controller`` on ``plant_robot`` in a fixed contact set for ``duration_s``."""
    loop = bc.closed_loop(nominal, controller, plant_robot=plant_robot, contact=contact,
                          control_rate_hz=1.0 / control_dt_s, plant_dt_s=plant_dt_s)  # fmt: skip
    loop.start(phase, theta=theta_0, dtheta=dtheta_0, stance=stance, reference=reference)
    samples = []
    internals: dict[str, list[np.ndarray]] = {}
    for _ in range(round(duration_s / loop.control_period_s)):
        samples.append(loop.step())
        for key, value in controller.internals().items():  # after each sample, as logged
            internals.setdefault(key, []).append(value)
    observations = [sample.observation for sample in samples]
    return FixedPhaseRun(
        t_s=np.array([o.t_s for o in observations]),
        theta=np.array([o.theta for o in observations]),
        dtheta=np.array([o.dtheta for o in observations]),
        theta_d=np.array([o.theta_d for o in observations]),
        dtheta_d=np.array([o.dtheta_d for o in observations]),
        T_theta=np.array([sample.T_theta for sample in samples]),
        u=np.array([sample.u for sample in samples]),
        forces_N=np.array([sample.forces_N for sample in samples]),
        moments_Nm=np.array([sample.moments_Nm for sample in samples]),
        q=np.array([sample.q for sample in samples]),
        internals={key: np.array(values) for key, values in internals.items()},
    )
