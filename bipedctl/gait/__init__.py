"""Gait planning: the paper's gait (reading R1), leg inverse kinematics, feasibility.

Usage::

    gait = PaperGait()           # reading R1 defaults on the shipped five_link robot
    ref = gait.reference(t)      # .phase, .theta, .dtheta, .ddtheta and Cartesian targets
    report = gait.check()        # raises GaitInfeasible if the robot cannot follow it
    analysis = analyze_reference(gait)   # inverse dynamics: torques, forces, ZMP vs the sole

``analyze_reference`` and ``ReferenceAnalysis`` are imported on first use: a
simulation does not need them.
"""

from typing import Any

from bipedctl.errors import GaitInfeasible
from bipedctl.gait.gait_check import FeasibilityReport
from bipedctl.gait.paper_gait import GaitParameters, PaperGait, Reference
from bipedctl.gait.zmp import whole_body_zmp_x


def __getattr__(name: str) -> Any:
    """``analyze_reference`` and ``ReferenceAnalysis``, imported on first use (not simulated)."""
    if name in ("ReferenceAnalysis", "analyze_reference"):
        from bipedctl.gait import reference_analysis

        return getattr(reference_analysis, name)
    raise AttributeError(f"module 'bipedctl.gait' has no attribute {name!r}")


__all__ = [
    "FeasibilityReport",
    "GaitInfeasible",
    "GaitParameters",
    "PaperGait",
    "Reference",
    "ReferenceAnalysis",
    "analyze_reference",
    "whole_body_zmp_x",
]
