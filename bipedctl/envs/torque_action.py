"""The joint-torque action: the agent's torques replace the actuation stage's output.

With ``action = "torque"`` the agent's action a ∈ [−1, 1]^actuators is the joint
torques u = a ⊙ ū (ū: the robot's torque limits), and no law runs (the loop's law
is :class:`ZeroLaw`: the trajectory's Tθ is zero). What the phase still decides:

* a swing foot body is held level by its servo (robots with soles), as in every run;
* a point foot that is not on the ground takes no ankle torque (the virtual ankle
  acts between ground and shank);
* the motors saturate u at their limits where the scenario applies them.

The feasibility layer does not run: it maps a Tθ, and there is none.
"""

from __future__ import annotations

import numpy as np

from bipedctl.actuation import saturate
from bipedctl.controllers import Controller, Observation, Phase
from bipedctl.hybrid.stages import Actuated, Actuation
from bipedctl.model import SIDES, Robot, other_side


class ZeroLaw(Controller):
    """Tθ = 0 at every sample: the law of a run whose joint torques come from elsewhere."""

    def reset(self) -> None:
        """Nothing to clear."""

    def compute(self, observation: Observation) -> np.ndarray:
        """Zero (5) [N·m]."""
        return np.zeros(5)


class DirectTorques(Actuation):
    """An actuation stage whose joint torques are set from outside (:attr:`u_Nm`).

    Args:
        actuation: The scenario's actuation stage (its maps, servo and limits).
        robot: The nominal robot (which feet are point feet).

    Attributes:
        u_Nm: The joint torques of the next sample, actuator order [N·m].
    """

    def __init__(self, actuation: Actuation, robot: Robot) -> None:
        """Keep the scenario's servo and limits; no feasibility layer."""
        super().__init__(actuation.coords, None, actuation.foot_servo, actuation.torque_limits_Nm)
        names = robot.actuator_names
        self._point_ankles = {
            side: names.index(f"{side}_ankle")
            for side in SIDES
            if not robot.leg(side).has_sole and f"{side}_ankle" in names
        }
        self.u_Nm = np.zeros(len(names))

    def actuate(
        self, observation: Observation, T_theta: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> Actuated:
        """(u asked, u applied, None): :attr:`u_Nm` with the phase's rules (module docstring)."""
        u_command = np.array(self.u_Nm, dtype=float)
        swing = other_side(observation.stance)
        if observation.phase is Phase.SSP:
            if self.foot_servo is not None:
                servo = self.foot_servo
                u_command[servo.ankle_index(swing)] = servo.torque_Nm(q, v, swing)
            if swing in self._point_ankles:
                u_command[self._point_ankles[swing]] = 0.0
        limits = self.torque_limits_Nm
        u = u_command if limits is None else saturate(u_command, limits)
        return Actuated(u_command, u, None)
