"""The reference a phase tracks, evaluated once at all its upcoming control samples.

When a phase begins, :class:`StepReferences` plans its reference from the gait
over the samples it may last: single support from the stance foot's anchor (past
its planned end, on a sensed plant, the swing foot keeps descending at
``touchdown_search_speed_mps`` until it feels the ground), double support from
where the front foot landed. :class:`PhaseReference` then serves θ_d, θ̇_d, θ̈_d
and the hip and swing-foot targets of each sample by index.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from bipedctl.gait import PaperGait
from bipedctl.gait.paper_gait import StepKinematics
from bipedctl.gait.polynomials import blend_offset
from bipedctl.scenarios.scenario import SimulationConfig


class ReferenceSample(NamedTuple):
    """The reference at one control sample.

    Attributes:
        theta, dtheta, ddtheta: θ_d [rad], θ̇_d [rad/s], θ̈_d [rad/s²].
        hip_m: World (x, z) hip target [m].
        foot_m: World (x, z) swing-foot target (DSP: the front foot) [m].
    """

    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    hip_m: np.ndarray
    foot_m: np.ndarray


#: A fixed-phase loop's reference: θ_d, θ̇_d, θ̈_d at a time [s].
ReferenceFunction = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class PhaseReference:
    """The reference of one phase at all its samples from ``first_sample`` on.

    Args:
        kinematics: The gait's kinematics at those samples.
        first_sample: Index of the phase's first control sample.
        anchor_m: World (x, z) of the stance foot the gait's targets are relative to.
        then: Kinematics that follow (the swing foot's search for the ground).
    """

    def __init__(
        self,
        kinematics: StepKinematics,
        first_sample: int,
        anchor_m: np.ndarray,
        then: StepKinematics | None = None,
    ) -> None:
        """Stack the kinematics (and ``then``'s) into per-sample arrays."""
        parts = (kinematics,) if then is None else (kinematics, then)
        self.first_sample = first_sample
        self.theta = np.concatenate([k.theta for k in parts])
        self.dtheta = np.concatenate([k.dtheta for k in parts])
        self.ddtheta = np.concatenate([k.ddtheta for k in parts])
        self.hip_m = np.concatenate([k.hip.position_m for k in parts]) + anchor_m
        self.foot_m = np.concatenate([k.foot.position_m for k in parts]) + anchor_m
        self._last = len(self.theta) - 1
        self._zero = np.zeros(5)

    def at(self, sample: int) -> ReferenceSample:
        """The reference at ``sample``; past the end: the last θ_d and targets, at rest."""
        index = sample - self.first_sample
        if index < 0:
            raise RuntimeError(f"sample {sample} precedes its phase's first sample")  # a bug
        if index > self._last:
            index = self._last
            rates = self._zero, self._zero
        else:
            rates = self.dtheta[index], self.ddtheta[index]
        return ReferenceSample(self.theta[index], *rates, self.hip_m[index], self.foot_m[index])


class HeldReference:
    """A fixed-phase loop's reference: a function of time, no Cartesian targets.

    Args:
        function: θ_d, θ̇_d, θ̈_d at a time.
        control_period_s: T_c [s] (sample n is at n T_c).
    """

    def __init__(self, function: ReferenceFunction, control_period_s: float) -> None:
        """Keep the function; the targets are NaN (there is no gait)."""
        self._function = function
        self._period_s = control_period_s
        self._none = np.full(2, np.nan)

    def at(self, sample: int) -> ReferenceSample:
        """The reference at ``sample``."""
        theta, dtheta, ddtheta = self._function(sample * self._period_s)
        return ReferenceSample(theta, dtheta, ddtheta, self._none, self._none)


class StepReferences:
    """Plans each phase's :class:`PhaseReference` from the gait.

    Args:
        gait: The planned gait (nominal robot).
        simulation: The scenario's simulation settings (blend, late limit, search speed).
        control_period_s: T_c [s].
        searches: Whether past the SSP reference the swing foot seeks the ground (a
            plant whose contacts are sensed).
    """

    def __init__(
        self,
        gait: PaperGait,
        simulation: SimulationConfig,
        control_period_s: float,
        searches: bool,
    ) -> None:
        """Keep the gait's resolved parameters."""
        self.gait = gait
        self.params = gait.parameters.resolved()
        self.simulation = simulation
        self.control_period_s = control_period_s
        self.searches = searches

    def single_support(
        self,
        t: float,
        first_sample: int,
        anchor_m: np.ndarray,
        start: tuple[np.ndarray, np.ndarray] | None = None,
        blend_s: float | None = None,
    ) -> PhaseReference:
        """The SSP reference from t; from (θ, θ̇) ``start``, blended in over ``blend_s``.

        ``blend_s`` defaults to ``simulation.reference_blend_s`` (the first step's);
        0 leaves the planned reference as it is.
        """
        duration = self.params.ssp_duration_s
        period = self.control_period_s
        span, search = duration, None
        if self.searches:
            extra = int(math.ceil(self.simulation.late_touchdown_limit_s / period))
            span += extra * period
        times = self._sample_times(first_sample, span) - t
        if self.searches:
            speed = self.simulation.touchdown_search_speed_mps
            search = self.gait.touchdown_search(times[times >= duration] - duration, speed)
            times = times[times < duration]
        times = np.clip(times, 0.0, duration * (1 - 1e-12))
        reference = PhaseReference(self.gait.kinematics(times), first_sample, anchor_m, search)
        blend = self.simulation.reference_blend_s if blend_s is None else blend_s
        if start is not None and blend > 0.0:
            offset = start[0] - reference.theta[0], start[1] - reference.dtheta[0]
            since = (first_sample + np.arange(len(reference.theta))) * period - t
            delta = blend_offset(*offset, blend, since)
            reference.theta = reference.theta + delta[0]
            reference.dtheta = reference.dtheta + delta[1]
            reference.ddtheta = reference.ddtheta + delta[2]
        return reference

    def double_support(
        self,
        t: float,
        first_sample: int,
        anchor_m: np.ndarray,
        front_x_m: float,
        touchdown_time_s: float,
    ) -> PhaseReference:
        """The DSP reference from t, the front foot ``front_x_m`` ahead of the rear anchor."""
        p = self.params
        times = self._sample_times(first_sample, p.dsp_duration_s) - t
        times = p.ssp_duration_s + np.clip(times, 0.0, p.dsp_duration_s)
        kinematics = self.gait.kinematics(
            times, front_foot_x_m=front_x_m, touchdown_time_s=touchdown_time_s
        )
        return PhaseReference(kinematics, first_sample, anchor_m)

    def _sample_times(self, first_sample: int, duration_s: float) -> np.ndarray:
        count = int(math.ceil(duration_s / self.control_period_s)) + 2
        return (first_sample + np.arange(count)) * self.control_period_s
