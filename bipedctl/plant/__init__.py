"""The plant: the robot's true dynamics on the ground, one module per contact model.

The joint torques u the actuation layer (:mod:`bipedctl.actuation`) delivers, as
τ = S u plus external loads, drive one contact model:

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
