r"""Hybrid zero dynamics: virtual constraints enforced by input–output linearisation.

For a point-foot biped with four actuators (hips, knees) and no ankle motor, the
law drives the four outputs of an HZD gait (:mod:`bipedctl.hzd`) to zero,

.. math:: y = H_0 θ - h_d(s(θ)), \qquad \ddot y = J_y \ddot θ - h_d''(s)\,\dot s^2 ,

using only the real actuators: Tθ = B_a u with B_a the hip and knee columns of
Tθ = B u. With D θ̈ + h = B_a u (the nominal model),

.. math:: \ddot y = \underbrace{J_y D^{-1} B_a}_{A(θ)} u - J_y D^{-1} h - h_d''\dot s^2,
          \qquad u = A^{-1}\left(v + J_y D^{-1} h + h_d''\dot s^2\right),
          \qquad v = -K_p y - K_d \dot y,

so on the nominal model ÿ + K_d ẏ + K_p y = 0. A(θ) is the **decoupling matrix**;
the law refuses to run where its condition number exceeds ``max_condition``
(a singular A: the outputs cannot all be driven by the hips and knees there).
The stance ankle's torque is exactly zero: Tθ is built from the hip and knee
columns only, and the actuation layer sets a motorless ankle's torque to 0.

The same law runs in both phases (an HZD walk has no double support: the legs swap
at the impact, ``simulation.double_support = "none"``).

The HZD machinery (gait files, zero dynamics) is imported on first use, with the
first hzd controller: ``import bipedctl`` does not load it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from bipedctl.controllers.base import Controller
from bipedctl.controllers.observation import Observation
from bipedctl.controllers.registry import register_controller
from bipedctl.errors import ControllerError
from bipedctl.hzd.output_linearization import HzdTorqueFunction, hzd_torque_function
from bipedctl.model.coordinates import StanceCoordinates

if TYPE_CHECKING:  # the HZD machinery loads with the first hzd controller, not at import
    from bipedctl.hzd.hzd_gait import HZDGait


@register_controller("hzd")
class HZD(Controller):
    """Input–output linearisation of an HZD gait's virtual constraints.

    Args:
        gait: An HZD gait file path, a shipped robot's name, or "auto": the shipped
            gait of the robot the controller is run on.
        kp_per_s2: Output stiffness K_p [1/s²].
        kd_per_s: Output damping K_d [1/s].
        max_condition: Largest condition number of the decoupling matrix accepted.

    Attributes:
        gait: The gait in use (loaded at the first sample for "auto").
    """

    def __init__(
        self,
        *,
        gait: str = "auto",
        kp_per_s2: float = 400.0,
        kd_per_s: float = 40.0,
        max_condition: float = 1e6,
    ) -> None:
        """Load the gait (unless "auto") and check the gains."""
        for name, value in (("kp_per_s2", kp_per_s2), ("kd_per_s", kd_per_s),
                            ("max_condition", max_condition)):  # fmt: skip
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ControllerError(f"hzd {name} = {value!r} is not a positive number",
                                      "give e.g. kp_per_s2 = 400, kd_per_s = 40")  # fmt: skip
        self.gait_name = str(gait)
        self.kp_per_s2 = float(kp_per_s2)
        self.kd_per_s = float(kd_per_s)
        self.max_condition = float(max_condition)
        from bipedctl.hzd.hzd_gait import load_gait

        self.gait: HZDGait | None = None if gait == "auto" else load_gait(gait)
        self._actuated: dict[int, np.ndarray] = {}
        self._compiled = False
        self._torque: tuple[HZDGait, HzdTorqueFunction] | None = None
        self.reset()

    def reset(self) -> None:
        """Clear the logged outputs."""
        self._y, self._dy = np.zeros(4), np.zeros(4)
        self._phase, self._condition = np.zeros(1), np.zeros(1)

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ = B_a u driving y to zero [N·m]."""
        model = observation.model
        coords = model.coordinates
        gait = self._gait_for(coords)
        actuated = self._actuated.get(id(coords))
        if actuated is None:
            from bipedctl.hzd.zero_dynamics import actuated_columns

            actuated = self._actuated[id(coords)] = actuated_columns(coords)
        if self._torque is None or self._torque[0] is not gait:
            self._torque = (gait, hzd_torque_function(gait.constraints, self._compiled))
        T_theta, self._y, self._dy, condition = self._torque[1](
            actuated, observation.theta, observation.dtheta, model.D, model.h,
            self.kp_per_s2, self.kd_per_s, self.max_condition,
        )  # fmt: skip
        self._phase = np.array([gait.constraints.phase(observation.theta)])
        self._condition = np.array([condition])
        return T_theta

    def use_compiled_core(self, enabled: bool) -> None:
        """Compute the torque with its compiled twin when the loop runs on the compiled core."""
        self._compiled = enabled
        self._torque = None

    def internals(self) -> dict[str, np.ndarray]:
        """The last sample's outputs y [rad], ẏ [rad/s], phase s and cond(A)."""
        return {"y": self._y.copy(), "dy": self._dy.copy(), "phase": self._phase.copy(),
                "decoupling_condition": self._condition.copy()}  # fmt: skip

    def _gait_for(self, coords: StanceCoordinates) -> HZDGait:
        from bipedctl.hzd.hzd_gait import load_gait, shipped_gaits

        if self.gait is None:
            name = coords.robot.name
            if name not in shipped_gaits():
                raise ControllerError(
                    f"hzd: no shipped HZD gait for robot '{name}' (gait = \"auto\")",
                    f"design one (`bipedctl hzd design ROBOT --speed V --out GAIT.toml`) and"
                    f' pass gait = "GAIT.toml"; shipped: {", ".join(sorted(shipped_gaits()))}'
                    " (point feet, no virtual ankles: scenarios rabbit-hzd, bolt-hzd)",
                )
            self.gait = load_gait(name)
        self.gait.check_robot(coords.robot)
        return self.gait
