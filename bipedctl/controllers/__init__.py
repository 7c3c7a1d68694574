"""Controllers: the plug-in contract, the registry and the shipped laws.

Importing this package registers the shipped controllers (``anftsm``, ``nftsm``,
``smc``, ``ctc``, ``pd``). Third-party controllers load by ``"package.module:Class"``
in :func:`make_controller`, or from the ``bipedctl.controllers`` entry-point group
by an explicit :func:`load_entry_point_controllers` call.
"""

from bipedctl.controllers.anftsm import ANFTSM
from bipedctl.controllers.base import Controller
from bipedctl.controllers.contract import check_controller, joint_gains
from bipedctl.controllers.ctc import CTC, computed_torque, model_bias
from bipedctl.controllers.hzd import HZD
from bipedctl.controllers.nftsm import NFTSM
from bipedctl.controllers.observation import NominalModel, Observation, Phase
from bipedctl.controllers.pd import PDGravity
from bipedctl.controllers.registry import (
    available_controllers,
    controller_class,
    load_entry_point_controllers,
    make_controller,
    register_controller,
)
from bipedctl.controllers.sliding import SurfaceParameterWarning, TerminalSurface
from bipedctl.controllers.smc import SMC

__all__ = [
    "ANFTSM",
    "CTC",
    "HZD",
    "NFTSM",
    "SMC",
    "Controller",
    "NominalModel",
    "Observation",
    "PDGravity",
    "Phase",
    "SurfaceParameterWarning",
    "TerminalSurface",
    "available_controllers",
    "check_controller",
    "computed_torque",
    "controller_class",
    "joint_gains",
    "load_entry_point_controllers",
    "make_controller",
    "model_bias",
    "register_controller",
]
