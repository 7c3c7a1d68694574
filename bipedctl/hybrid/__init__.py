"""The hybrid system: phase table and machine, the stages of a sample, the simulator, the log."""

from bipedctl.hybrid.closed_loop import ClosedLoop, Sample, locate_crossing
from bipedctl.hybrid.phase_table import TRANSITIONS, Outcome, Phase, Transition
from bipedctl.hybrid.setup import RunSetup
from bipedctl.hybrid.simulator import Simulator, closed_loop, simulate
from bipedctl.hybrid.trajectory import Trajectory, TrajectoryFileError

__all__ = [
    "TRANSITIONS",
    "ClosedLoop",
    "Outcome",
    "Phase",
    "RunSetup",
    "Sample",
    "Simulator",
    "Trajectory",
    "TrajectoryFileError",
    "Transition",
    "closed_loop",
    "locate_crossing",
    "simulate",
]
