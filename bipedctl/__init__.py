"""bipedctl: simulate and control planar bipedal robots described by URDF.

The curated public API::

    import bipedctl as bc
    robot = bc.load_robot("five_link")                # shipped robot, or a URDF path (+ spec=)
    plant = robot.perturbed(mass_scale=1.2, inertia_scale=1.2)
    gait = bc.PaperGait()                             # reading R1 defaults
    ref = gait.reference(0.25)
    coords = bc.StanceCoordinates(robot, stance="left")
    D, h = coords.dynamics(ref.theta, ref.dtheta)     # D θ̈ + h = Tθ, paper coordinates
    ctrl = bc.make_controller("anftsm")
    traj = bc.simulate(bc.load_scenario("paper"), controller=ctrl)
    summary = bc.summarize(traj)

A run a controller or Ctrl-C stops raises :class:`ControllerFailure` or
:class:`RunInterrupted` (both :class:`RunAborted`), whose ``trajectory`` holds
the samples so far.

The sweeps (Dask, pyarrow) are imported on first use of :func:`sweep`: a
simulation does not load them.
"""

from typing import Any

from bipedctl.controllers import (
    Controller,
    Observation,
    available_controllers,
    check_controller,
    load_entry_point_controllers,
    make_controller,
    register_controller,
)
from bipedctl.errors import (
    BipedctlError,
    ConfigurationError,
    ControllerError,
    ControllerFailure,
    GaitInfeasible,
    RobotNotFoundError,
    RunAborted,
    RunInterrupted,
    SpecError,
    URDFError,
)
from bipedctl.gait import PaperGait, Reference
from bipedctl.hybrid import ClosedLoop, Simulator, Trajectory, closed_loop, simulate
from bipedctl.model import Robot, load_robot, shipped_robot_specs
from bipedctl.model.coordinates import StanceCoordinates
from bipedctl.outputs.metrics import summarize
from bipedctl.provenance import __version__
from bipedctl.scenarios.scenario import Scenario, ScenarioError, load_scenario, shipped_scenarios


def sweep(*args: Any, **kwargs: Any) -> Any:
    """:func:`bipedctl.sweeps.sweep`: run or resume a robustness study; a pyarrow Table.

    Imported on first use: a simulation does not load Dask or pyarrow.
    """
    from bipedctl.sweeps import sweep as run_sweep

    return run_sweep(*args, **kwargs)


__all__ = [
    "BipedctlError",
    "ClosedLoop",
    "ConfigurationError",
    "Controller",
    "ControllerError",
    "ControllerFailure",
    "GaitInfeasible",
    "Observation",
    "PaperGait",
    "Reference",
    "Robot",
    "RobotNotFoundError",
    "RunAborted",
    "RunInterrupted",
    "Scenario",
    "ScenarioError",
    "Simulator",
    "SpecError",
    "StanceCoordinates",
    "Trajectory",
    "URDFError",
    "__version__",
    "available_controllers",
    "check_controller",
    "closed_loop",
    "load_entry_point_controllers",
    "load_robot",
    "load_scenario",
    "make_controller",
    "register_controller",
    "shipped_robot_specs",
    "shipped_scenarios",
    "simulate",
    "summarize",
    "sweep",
]
