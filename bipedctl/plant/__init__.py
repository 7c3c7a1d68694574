"""The plant: the robot's true dynamics on the ground, and the actuators that drive it.

Data flow per control sample: the controller's Tθ goes through the actuation
layer (:mod:`bipedctl.plant.actuation`: the single-support torque map, the
double-support allocation, the foot servo, saturation at the torque limits) to
joint torques u; τ = S u plus external loads drives one contact model:

* :class:`IdealPlant` (``contact = "ideal"``): bilateral feet held by the phase
  machine, plastic impacts, RK4; the paper's assumption, exact;
* :class:`FrictionalPlant` (``contact = "frictional"``): unilateral contact points
  with Coulomb friction, time-stepped with Pinocchio's constraint solver.

Both report the ground force on every contact point and its status.
"""

from bipedctl.plant.frictional import CoulombContacts, FrictionalPlant, FrictionalSettings
from bipedctl.plant.ideal import BaumgarteGains, IdealPlant
from bipedctl.plant.interface import (
    DEFAULT_PLANT_DT_S,
    ContactPoint,
    ContactStatus,
    Plant,
    contact_points,
)

__all__ = [
    "DEFAULT_PLANT_DT_S",
    "BaumgarteGains",
    "ContactPoint",
    "ContactStatus",
    "CoulombContacts",
    "FrictionalPlant",
    "FrictionalSettings",
    "IdealPlant",
    "Plant",
    "contact_points",
]
