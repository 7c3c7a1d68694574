"""A minimal fixed-phase closed loop for controller tests (no phase transitions).

SSP: the stance foot is pinned where it starts, u = plant_coords.joint_torques(Tθ)
(plus the foot servo on a swing foot body). DSP: both feet are pinned where they
start, u = allocate_double_support(...). On the frictional plant nothing is pinned:
the feet stay or not as the contact model says.
The controller sees the NOMINAL robot's model; the plant integrates the plant
robot with RK4 at ``plant_dt_s``; the controller runs every ``control_dt_s`` and
its output is held in between (zero-order hold).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import bipedctl as bc
from bipedctl.controllers import Controller, NominalModel, Observation, allocate_double_support
from bipedctl.plant import FrictionalPlant, IdealPlant, Plant
from bipedctl.plant.actuation import FootServo, single_support_torques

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
    plant: Plant = IdealPlant(plant_robot) if contact == "ideal" else FrictionalPlant(plant_robot)
    servo = FootServo(nominal) if nominal.has_soles else None
    plant_coords = bc.StanceCoordinates(plant_robot, stance)
    nominal_coords = bc.StanceCoordinates(nominal, stance)
    selection = plant_coords.actuator_selection
    ankle_height = -plant_robot.spec.sole.height_m if plant_robot.has_soles else 0.0
    q, v = plant_coords.to_generalized(theta_0, dtheta_0, (0.0, ankle_height))
    sides = [stance] if phase == "ssp" else ["left", "right"]
    plant.hold(q, sides)
    substeps = round(control_dt_s / plant_dt_s)
    assert abs(substeps * plant_dt_s - control_dt_s) < 1e-12
    n = round(duration_s / control_dt_s)
    keys = ("th", "dth", "thd", "dthd", "T", "u", "f", "m", "q")
    log: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    internals: dict[str, list[np.ndarray]] = {}
    controller.reset()
    for k in range(n):
        t_s = k * control_dt_s
        theta, dtheta = plant_coords.from_generalized(q, v)
        theta_d, dtheta_d, ddtheta_d = reference(t_s)
        obs = Observation(
            t_s, phase, stance, theta, dtheta, theta_d, dtheta_d, ddtheta_d,  # type: ignore[arg-type]
            NominalModel(nominal_coords, theta, dtheta),
        )  # fmt: skip
        T_theta = controller.compute(obs)
        if phase == "ssp":
            swing_ankle = 0.0 if servo is None else servo.torque_Nm(q, v, plant_coords.swing)
            u = single_support_torques(plant_coords, T_theta, swing_ankle)
        else:
            u = allocate_double_support(plant_coords, theta, T_theta)
        tau = selection @ u
        q_sample = q
        for i in range(substeps):
            q, v = plant.step(q, v, tau, plant_dt_s)
            if i == 0:  # forces at the start of the first step: at the control instant
                forces, moments = plant.foot_forces_N(), plant.foot_moments_Nm()
        values = (theta, dtheta, theta_d, dtheta_d, T_theta, u, forces, moments, q_sample)
        for key, value in zip(log, values, strict=True):
            log[key].append(np.array(value))
        for key, value in controller.internals().items():
            internals.setdefault(key, []).append(value)
    return FixedPhaseRun(
        t_s=np.arange(n) * control_dt_s,
        theta=np.array(log["th"]),
        dtheta=np.array(log["dth"]),
        theta_d=np.array(log["thd"]),
        dtheta_d=np.array(log["dthd"]),
        T_theta=np.array(log["T"]),
        u=np.array(log["u"]),
        forces_N=np.array(log["f"]),
        moments_Nm=np.array(log["m"]),
        q=np.array(log["q"]),
        internals={key: np.array(values) for key, values in internals.items()},
    )
