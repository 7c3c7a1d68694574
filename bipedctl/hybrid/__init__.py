"""The hybrid system: the closed-loop sample, phases and transitions, the simulator, the log."""

from bipedctl.hybrid.closed_loop import ClosedLoop, Sample
from bipedctl.hybrid.phase_table import TRANSITIONS, Phase, Transition
from bipedctl.hybrid.simulator import Simulator, closed_loop, locate_crossing, simulate
from bipedctl.hybrid.trajectory import Trajectory, TrajectoryFileError

__all__ = [
    "TRANSITIONS",
    "ClosedLoop",
    "Sample",
    "closed_loop",
    "Phase",
    "Simulator",
    "Trajectory",
    "TrajectoryFileError",
    "Transition",
    "locate_crossing",
    "simulate",
]
