"""The phase machine: the discrete state of walking, its guards and its resets.

The machine runs the edges of :data:`~bipedctl.hybrid.phase_table.TRANSITIONS`
that fit its plant (held or sensed contacts): it evaluates each edge's guard by
name, and when one reaches zero it enters the edge's target phase and applies
its reset by name:

* ``touchdown``: the swing foot lands (held contacts: the plastic impact of the
  feet that go down, with ``double_support = "none"`` the landing foot's alone and
  the legs swap at once); double support begins from where the foot is;
* ``swap``: double support ends, the front foot is the new stance foot (held
  contacts: the rear foot is let go), single support begins; after the last
  requested step the run has walked. On a sensed plant the rear foot may unload
  before the DSP reference ends (its load stays below the touchdown threshold for
  the sensing time): the legs swap then, as a robot's state machine would, and the
  new SSP reference blends from the measured state (``handover_blend_s``);
* ``fall``: the run fell, with the reason.

Its discrete state is the phase, the stance side, the step index and the
anchors of the feet; the continuous quantities its guards read are the plant's
landmarks (feet and hip) after each plant step (:meth:`PhaseMachine.track`) and
the foot force sensors (:class:`~bipedctl.hybrid.stages.Sensors`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from bipedctl.hybrid import events
from bipedctl.hybrid.phase_table import (
    ContactKind,
    GuardKind,
    Outcome,
    Transition,
    transitions_from,
)
from bipedctl.hybrid.references import ReferenceSample, StepReferences
from bipedctl.hybrid.stages import Sensors
from bipedctl.model import SIDES, Phase, StanceCoordinates, other_side
from bipedctl.plant import Plant
from bipedctl.scenarios.scenario import SimulationConfig

_SIDE_ROW = {side: row for row, side in enumerate(SIDES)}  # rows of Plant.landmarks_m
_EVENT_EPS_S = 1e-9


class Reference(Protocol):
    """What a phase's reference gives: the sample's θ_d, θ̇_d, θ̈_d and targets."""

    def at(self, sample: int) -> ReferenceSample:
        """The reference at control sample ``sample``."""


class PhaseMachine:
    """The hybrid system's discrete state and the phase table that changes it.

    Args:
        table: The edges to run: None for :data:`~bipedctl.hybrid.phase_table.TRANSITIONS`
            as it is when the machine is built, ``()`` for a loop held in one phase.
        contacts: The plant's kind of contacts ("held" or "sensed").
        references: The gait's reference per phase (None: a loop held in one phase).
        simulation: The scenario's simulation settings.
        coords: Stance coordinates per side (for the swap's event).
        control_period_s: T_c [s].
        t_end_s: The time limit [s].
        touchdown_force_N: The foot force sensors' touchdown threshold [N].
        fall_hip_height_m: Hip height below which the robot fell [m].
        sensors: The foot force sensors the touchdown guard reads.

    Attributes:
        phase, stance, swing: The current phase and sides (DSP: pre-swap labels).
        step_index: Steps completed.
        reference: The current phase's reference.
        feet_down: (left, right) booleans of the feet the phase has on the ground.
        outcome: How the run ended (FELL until it ends otherwise).
        done: Whether the run has ended.
        events: Touchdowns, swaps, falls ... so far, in time order.
    """

    def __init__(
        self,
        table: tuple[Transition, ...] | None,
        contacts: ContactKind,
        references: StepReferences | None,
        simulation: SimulationConfig,
        coords: dict[str, StanceCoordinates],
        control_period_s: float,
        t_end_s: float,
        touchdown_force_N: float,
        fall_hip_height_m: float,
        sensors: Sensors,
    ) -> None:
        """Index the table by (phase, kind); the machine starts with :meth:`start`."""
        self.contacts = contacts
        self.senses_forces = contacts == "sensed"
        self.references = references
        self.cfg = simulation
        self.coords = coords
        self.control_period_s = control_period_s
        self.t_end_s = t_end_s
        self.touchdown_force_N = touchdown_force_N
        self.fall_hip_height_m = fall_hip_height_m
        self.sensors = sensors
        self.machine: dict[tuple[Phase, GuardKind], tuple[Transition, ...]] = {
            (phase, kind): transitions_from(phase, kind, contacts, table)
            for phase in (Phase.SSP, Phase.DSP)
            for kind in ("state", "timed", "sampled", "step")
        }
        self.guards: dict[str, Callable[..., float]] = {
            "swing_foot_height_m": self._swing_height,
            "swing_foot_force_margin_N": self._swing_force_margin,
            "late_foot_height_margin_m": self._late_height_margin,
            "rear_foot_force_margin_N": self._rear_force_margin,
            "dsp_time_remaining_s": self._dsp_time_remaining,
            "touchdown_overrun_margin_s": self._touchdown_overrun_margin,
            "fall_margin": self._fall_margin,
        }
        self.ssp_duration_s = math.inf if references is None else references.params.ssp_duration_s
        self.dsp_duration_s = math.inf if references is None else references.params.dsp_duration_s
        # The discrete state (set by start); these defaults describe a machine not started.
        self.phase = Phase.SSP
        self.stance, self.swing = "left", "right"
        self.step_index = 0
        self.events: list[events.Event] = []
        self.outcome = Outcome.FELL
        self.fall_reason: str | None = None
        self.end_time_s: float | None = None
        self.done = False
        self.feet_down = _feet_mask(())
        self.stance_anchor = self.front_anchor = np.zeros(2)
        self.stance_anchor_z = 0.0
        self.armed = False
        self.phase_start_s = 0.0
        self.touchdown_time_in_ssp_s = 0.0
        self.landmarks = np.zeros((3, 2))
        self.reference: Reference = _NO_REFERENCE

    # -- the run's start and end ----------------------------------------------------------

    def start(
        self,
        plant: Plant,
        q: np.ndarray,
        v: np.ndarray,
        phase: Phase,
        stance: str,
        reference: Reference | None = None,
    ) -> None:
        """Begin in ``phase`` on ``stance`` at (q, v); the feet of the phase are held.

        Without ``reference`` the gait's single support is planned from t = 0,
        starting at the state's θ, θ̇ (blended in if the scenario says so).
        """
        self.phase = phase
        self.stance, self.swing = stance, other_side(stance)
        self.step_index = 0
        self.events = []
        self.outcome = Outcome.FELL
        self.fall_reason = None
        self.end_time_s = None
        self.done = False
        down = (stance,) if phase is Phase.SSP else SIDES
        plant.hold(q, list(down))
        self.feet_down = _feet_mask(down)
        self.stance_anchor = plant.foot_state(q, v, stance)[0]
        self.stance_anchor_z = float(self.stance_anchor[1])
        self.front_anchor = self.stance_anchor
        self.armed = False
        self.phase_start_s = 0.0
        self.touchdown_time_in_ssp_s = 0.0
        self.track(plant, q)
        if reference is not None:
            self.reference = reference
        else:
            assert self.references is not None  # a gait's run plans its references
            start = self.coords[stance].from_generalized(q, v)
            self.reference = self.references.single_support(0.0, 0, self.stance_anchor, start)

    def truncate(self, t: float) -> None:
        """The time limit came first."""
        self.outcome = Outcome.TRUNCATED
        reason = (f"time limit {self.t_end_s:.3f} s reached after {self.step_index} of"
                  f" {self.cfg.steps} steps")  # fmt: skip
        self.events.append(events.Truncated(t, reason))
        self.end_time_s = t

    def stop(self, t: float, outcome: Outcome, event: events.Event) -> None:
        """The run stops at ``t`` for a reason outside the table (controller, Ctrl-C)."""
        self.outcome = outcome
        self.end_time_s = t
        self.events.append(event)

    # -- what the guards read -------------------------------------------------------------

    def track(self, plant: Plant, q: np.ndarray) -> None:
        """The plant's landmarks (feet, hip) at q: what the guards and the log read."""
        self.landmarks = plant.landmarks_m(q)

    # -- transitions at samples, in steps and at instants ---------------------------------

    def at_sample(
        self, t: float, plant: Plant, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The sampled guards at a control sample (after the sensors' reading of it)."""
        if self.senses_forces:  # one force reading per sample: SSP's swing foot, DSP's rear foot
            self.sensors.push(_SIDE_ROW[self.swing if self.phase is Phase.SSP else self.stance])
        for transition in self.machine[(self.phase, "sampled")]:
            if self.guards[transition.guard](t, q, v) <= 0.0:
                return self.apply(transition, t, plant, q, v)
        return q, v

    def timed(self, t: float, dt: float) -> tuple[Transition, float] | None:
        """The timed transition due within (t, t + dt] and its time h after t, if any.

        h within a hair (1e-9 dt) of 0 or dt is snapped to it: a plant step of 1e-17 s
        is rounding, not physics (and on a time-stepping plant its φ/dt term is huge).
        """
        for transition in self.machine[(self.phase, "timed")]:
            remaining = self.guards[transition.guard](t)
            if remaining <= dt + 1e-12:
                h = min(max(remaining, 0.0), dt)
                snap = 1e-9 * dt
                return transition, 0.0 if h < snap else dt if dt - h < snap else h
        return None

    def state_edges(self) -> tuple[Transition, ...]:
        """The state guards watched inside plant steps (none until the swing foot is armed)."""
        return self.machine[(self.phase, "state")] if self.armed else ()

    def guard(self, transition: Transition) -> Callable[..., float]:
        """The guard function of ``transition``."""
        return self.guards[transition.guard]

    def after_step(
        self, t: float, plant: Plant, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """At the end of a plant step: sense, arm, then the step guards (falls).

        Returns:
            The state after a transition that ends the control period, else None.
        """
        if self.senses_forces:
            self.sensors.read_feet(plant)
        if self.phase is Phase.SSP and not self.armed:
            self._arm()
        for transition in self.machine[(self.phase, "step")]:
            if self.guards[transition.guard](q, v) <= 0.0:
                return self.apply(transition, t, plant, q, v)
        return None

    def apply(
        self, transition: Transition, t: float, plant: Plant, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Enter the target phase of ``transition`` at time t and apply its reset."""
        self.phase = transition.target
        if transition.reset == "touchdown":
            fallback = transition.guard == "late_foot_height_margin_m"
            return self._touchdown(t, plant, q, v, "fallback" if fallback else None,
                                   transition.guard)  # fmt: skip
        if transition.reset == "swap":
            lift_off = transition.guard == "rear_foot_force_margin_N"
            self._swap(t, plant, q, v, "lift-off" if lift_off else "timed")
            return q, v
        if transition.reset == "fall":
            self._fall(t, self._fall_reason(t, q, v, transition.guard))
            return q, v
        raise RuntimeError(f"no reset named {transition.reset!r}")  # pragma: no cover - a bug

    # -- resets ---------------------------------------------------------------------------

    def _touchdown(
        self,
        t: float,
        plant: Plant,
        q: np.ndarray,
        v: np.ndarray,
        timing: str | None,
        guard: str,
    ) -> tuple[np.ndarray, np.ndarray]:
        swing = self.swing
        position, velocity = plant.foot_state(q, v, swing)
        kinetic_before = plant.energy(q, v)[0]
        # Without double support the rear foot is let go at the impact: only the
        # landing foot takes part in it (held contacts; a sensed plant decides).
        no_dsp = self.cfg.double_support == "none"
        v_plus, impulses = plant.touch_down(q, v, (swing,) if no_dsp else SIDES)
        time_in_phase = t - self.phase_start_s
        if timing is None:
            late = time_in_phase - self.ssp_duration_s
            window = self.control_period_s
            timing = "early" if late < -window else "late" if late > window else "on_time"
        self.feet_down = _feet_mask(SIDES)
        self.front_anchor = position
        held = not self.senses_forces
        self.events.append(events.Touchdown(
            t, step=self.step_index, side=swing, timing=timing, guard=guard,
            time_in_ssp_s=time_in_phase, foot_height_m=float(position[1] - self.stance_anchor[1]),
            foot_velocity_mps=velocity.tolist(), kinetic_energy_before_J=kinetic_before,
            kinetic_energy_after_J=plant.energy(q, v_plus)[0],
            impulses_Ns={side: impulses[i].tolist() for i, side in enumerate(SIDES)} if held
            else None,
            sensed_normal_force_N=None if held
            else float(self.sensors.foot_forces_N[_SIDE_ROW[swing], 1]),
        ))  # fmt: skip
        self.armed = False  # a foot lands once per step
        self.touchdown_time_in_ssp_s = time_in_phase
        if no_dsp:
            self.phase = Phase.SSP
            self._swap(t, plant, q, v_plus, "touchdown")
            return q, v_plus
        self.sensors.window_N[:] = np.inf  # the rear foot's load: not yet seen to drop
        # The first sample at or after the touchdown: the next one for a crossing inside
        # a step, this one for a sampled guard (which fires at a sample instant).
        self.phase_start_s = t
        assert self.references is not None
        front_x = float(self.front_anchor[0] - self.stance_anchor[0])
        self.reference = self.references.double_support(
            t, self._first_sample_at(t), self.stance_anchor, front_x, self.touchdown_time_in_ssp_s
        )
        return q, v_plus

    def _swap(self, t: float, plant: Plant, q: np.ndarray, v: np.ndarray, cause: str) -> None:
        new_stance = other_side(self.stance)
        plant.lift(self.stance)
        self.feet_down = _feet_mask((new_stance,))
        theta_before, dtheta_before = self.coords[self.stance].from_generalized(q, v)
        theta_after, dtheta_after = self.coords[new_stance].from_generalized(q, v)
        self.events.append(events.Swap(
            t, step=self.step_index, new_stance=new_stance, theta_before=theta_before.tolist(),
            dtheta_before=dtheta_before.tolist(), theta_after=theta_after.tolist(),
            dtheta_after=dtheta_after.tolist(), cause=cause,
        ))  # fmt: skip
        self.step_index += 1
        self.stance, self.swing = new_stance, self.stance
        self.stance_anchor = self.front_anchor
        self.stance_anchor_z = float(self.stance_anchor[1])
        if self.step_index >= self.cfg.steps:
            self.done = True
            self.outcome = Outcome.WALKED
            self.end_time_s = t
            return
        self.armed = False
        self.sensors.window_N[:] = 0.0
        self.phase_start_s = t
        assert self.references is not None
        if cause == "lift-off":  # early: from where the robot is, into the planned step
            self.reference = self.references.single_support(
                t,
                self._first_sample_at(t),
                self.stance_anchor,
                (theta_after, dtheta_after),
                self.cfg.handover_blend_s,
            )
        else:
            self.reference = self.references.single_support(
                t, self._first_sample_at(t), self.stance_anchor
            )

    def _fall(self, t: float, reason: str) -> None:
        self.fall_reason = reason
        self.outcome = Outcome.FELL
        self.end_time_s = t
        self.events.append(events.Fallen(t, reason))
        self.done = True

    def _first_sample_at(self, t: float) -> int:
        """Index of the first control sample at or after t."""
        return int(math.ceil(t / self.control_period_s - 1e-9))

    # -- guards (TRANSITIONS names them) ----------------------------------------------------

    def _swing_height(self, q: np.ndarray, v: np.ndarray, landmarks: np.ndarray) -> float:
        """Swing-foot height above the stance foot [m] (held-contact touchdown, once armed).

        From ``landmarks`` (:meth:`Plant.landmarks_m` of q).
        """
        return float(landmarks[_SIDE_ROW[self.swing], 1]) - self.stance_anchor_z

    def swing_height_now(self) -> float:
        """Swing-foot height above the stance foot at the last plant step [m]."""
        return float(self.landmarks[_SIDE_ROW[self.swing], 1]) - self.stance_anchor_z

    def _hip_height_and_pitch(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float] | None:
        """(hip height above the stance foot [m], torso pitch [rad]); None if not finite.

        The hip point from the last plant step's landmarks (the state q); a NaN or inf
        anywhere in the state reaches the base within one step of the dynamics.
        """
        hip_height, pitch = float(self.landmarks[2, 1]) - self.stance_anchor_z, q.item(2)
        if not (math.isfinite(hip_height) and math.isfinite(pitch + v.item(1) + v.item(2))):
            return None
        return hip_height, pitch

    def _swing_force_margin(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """Threshold minus the swing foot's least sensed normal force over the debounce window.

        The window is the last ``touchdown_debounce_s`` of control samples (+inf until
        armed): a toe that brushes the ground and lifts again is not yet a touchdown.
        """
        if not self.armed:
            return math.inf
        return self.touchdown_force_N - float(self.sensors.window_N.min())

    def _late_height_margin(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """≤ 0 once the SSP reference has ended with the armed swing foot within tolerance."""
        if not self.armed:
            return math.inf
        ended = self.ssp_duration_s - _EVENT_EPS_S - (t - self.phase_start_s)
        return max(ended, self.swing_height_now() - self.cfg.touchdown_tolerance_m)

    def _rear_force_margin(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """The rear foot's largest sensed normal force over the window minus the threshold [N].

        ≤ 0 once its load has stayed below the touchdown threshold for the sensing
        time: the rear foot has lifted (+inf at the start of DSP, until read).
        """
        return float(self.sensors.window_N.max()) - self.touchdown_force_N

    def _dsp_time_remaining(self, t: float) -> float:
        """DSP reference time left at t [s]."""
        return self.phase_start_s + self.dsp_duration_s - t

    def _touchdown_overrun_margin(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """Time left before an SSP without touchdown is a fall [s]."""
        overrun = t - self.phase_start_s - self.ssp_duration_s
        return self.cfg.late_touchdown_limit_s - overrun

    def _fall_margin(self, q: np.ndarray, v: np.ndarray) -> float:
        """min(hip height − fall height, pitch bound − |pitch|); −inf for a non-finite state."""
        state = self._hip_height_and_pitch(q, v)
        if state is None:
            return -math.inf
        hip_height, pitch = state
        return min(hip_height - self.fall_hip_height_m, self.cfg.fall_torso_pitch_rad - abs(pitch))

    def _fall_reason(self, t: float, q: np.ndarray, v: np.ndarray, guard: str) -> str:
        if guard == "touchdown_overrun_margin_s":
            return (
                f"no touchdown {self.cfg.late_touchdown_limit_s} s after the SSP reference"
                f" ended (swing foot {self.swing_height_now() * 1e3:.1f} mm up)"
            )
        state = self._hip_height_and_pitch(q, v)
        if state is None:
            return "non-finite state"
        hip_height, pitch = state
        if hip_height < self.fall_hip_height_m:
            return f"hip height {hip_height:.3f} m below {self.fall_hip_height_m:.3f} m"
        return f"torso pitch {pitch:.3f} rad beyond ±{self.cfg.fall_torso_pitch_rad} rad"

    def _arm(self) -> None:
        """Arm the touchdown guards once the swing foot has lifted: risen and unloaded.

        Until then the lift-off at the start of SSP is not a touchdown (and the foot
        still on the ground does not count as landing).
        """
        unloaded = self.sensors.foot_forces_N[_SIDE_ROW[self.swing], 1] < self.touchdown_force_N
        self.armed = bool(self.swing_height_now() >= self.cfg.touchdown_arm_height_m and unloaded)


class _NoReference:
    """The reference of a machine not started."""

    def at(self, sample: int) -> ReferenceSample:
        raise RuntimeError("the phase machine has not started")  # a bug: start() first


_NO_REFERENCE = _NoReference()


def _feet_mask(sides: tuple[str, ...]) -> np.ndarray:
    """(left, right) booleans of the feet the phase has on the ground."""
    return np.array([side in sides for side in SIDES])
