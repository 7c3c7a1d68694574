"""A third-party-style controller, loaded by tests as ``"plugin_controller:MyController"``.

It is not registered: the ``module:Class`` path is enough. It has state (an
integral of the error, integrated at its own sample times), so reset() matters.
"""

from __future__ import annotations

import numpy as np

from bipedctl.controllers import Controller, Observation, computed_torque


class MyController(Controller):
    """Computed torque with integral action: v = θ̈_d − K_d ė − K_p e − K_i ∫e dt.

    Args:
        kp_per_s2: K_p [1/s²].
        kd_per_s: K_d [1/s].
        ki_per_s3: K_i [1/s³].
    """

    def __init__(
        self, *, kp_per_s2: float = 400.0, kd_per_s: float = 40.0, ki_per_s3: float = 1000.0
    ) -> None:
        """Store the gains; the integral starts at zero."""
        self.kp_per_s2 = kp_per_s2
        self.kd_per_s = kd_per_s
        self.ki_per_s3 = ki_per_s3
        self.reset()

    def reset(self) -> None:
        """Zero the integral, forget the previous error."""
        self._integral = np.zeros(5)
        self._error_prev = np.zeros(5)

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ = D₀ v + h₀ (h̄₀ in DSP) [N·m]."""
        self._integral = self._integral + observation.dt_s * self._error_prev  # explicit Euler
        self._error_prev = observation.error.copy()
        acceleration = (
            observation.ddtheta_d
            - self.kd_per_s * observation.error_rate
            - self.kp_per_s2 * observation.error
            - self.ki_per_s3 * self._integral
        )
        return computed_torque(observation, acceleration)

    def internals(self) -> dict[str, np.ndarray]:
        """∫e dt (5) [rad·s]."""
        return {"error_integral": self._integral.copy()}


class NotAController:
    """A class that does not derive from Controller (for the registry's error)."""
