"""Controllers: the plug-in contract, the registry and the shipped laws.

Importing this package registers the shipped controllers (``anftsm``, ``nftsm``,
``smc``, ``ctc``, ``pd``, ``hzd``, and ``policy``: a trained residual policy on its
law, ``policy:FILE``). Third-party controllers load by ``"package.module:Class"``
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
from bipedctl.controllers.policy import (
    Policy,
    PolicyController,
    ResidualLaw,
    load_policy,
    shipped_policies,
)
from bipedctl.controllers.registry import (
    available_controllers,
    controller_class,
    load_entry_point_controllers,
    make_controller,
    register_controller,
    split_reference,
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
    "Policy",
    "PolicyController",
    "ResidualLaw",
    "SurfaceParameterWarning",
    "TerminalSurface",
    "available_controllers",
    "check_controller",
    "computed_torque",
    "controller_class",
    "joint_gains",
    "load_entry_point_controllers",
    "load_policy",
    "make_controller",
    "model_bias",
    "register_controller",
    "shipped_policies",
    "split_reference",
]
