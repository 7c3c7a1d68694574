"""The foot servo: what holds a foot body level while it swings (the laws know no feet)."""

from __future__ import annotations

import math

import numpy as np

from bipedctl.errors import ConfigurationError
from bipedctl.model.robot import ROOT_PITCH, Robot
from bipedctl.robot.spec import SIDES


class FootServo:
    r"""Holds a foot body level: a PD on the foot's world pitch, with its weight fed forward.

    The paper's controllers know nothing of feet (its feet are points). A foot body
    (``robot.with_feet()``) in the air is held parallel to the ground by its ankle,
    so that the design touchdown is flat:

    .. math:: u_{ankle} = K_p ψ_f + K_d \dot ψ_f + m_f g\, c_x ,

    u being the torque on the shank (the foot gets −u), ψ_f the foot's pitch about
    +y (positive: toe down), m_f g c_x the foot's weight moment about the ankle. The
    gains make the foot about the ankle a critically damped oscillator at
    ``bandwidth_hz``: K_p = I ω², K_d = 2 I ω with I = I_c + m_f |c|².

    Args:
        robot: The robot the controller knows (nominal), with foot bodies.
        bandwidth_hz: Natural frequency of the held foot [Hz].
    """

    def __init__(self, robot: Robot, bandwidth_hz: float = 20.0) -> None:
        """Gains from each foot body (``robot.foot(side)``); each foot's pitch as a row over q."""
        if not robot.has_soles:
            raise ConfigurationError(
                f"robot '{robot.name}' has no foot bodies to hold level",
                "use robot.with_feet() (spec [foot]) for the foot servo",
            )
        if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0):
            raise ConfigurationError(
                f"foot servo bandwidth {bandwidth_hz} Hz is not a positive number",
                "set actuation.foot_servo_hz to e.g. 20",
            )
        omega = 2.0 * math.pi * bandwidth_hz
        kp, kd, weight = [], [], []
        for side in SIDES:
            foot = robot.foot(side)
            assert foot is not None  # a robot with soles has foot bodies
            inertia = foot.inertia_kgm2 + foot.mass_kg * (foot.com_m[0] ** 2 + foot.com_m[1] ** 2)
            kp.append(inertia * omega**2)
            kd.append(2.0 * inertia * omega)
            weight.append(foot.mass_kg * robot.gravity_mps2 * foot.com_m[0])
        #: K_p, K_d and m_f g c_x per foot, in SIDES order.
        self.kp_Nm_per_rad, self.kd_Nms_per_rad = np.array(kp), np.array(kd)
        self.weight_moment_Nm = np.array(weight)
        self._pitch_rows = np.zeros((2, robot.model.nv))
        for row, side in enumerate(SIDES):
            leg = robot.leg(side)
            assert leg.ankle_v is not None
            self._pitch_rows[row, ROOT_PITCH] = 1.0
            for index, sign in ((leg.hip_v, leg.hip_axis_sign), (leg.knee_v, leg.knee_axis_sign),
                                (leg.ankle_v, leg.ankle_axis_sign)):  # fmt: skip
                self._pitch_rows[row, index] = sign
        self._ankles = [robot.actuator_names.index(f"{side}_ankle") for side in SIDES]

    def torque_Nm(self, q: np.ndarray, v: np.ndarray, side: str) -> float:
        """Ankle torque (on the shank) holding the foot on ``side`` level and up [N·m].

        u = k_p φ + k_d φ̇ + m_f g c_x, φ the foot's world pitch (0: level).
        """
        row = SIDES.index(side)
        pitch, rate = self._pitch_rows[row].dot(q), self._pitch_rows[row].dot(v)
        return float(
            self.kp_Nm_per_rad[row] * pitch
            + self.kd_Nms_per_rad[row] * rate
            + self.weight_moment_Nm[row]
        )

    @property
    def pitch_rows(self) -> np.ndarray:
        """Each foot's world pitch as a row over q (and its rate over v), rows in SIDES order."""
        return self._pitch_rows.copy()

    def ankle_index(self, side: str) -> int:
        """The actuator index of the ankle on ``side``."""
        return self._ankles[SIDES.index(side)]
