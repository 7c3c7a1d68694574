"""Write, register, check and run your own controller.

Defines ``ctc_integral`` (computed torque plus integral action), registers it,
runs ``check_controller`` on it, then holds the seed robot on one foot for 1 s on
the +20 % mass/inertia plant (the controller only knows the nominal model) with
both ``ctc`` and ``ctc_integral``, and prints the steady-state error of each.
Headless; about a second.

Run: ``python examples/custom_controller.py``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

import bipedctl as bc
from bipedctl.controllers import (
    Controller,
    Observation,
    check_controller,
    computed_torque,
    joint_gains,
    make_controller,
    register_controller,
)


@register_controller("ctc_integral")
class IntegralCTC(Controller):
    r"""Computed torque with integral action.

    Tθ = D₀ v + h₀ (h̄₀ in DSP) with v = θ̈_d − K_d ė − K_p e − K_i ∫e dt. The
    integral is advanced by explicit Euler over each sample period
    (``observation.dt_s``). ``parameters()`` comes from the base class.

    Args:
        kp_per_s2: K_p, scalar or per joint [1/s²].
        kd_per_s: K_d, scalar or per joint [1/s].
        ki_per_s3: K_i, scalar or per joint [1/s³].
    """

    def __init__(
        self,
        *,
        kp_per_s2: float | Sequence[float] = 400.0,
        kd_per_s: float | Sequence[float] = 40.0,
        ki_per_s3: float | Sequence[float] = 2000.0,
    ) -> None:
        """Store the gains; the integral starts at zero."""
        self.kp_per_s2 = joint_gains(kp_per_s2, "kp_per_s2")
        self.kd_per_s = joint_gains(kd_per_s, "kd_per_s")
        self.ki_per_s3 = joint_gains(ki_per_s3, "ki_per_s3")
        self.reset()

    def reset(self) -> None:
        """Zero the integral and forget the previous error."""
        self._integral_rad_s = np.zeros(5)
        self._error_prev_rad = np.zeros(5)

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ [N·m] for this sample."""
        self._integral_rad_s = self._integral_rad_s + observation.dt_s * self._error_prev_rad
        self._error_prev_rad = observation.error.copy()
        acceleration = (
            observation.ddtheta_d
            - self.kd_per_s * observation.error_rate
            - self.kp_per_s2 * observation.error
            - self.ki_per_s3 * self._integral_rad_s
        )
        return computed_torque(observation, acceleration)

    def internals(self) -> dict[str, np.ndarray]:
        """The error integral ∫e dt (5) [rad·s]."""
        return {"error_integral": self._integral_rad_s.copy()}


def hold_on_one_foot(controller: Controller, duration_s: float = 1.0) -> np.ndarray:
    """Single support on the left foot, plant +20 %, 1 kHz control, RK4 at 0.5 ms.

    Returns the tracking error e(t) at each control sample, (N, 5) [rad].
    """
    nominal = bc.load_robot("five_link")
    plant_robot = nominal.perturbed(mass_scale=1.2, inertia_scale=1.2)
    loop = bc.closed_loop(nominal, controller, plant_robot=plant_robot)
    theta_d = np.array([0.055, -0.4755, 0.0, -0.1291, -0.4390])
    zeros = np.zeros(5)
    loop.start("ssp", theta=theta_d + 0.03, reference=lambda t_s: (theta_d, zeros, zeros))
    samples = [loop.step() for _ in range(round(duration_s / 1e-3))]
    return np.array([sample.observation.error for sample in samples])


def main() -> int:
    """Check the new controller, then compare it with ``ctc`` on the heavier plant."""
    check_controller("ctc_integral")
    print("check_controller('ctc_integral'): passed")
    for name in ("ctc", "ctc_integral"):
        error = hold_on_one_foot(make_controller(name))
        print(f"{name:>12}: max |e| over the last 0.2 s = {np.abs(error[-200:]).max():.2e} rad")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
