r"""PD control with gravity compensation, the model-light baseline.

.. math:: T_θ = -K_p e - K_d ė + G_0(θ), \qquad G_0(θ) = h_0(θ, 0),

the nominal open-chain bias at zero velocity (paper (22)'s G₀). The law is the
same in both phases: in DSP the ground carries part of the weight and P G₀ is
what reaches the motion. No inertia, Coriolis or feedforward acceleration is used.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bipedctl.controllers.base import Controller
from bipedctl.controllers.contract import joint_gains
from bipedctl.controllers.observation import Observation
from bipedctl.controllers.registry import register_controller
from bipedctl.errors import ControllerError

#: Default closed-loop bandwidth per joint. With a third of it (ω_n ≈ 14 rad/s) PD lags
#: the seed gait by 0.37 rad, lands late and drives the rear knee through full extension
#: in DSP (contact forces of tens of kN).
DEFAULT_NATURAL_FREQUENCY_RAD_S = 42.0
DEFAULT_DAMPING_RATIO = 0.7


@register_controller("pd")
class PDGravity(Controller):
    r"""T_θ = −K_p e − K_d ė + G₀(θ), gains in paper coordinates.

    By default the gains are sized on the robot, so the same defaults serve a
    30 kg and a 1 kg biped: at the first sample after :meth:`reset`, with
    d = diag D₀(θ) the nominal inertia seen by each coordinate,
    K_p = ω_n² d and K_d = 2 ζ ω_n d (on the seed robot at θ(0):
    K_p ≈ (5.6, 4.2, 2.1, 0.46, 0.14)·10³ N·m/rad). Explicit gains override this.

    Args:
        kp_Nm_per_rad: K_p, scalar or per joint [N·m/rad]; None: ω_n² d.
        kd_Nms_per_rad: K_d, scalar or per joint [N·m·s/rad]; None: 2 ζ ω_n d.
        natural_frequency_rad_s: ω_n for the derived gains [rad/s].
        damping_ratio: ζ for the derived gains [-].

    Attributes:
        kp_Nm_per_rad: K_p in use, (5,) [N·m/rad] (None until sized).
        kd_Nms_per_rad: K_d in use, (5,) [N·m·s/rad] (None until sized).
    """

    def __init__(
        self,
        *,
        kp_Nm_per_rad: float | Sequence[float] | None = None,
        kd_Nms_per_rad: float | Sequence[float] | None = None,
        natural_frequency_rad_s: float = DEFAULT_NATURAL_FREQUENCY_RAD_S,
        damping_ratio: float = DEFAULT_DAMPING_RATIO,
    ) -> None:
        """Store the gains (scalars are applied to every joint) or how to size them."""
        if not (np.isfinite(natural_frequency_rad_s) and natural_frequency_rad_s > 0):
            raise ControllerError(
                f"natural_frequency_rad_s = {natural_frequency_rad_s!r} is not positive",
                "give the closed-loop bandwidth in rad/s, e.g. 42",
            )
        if not (np.isfinite(damping_ratio) and damping_ratio > 0):
            raise ControllerError(
                f"damping_ratio = {damping_ratio!r} is not positive", "give e.g. 0.7"
            )
        self._given_kp = (
            None if kp_Nm_per_rad is None else joint_gains(kp_Nm_per_rad, "kp_Nm_per_rad")
        )
        self._given_kd = (
            None if kd_Nms_per_rad is None else joint_gains(kd_Nms_per_rad, "kd_Nms_per_rad")
        )
        self.natural_frequency_rad_s = float(natural_frequency_rad_s)
        self.damping_ratio = float(damping_ratio)
        self.reset()

    def reset(self) -> None:
        """Forget gains sized on a previous run (given gains are kept)."""
        self.kp_Nm_per_rad = self._given_kp
        self.kd_Nms_per_rad = self._given_kd

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ of PD + gravity compensation [N·m]."""
        if self.kp_Nm_per_rad is None or self.kd_Nms_per_rad is None:
            inertia = np.diag(observation.model.D).copy()
            omega = self.natural_frequency_rad_s
            if self.kp_Nm_per_rad is None:
                self.kp_Nm_per_rad = omega**2 * inertia
            if self.kd_Nms_per_rad is None:
                self.kd_Nms_per_rad = 2.0 * self.damping_ratio * omega * inertia
        gravity = observation.model.coordinates.evaluate(observation.theta, np.zeros(5)).h
        return np.asarray(
            gravity
            - self.kp_Nm_per_rad * observation.error
            - self.kd_Nms_per_rad * observation.error_rate
        )
