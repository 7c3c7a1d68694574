r"""Gait parameters for any robot, derived from its leg length.

Reading R1 (the paper's gait on the seed robot, legs L₀ = 0.634 m) is scaled to a
robot with legs L = thigh + shank by geometric similarity in space and Froude
similarity in time (the same v²/(gL), so the same dynamic regime):

.. math::

    H_h = 0.92 L,\quad S_L = 0.90 L,\quad H_m = 0.08 L,\quad S_{S0} = 0.19 L,\quad
    T_S = 0.6\,\mathrm{s} \sqrt{L / L_0},\quad T_D = 0.1\,\mathrm{s} \sqrt{L / L_0}.

The fractions are R1's (0.946 L, 0.946 L, 0.079 L, 0.189 L) with the hip a little
lower and the step a little shorter, so the stance and swing legs keep ~2 % of
their length in reach instead of R1's 1 % (6.4 mm). The result is checked with
:meth:`PaperGait.check`; if the robot still cannot follow it, the step length is
reduced to 95 % of the largest feasible one, and if none exists
:class:`~bipedctl.errors.GaitInfeasible` is raised.
"""

from __future__ import annotations

import math
from dataclasses import asdict, replace

from bipedctl.errors import GaitInfeasible
from bipedctl.gait.paper_gait import GaitParameters, PaperGait
from bipedctl.model import Robot

#: Leg length of the seed robot, for which reading R1 was written [m].
R1_LEG_LENGTH_M = 0.634
HIP_HEIGHT_FRACTION = 0.92
STEP_LENGTH_FRACTION = 0.90
CLEARANCE_FRACTION = 0.08
HIP_START_FRACTION = 0.19
R1_SSP_DURATION_S = 0.6
R1_DSP_DURATION_S = 0.1


def gait_parameters_for(robot: Robot) -> GaitParameters:
    """The leg-length rule applied to ``robot``, checked for feasibility.

    Raises:
        GaitInfeasible: Not even a shorter step is feasible for this robot.
    """
    leg = robot.leg("left")
    length = leg.thigh_length_m + leg.shank_length_m
    time_scale = math.sqrt(length / R1_LEG_LENGTH_M)
    parameters = GaitParameters(
        step_length_m=STEP_LENGTH_FRACTION * length,
        ssp_duration_s=R1_SSP_DURATION_S * time_scale,
        dsp_duration_s=R1_DSP_DURATION_S * time_scale,
        clearance_m=CLEARANCE_FRACTION * length,
        hip_height_m=HIP_HEIGHT_FRACTION * length,
        hip_start_m=HIP_START_FRACTION * length,
    )
    gait = PaperGait(robot, **_given(parameters))
    try:
        gait.check()
    except GaitInfeasible as infeasible:
        if infeasible.max_step_length_m is None:
            raise
        parameters = replace(parameters, step_length_m=0.95 * infeasible.max_step_length_m)
        PaperGait(robot, **_given(parameters)).check()
    return parameters


def _given(parameters: GaitParameters) -> dict[str, object]:
    return {k: v for k, v in asdict(parameters).items() if v is not None}
