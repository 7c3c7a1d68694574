"""The model layer: what bipedctl knows of a robot's dynamics, for plant and controller alike.

* :class:`Robot` (:mod:`~bipedctl.model.robot`): the Pinocchio model of a URDF +
  spec on a planar floating base, immutable (perturbed and payload copies);
* :class:`StanceCoordinates` (:mod:`~bipedctl.model.coordinates`): the paper's θ
  rooted at a stance foot and the reduced dynamics D θ̈ + h = Tθ;
* :class:`NominalModel` (:mod:`~bipedctl.model.nominal`): that dynamics at one
  measured state, evaluated on demand (what a controller may know);
* :class:`Phase` (:mod:`~bipedctl.model.phase`): the discrete phases of walking;
* :mod:`~bipedctl.model.linalg`: the small dense solves every layer shares.
"""

from bipedctl.model.coordinates import CompiledStanceCoordinates, StanceCoordinates
from bipedctl.model.nominal import NominalModel
from bipedctl.model.phase import Phase
from bipedctl.model.robot import (
    Leg,
    Robot,
    build_robot,
    check_side,
    load_robot,
    other_side,
    shipped_robot_specs,
)
from bipedctl.robot.spec import SIDES

__all__ = [
    "SIDES",
    "CompiledStanceCoordinates",
    "Leg",
    "NominalModel",
    "Phase",
    "Robot",
    "StanceCoordinates",
    "build_robot",
    "check_side",
    "load_robot",
    "other_side",
    "shipped_robot_specs",
]
