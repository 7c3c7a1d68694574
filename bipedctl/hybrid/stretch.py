r"""Quiet stretches: the control samples where nothing can happen, run whole in the compiled core.

Most samples of a walk change nothing discrete: no guard fires, no event is due,
the feasibility layer keeps its plan. On the compiled core, for a frictional plant
and a law with a compiled twin (:meth:`~bipedctl.controllers.Controller.compiled_twin`:
ANFTSM's, NFTSM's, SMC's and CTC's), :class:`QuietStretch` hands such samples to the core
in one call
(``cpp/stretch.cpp``), which makes each of them as :meth:`ClosedLoop.step
<bipedctl.hybrid.closed_loop.ClosedLoop.step>` would: the sampled guards on the foot
sensors, θ = A q + c, the reference, the reduced model, the law, the actuation and
the layer's bookkeeping, the plant step, the log row, the landmarks, the sensors,
arming and the fall guard. A sample is run whole or not at all: the core stops
before one whose sampled or timed guard would fire, that reaches the run's end or a
disturbance, whose law would raise or return a Tθ that is not finite, whose
actuation the Python path must answer, that starts an infeasible stretch or binds a
constraint not logged before; Python then steps it (and the events it brings) as
before. A fall found after a sample's plant step is applied by the phase machine.

The twin's arithmetic is the reference's, in its order, so a run with stretches
equals the same run without them to rounding (``tests/test_stretch.py``); a
``Simulator(..., stretches=False)`` or ``simulation.backend = "python"`` runs every
sample in Python.
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from bipedctl.controllers.base import CompiledTwin
from bipedctl.hybrid.phase_machine import PhaseMachine
from bipedctl.hybrid.phase_table import GuardKind
from bipedctl.hybrid.references import PhaseReference
from bipedctl.hybrid.stages import CompiledActuation
from bipedctl.hybrid.trajectory import PHASE_CODES, SIDE_CODES
from bipedctl.model import SIDES, Phase
from bipedctl.plant.frictional import FrictionalPlant

if TYPE_CHECKING:
    from bipedctl.hybrid.closed_loop import ClosedLoop

#: The guards of a sensed plant's phase table that the core evaluates, by (phase, kind).
#: A table that differs (an edge added or renamed) runs every sample in Python.
CORE_GUARDS: dict[tuple[Phase, GuardKind], frozenset[str]] = {
    (Phase.SSP, "state"): frozenset(),
    (Phase.SSP, "timed"): frozenset(),
    (Phase.SSP, "sampled"): frozenset({"swing_foot_force_margin_N", "touchdown_overrun_margin_s"}),
    (Phase.SSP, "step"): frozenset({"fall_margin"}),
    (Phase.DSP, "state"): frozenset(),
    (Phase.DSP, "timed"): frozenset({"dsp_time_remaining_s"}),
    (Phase.DSP, "sampled"): frozenset({"rear_foot_force_margin_N"}),
    (Phase.DSP, "step"): frozenset({"fall_margin"}),
}


class QuietStretch:
    """A closed loop's quiet samples in the compiled core (module docstring).

    Build it with :func:`quiet_stretch`, which says whether the loop can have one.

    Args:
        loop: The closed loop.
        twin: Its law's compiled twin.
        core: The compiled core module.
    """

    def __init__(self, loop: ClosedLoop, twin: CompiledTwin, core: ModuleType) -> None:
        """Keep the loop and its law's twin; the core's part is built at the first run."""
        self.loop = loop
        self.twin = twin
        self._core = core
        self._stretch: Any = None  # built at the first run: the phase machine's constants
        self._out: _Buffers | None = None
        self._checked: PhaseMachine | None = None
        self._table_ok = False
        #: Samples run in the core so far (over every run of the loop).
        self.samples_run = 0

    def run(self, max_samples: int) -> int:
        """Run up to ``max_samples`` quiet samples from the loop's state; how many ran.

        0 when the next sample is Python's (:meth:`ClosedLoop.step
        <bipedctl.hybrid.closed_loop.ClosedLoop.step>`); the loop's state, log, law,
        sensors, actuation, plant and phase machine are left as its steps would leave them.
        """
        loop = self.loop
        machine, plant, log, actuation = loop.machine, loop.plant, loop.log, loop.actuation
        reference = machine.reference
        if (
            machine.done
            or machine.phase not in (Phase.SSP, Phase.DSP)
            or not isinstance(reference, PhaseReference)
            or type(plant) is not FrictionalPlant  # a subclass may change what a step does
            or plant.compiled_stepper is None
            or log is None
            or log.rows is None
            or loop.disturbances.active
            or type(actuation) is not CompiledActuation
        ):
            return 0
        assert isinstance(plant, FrictionalPlant) and isinstance(actuation, CompiledActuation)
        plan = actuation.registered_plan(machine.phase, machine.stance)
        if plan is None or not self._table_is_the_cores(machine):
            return 0
        stretch = self._stretch or self.build()
        self.twin.load()
        feet_down = machine.feet_down
        sensors = loop.sensors
        start = loop.samples
        out = self._buffers(loop)
        out.scalars[1] = start  # no sample ran, whatever stops the call
        try:
            stretch.run(
                plant.compiled_stepper, self.twin.core, machine.phase is Phase.SSP,
                SIDES.index(machine.stance), machine.phase_start_s, machine.stance_anchor_z,
                float(PHASE_CODES[machine.phase.value]), float(SIDE_CODES[machine.stance]),
                float(machine.step_index), feet_down.astype(float),
                loop.moment_map(), reference.first_sample, reference.theta,
                reference.dtheta, reference.ddtheta, reference.hip_m, reference.foot_m, plan[0],
                plan[1], max_samples, machine.t_end_s, loop.disturbances.quiet_until_s, start,
                loop.t_previous_s, *loop.state, machine.landmarks, machine.armed,
                actuation.status, actuation.binding_code, sensors.window_N,
                sensors.foot_forces_N, log.rows, out.q, out.v, out.landmarks, out.window,
                out.foot_forces, out.scalars,
            )  # fmt: skip
        finally:  # a Ctrl-C raised as the call returns: the samples it ran are kept
            ran = self._hand_back(out, start)
        return ran

    def _hand_back(self, out: _Buffers, start: int) -> int:
        """The state a stretch ended in, into the loop and its stages; how many samples ran."""
        end, sample, t_previous, armed, status, binding = out.scalars.tolist()
        ran = int(sample) - start
        if ran == 0:
            return 0
        loop = self.loop
        machine, plant, log, actuation = loop.machine, loop.plant, loop.log, loop.actuation
        assert log is not None and isinstance(actuation, CompiledActuation)
        assert isinstance(plant, FrictionalPlant)
        q, v = out.q.copy(), out.v.copy()
        self.samples_run += ran
        loop.resume_after_stretch(q, v, int(sample), t_previous)
        log.count = int(sample)
        machine.landmarks, machine.armed = out.landmarks.copy(), bool(armed)
        loop.sensors.window_N[:] = out.window
        loop.sensors.foot_forces_N = out.foot_forces.copy()
        actuation.status, actuation.binding_code = int(status), int(binding)
        plant.stepped_in_core(q)
        self.twin.store()
        if end == self._core.STRETCH_STEP_GUARDS:  # a fall after the last sample's step
            t_sub = (int(sample) - 1) * loop.control_period_s + loop.setup.plant_dt_s
            machine.after_step(t_sub, plant, q, v)
        return ran

    def _table_is_the_cores(self, machine: PhaseMachine) -> bool:
        """Whether ``machine``'s sensed guards are the ones the core evaluates (CORE_GUARDS)."""
        if self._checked is not machine:
            table = {key: frozenset(edge.guard for edge in machine.machine[key])
                     for key in CORE_GUARDS}  # fmt: skip
            self._checked, self._table_ok = machine, table == CORE_GUARDS
        return self._table_ok

    def _buffers(self, loop: ClosedLoop) -> _Buffers:
        q, v = loop.state
        window = loop.sensors.window_N
        out = self._out
        if out is None or len(out.q) != len(q) or len(out.window) != len(window):
            out = _Buffers(np.empty(len(q)), np.empty(len(v)), np.empty((3, 2)),
                           np.empty(len(window)), np.empty((2, 2)), np.empty(6))  # fmt: skip
            self._out = out
        return out

    def build(self) -> Any:
        """Hand the loop's maps and its phase machine's thresholds to the core (first run)."""
        loop, machine = self.loop, self.loop.machine
        setup, cfg = loop.setup, loop.setup.scenario.simulation
        (a_left, c_left), (a_right, c_right) = (setup.coords[side].generalized_map
                                                for side in SIDES)  # fmt: skip
        actuation = loop.actuation
        assert isinstance(actuation, CompiledActuation)
        self._stretch = self._core.Stretch(
            actuation.core, setup.coords["left"].rooted_model,  # type: ignore[attr-defined]
            setup.coords["right"].rooted_model,  # type: ignore[attr-defined]
            a_left, c_left, a_right, c_right, loop.selection, loop.control_period_s,
            setup.plant_dt_s, machine.touchdown_force_N, cfg.touchdown_arm_height_m,
            machine.fall_hip_height_m, cfg.fall_torso_pitch_rad, cfg.late_touchdown_limit_s,
            machine.ssp_duration_s, machine.dsp_duration_s,
        )  # fmt: skip
        return self._stretch


class _Buffers(NamedTuple):
    """Where the core writes the state a stretch ends in (kept across stretches)."""

    q: np.ndarray
    v: np.ndarray
    landmarks: np.ndarray
    window: np.ndarray
    foot_forces: np.ndarray
    scalars: np.ndarray  # end, sample, t_previous_s, armed, status, binding code


def quiet_stretch(loop: ClosedLoop) -> QuietStretch | None:
    """The loop's :class:`QuietStretch`, or None where every sample must run in Python.

    A stretch needs the compiled core, a frictional plant stepped by it (the class
    itself: a subclass may change what a step does), one plant step per control
    period, sensors without noise and a law with a compiled twin; each run also needs
    a phase machine whose sensed guards are the core's (:data:`CORE_GUARDS`).
    """
    setup = loop.setup
    if setup.core is None or setup.substeps != 1 or not loop.sensors.quiet:
        return None
    plant = loop.plant
    if type(plant) is not FrictionalPlant or plant.compiled_stepper is None:
        return None
    if type(loop.actuation) is not CompiledActuation:
        return None
    twin = loop.controller.compiled_twin()
    if twin is None:
        return None
    return QuietStretch(loop, twin, setup.core)


__all__ = ["CORE_GUARDS", "QuietStretch", "quiet_stretch"]
