"""The plant: the robot's true dynamics on the ground, one module per contact model.

The joint torques u the actuation layer (:mod:`bipedctl.actuation`) delivers, as
τ = S u plus external loads, drive one contact model, chosen by name
(``plant.contact`` of a scenario, :func:`plant_class`):

* ``ideal`` (:class:`IdealPlant`): bilateral feet held by the phase machine,
  plastic impacts, RK4; the paper's assumption, exact;
* ``frictional`` (:class:`FrictionalPlant`): unilateral contact points with
  Coulomb friction, time-stepped with Pinocchio's constraint solver;
* ``mujoco`` (``bipedctl.plant.mujoco``, extra ``bipedctl[mujoco]``): the same
  plant model stepped by MuJoCo's soft-contact solver.

Every plant reports the ground force on every contact point and its status
(:meth:`Plant.contact_report`). A new contact model is a :class:`Plant` subclass
in its own module, registered with :func:`register_plant`; nothing else changes.
"""

from bipedctl.plant.frictional import CoulombContacts, FrictionalPlant, FrictionalSettings
from bipedctl.plant.ideal import BaumgarteGains, IdealPlant
from bipedctl.plant.interface import (
    DEFAULT_FRICTION_COEFFICIENT,
    DEFAULT_PLANT_DT_S,
    ContactPoint,
    ContactReport,
    ContactStatus,
    Plant,
    PlantOptions,
    SolverRecord,
    contact_points,
)
from bipedctl.plant.registry import (
    PlantError,
    available_plants,
    plant_class,
    register_plant,
    register_plant_reference,
)

register_plant_reference("mujoco", "bipedctl.plant.mujoco:MujocoPlant", extra="mujoco")

__all__ = [
    "DEFAULT_FRICTION_COEFFICIENT",
    "DEFAULT_PLANT_DT_S",
    "BaumgarteGains",
    "ContactPoint",
    "ContactReport",
    "ContactStatus",
    "CoulombContacts",
    "FrictionalPlant",
    "FrictionalSettings",
    "IdealPlant",
    "Plant",
    "PlantError",
    "PlantOptions",
    "SolverRecord",
    "available_plants",
    "contact_points",
    "plant_class",
    "register_plant",
    "register_plant_reference",
]
