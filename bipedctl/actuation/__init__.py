"""Actuation: the controller's Tθ → the joint torques u the feet and motors can deliver.

* :mod:`~bipedctl.actuation.torque_maps`: the paper-literal maps (single support's
  5×5 map, double support's minimum-norm split) and the motors' saturation;
* :mod:`~bipedctl.actuation.foot_servo`: the ankle servo holding a swing foot body level;
* :mod:`~bipedctl.actuation.feasibility_layer`: the small QP that turns a command into
  the closest one the feet (unilateral, friction, CoP) and motors can deliver.

Everything here works on the NOMINAL model: it is what a robot's controller
computes, not the plant's physics.
"""

from bipedctl.actuation.feasibility_layer import (
    FeasibilityLayer,
    FeasibilitySettings,
    FeasibilityStatus,
    FeasibleTorques,
)
from bipedctl.actuation.foot_servo import FootServo
from bipedctl.actuation.torque_maps import (
    allocate_double_support,
    double_support_plan,
    free_actuators,
    saturate,
    single_support_plan,
    single_support_torques,
)

__all__ = [
    "FeasibilityLayer",
    "FeasibilitySettings",
    "FeasibilityStatus",
    "FeasibleTorques",
    "FootServo",
    "allocate_double_support",
    "double_support_plan",
    "free_actuators",
    "saturate",
    "single_support_plan",
    "single_support_torques",
]
