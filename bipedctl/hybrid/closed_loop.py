r"""The closed loop, defined once: one control sample through every stage, and the plant step.

At every control sample (zero-order hold):

    θ, θ̇ = φ⁻¹(q, v) (+ noise);   Tθ = controller(θ, θ̇, θ_d, θ̇_d, θ̈_d, model);
    u = sat(A(Tθ)),   τ = S u + τ_ext;   (q, v) ← plant over T_c with τ held,

with the phase machine's guards watched at the sample (sampled guards), inside
every plant step (state guards, localised by bisection), at known instants
(timed guards, hit exactly by splitting the step) and after every step (falls);
a transition's reset applies at its instant and the rest of the period runs in
the new phase with the held torque. A is the feasibility layer or the paper's
maps, sat the motors' limits (:mod:`bipedctl.hybrid.stages`).

:meth:`ClosedLoop.step` is that sample, the one step function every runner
shares, in two halves: :meth:`ClosedLoop.sense` (up to the observation) and
:meth:`ClosedLoop.act` (from the law on), between which a learning environment
hands the observation to its agent (:mod:`bipedctl.envs`).
:class:`~bipedctl.hybrid.simulator.Simulator` repeats it until the run
ends; :func:`~bipedctl.hybrid.simulator.closed_loop` holds the loop in one phase
(contacts held, no transitions) so a law can be evaluated at a chosen state::

    loop = bc.closed_loop("paper", "anftsm")              # the scenario's robots and plant
    loop.start("ssp", theta=theta_0)                       # stance foot held where it is
    sample = loop.step()                                   # .observation, .T_theta, .u, ...
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from bipedctl.actuation import FeasibleTorques
from bipedctl.controllers import Controller, Observation
from bipedctl.errors import ConfigurationError
from bipedctl.hybrid.phase_machine import PhaseMachine
from bipedctl.hybrid.phase_table import ContactKind
from bipedctl.hybrid.references import (
    HeldReference,
    ReferenceFunction,
    ReferenceSample,
    StepReferences,
)
from bipedctl.hybrid.setup import RunSetup
from bipedctl.hybrid.stages import (
    Actuation,
    CommandError,
    CompiledActuation,
    Disturbances,
    Law,
    Log,
    Observer,
    Sensors,
    virtual_ankle_map,
)
from bipedctl.hybrid.stretch import quiet_stretch
from bipedctl.hybrid.trajectory import PHASE_CODES, SIDE_CODES
from bipedctl.model import Phase, check_side
from bipedctl.plant import Plant


class _Sensed(NamedTuple):
    """What :meth:`ClosedLoop.sense` found, for the :meth:`ClosedLoop.act` that follows."""

    observation: Observation
    q: np.ndarray
    v: np.ndarray
    theta: np.ndarray  # true (noise-free) paper coordinates [rad], logged
    dtheta: np.ndarray
    reference: ReferenceSample


class Sample(NamedTuple):
    """One closed-loop sample: what the controller saw and what the motors applied.

    Attributes:
        observation: The controller's input.
        T_theta: Its command Tθ (5) [N·m].
        u_command: Joint torques asked of the motors (6) [N·m].
        u: Joint torques applied (``u_command`` within the motors' limits) (6) [N·m].
        feasibility: The feasibility layer's result (None without the layer).
        forces_N: Ground force on each foot over the sample's first plant step,
            (left, right) × (x, z) [N].
        moments_Nm: Ground moment on each foot about its foot frame [N·m].
        q, v: The plant state at the sample (before the step).
    """

    observation: Observation
    T_theta: np.ndarray
    u_command: np.ndarray
    u: np.ndarray
    feasibility: FeasibleTorques | None
    forces_N: np.ndarray
    moments_Nm: np.ndarray
    q: np.ndarray
    v: np.ndarray


#: A function of (q, v) whose downward zero crossing is an event.
Guard = Callable[[np.ndarray, np.ndarray], float]


def locate_crossing(
    advance: Callable[[float], tuple[np.ndarray, np.ndarray]],
    guard: Guard,
    h_max_s: float,
    tolerance_s: float,
) -> tuple[float, np.ndarray, np.ndarray]:
    """Time h ∈ (0, h_max] at which ``guard(advance(h))`` crosses zero downward.

    ``advance(h)`` integrates from the start of the step over h; the guard is
    positive at h = 0 and non-positive at h_max. Bisection until the bracket is
    shorter than ``tolerance_s`` (20 halvings for a 1 ms step and 1 ns).

    Returns:
        (h, q, v) at the upper end of the final bracket, where the guard is ≤ 0.
    """
    low, high = 0.0, h_max_s
    q_high, v_high = advance(high)
    while high - low > tolerance_s:
        mid = 0.5 * (low + high)
        q_mid, v_mid = advance(mid)
        if guard(q_mid, v_mid) <= 0.0:
            high, q_high, v_high = mid, q_mid, v_mid
        else:
            low = mid
    return high, q_high, v_high


class ClosedLoop:
    """One controller, its nominal model and one plant: the stages of a sample and the plant step.

    Build it with :func:`~bipedctl.hybrid.simulator.closed_loop` or let the
    :class:`~bipedctl.hybrid.simulator.Simulator` build it. Put it in a state with
    :meth:`begin` (a run from the scenario's start, the phase table running) or
    :meth:`start` (held in one phase), then call :meth:`step` once per control period.

    Args:
        setup: The scenario's resolved parts.
        controller: The law (not reset here: :meth:`begin` and :meth:`start` do).
        log: Keep a log of every sample (for a Trajectory); a held loop needs none.
        stretches: Let :meth:`run_quietly` run quiet stretches in the compiled core
            (:mod:`~bipedctl.hybrid.stretch`), where the loop can have them.

    Attributes:
        plant: The plant (a payload replaces it by one with the heavier robot).
        machine: The phase machine.
        sensors, observer, law, actuation, disturbances: The stages.
        samples: Control samples stepped since the last begin/start.
        stretch: The loop's :class:`~bipedctl.hybrid.stretch.QuietStretch`, or None.
    """

    def __init__(
        self, setup: RunSetup, controller: Controller, *, log: bool = True, stretches: bool = True
    ) -> None:
        """Build the stages; the plant is built by :meth:`begin` or :meth:`start`."""
        self.setup = setup
        self.controller = controller
        scenario = setup.scenario
        sim = scenario.simulation
        self.control_period_s = setup.control_period_s
        self.sensors = Sensors(
            scenario.events.sensor_noise,
            round(sim.touchdown_debounce_s / setup.control_period_s),
        )
        self.observer = Observer(setup.coords)
        self.law = Law(controller)
        controller.use_compiled_core(setup.core is not None)
        self.actuation = (
            Actuation(setup.coords, setup.feasibility, setup.foot_servo, setup.motor_limits_Nm)
            if setup.core is None
            else CompiledActuation(setup.coords, setup.feasibility, setup.foot_servo,  # type: ignore[arg-type]
                                   setup.motor_limits_Nm, setup.core)
        )  # fmt: skip
        self.disturbances = Disturbances(scenario.events)
        self.selection = setup.coords["left"].actuator_selection
        self._ankle_map = virtual_ankle_map(setup.nominal)
        self._moment_map: tuple[np.ndarray | None, np.ndarray] = (None, self._ankle_map)
        self._keeps_log = log
        self.plant: Plant = setup.make_plant()
        self._plant_is_fresh = True  # the first begin/start uses it, later ones build anew
        self.log = self._new_log()
        self.machine = self._new_machine(held=True)
        self.samples = 0
        self._state: tuple[np.ndarray, np.ndarray] | None = None
        self._sensed: _Sensed | None = None
        self._t_previous_s = 0.0
        self.stretch = quiet_stretch(self) if stretches and log else None

    # -- where the loop starts ------------------------------------------------------------

    def begin(self) -> None:
        """A run from the scenario's start: the gait's first single support, the table running.

        The plant is built anew, the controller and every stage reset, the noise
        seeded with the scenario's seed: every run of one loop is the same.
        """
        setup = self.setup
        self.controller.reset()
        self._reset_stages()
        self.machine = self._new_machine(held=False)
        stance = setup.walking_gait.parameters.resolved().first_stance
        q, v = self._initial_state(stance)
        self.machine.start(self.plant, q, v, Phase.SSP, stance)
        self._state = (q, v)
        self._sensed = None
        self.samples = 0
        self._t_previous_s = 0.0

    def start(
        self,
        phase: Phase | str,
        *,
        theta: np.ndarray,
        dtheta: np.ndarray | None = None,
        stance: str = "left",
        reference: ReferenceFunction | None = None,
    ) -> Observation:
        """Place the plant at (θ, θ̇) in ``phase`` and hold its contacts; returns the observation.

        The stance foot (SSP) or both feet (DSP) are held where they are on a plant
        that holds feet; a floor holds what friction holds. ``reference`` gives θ_d,
        θ̇_d, θ̈_d at each time (default: hold θ). No transition fires: the loop stays
        in ``phase``. The controller is reset.

        Raises:
            ConfigurationError: A phase other than "ssp"/"dsp", a bad side or state.
        """
        if phase not in (Phase.SSP, Phase.DSP):
            raise ConfigurationError(f"phase {phase!r} is not ssp or dsp", "use 'ssp' or 'dsp'")
        check_side(stance)
        theta = np.asarray(theta, dtype=float)
        dtheta = np.zeros(5) if dtheta is None else np.asarray(dtheta, dtype=float)
        if reference is None:
            held, zeros = theta.copy(), np.zeros(5)
            reference = lambda t_s: (held, zeros, zeros)  # noqa: E731
        q, v = self.setup.coords[stance].to_generalized(theta, dtheta, (0.0, self._ankle_height()))
        self.controller.reset()
        self._reset_stages()
        self.machine = self._new_machine(held=True)
        self.machine.start(self.plant, q, v, Phase(phase), stance,
                           HeldReference(reference, self.control_period_s))  # fmt: skip
        self._state = (q, v)
        self._sensed = None
        self.samples = 0
        self._t_previous_s = 0.0
        return self.observe_now()

    # -- one control period ---------------------------------------------------------------

    @property
    def done(self) -> bool:
        """Whether the run has ended (walked, fell, or reached its time limit)."""
        return self.machine.done

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's current (q, v)."""
        if self._state is None:
            raise ConfigurationError("the loop has not started", "call start(phase, theta=...)")
        return self._state

    @property
    def t_s(self) -> float:
        """The time of the next sample [s]."""
        return self.samples * self.control_period_s

    @property
    def t_previous_s(self) -> float:
        """The time of the last sample the law was given [s] (its observation's dt_s is from it)."""
        return self._t_previous_s

    def run_quietly(self, max_samples: int) -> int:
        """Up to ``max_samples`` samples in the compiled core where nothing can happen.

        The loop's quiet stretch (:mod:`bipedctl.hybrid.stretch`), if it has one and
        no observation is pending: the samples run as :meth:`step` would run them.

        Returns:
            How many ran: 0 when the next sample is :meth:`step`'s.
        """
        if self.stretch is None or self._sensed is not None or self._state is None:
            return 0
        return self.stretch.run(max_samples)

    def resume_after_stretch(
        self, q: np.ndarray, v: np.ndarray, samples: int, t_previous_s: float
    ) -> None:
        """The state a quiet stretch ended in: (q, v) before sample ``samples`` (its use only)."""
        self._state = (q, v)
        self.samples = samples
        self._t_previous_s = t_previous_s

    def observe_now(self) -> Observation:
        """The observation at the current state and time (nothing is stepped or logged)."""
        q, v = self.state
        machine = self.machine
        theta, dtheta = self.setup.coords[machine.stance].from_generalized(q, v)
        reference = machine.reference.at(self.samples)
        t = self.t_s
        return self.observer.observe(t, machine.phase, machine.stance, theta, dtheta,
                                     (reference.theta, reference.dtheta, reference.ddtheta),
                                     t - self._t_previous_s)  # fmt: skip

    def step(self) -> Sample | None:
        """One control period through every stage (:meth:`sense`, then :meth:`act`).

        Returns:
            The sample, or None once the run has ended.

        Raises:
            CommandError: The controller raised, returned a bad Tθ, or its internals()
                raised; the samples before it are logged.
        """
        if self.sense() is None:
            return None
        return self.act()

    def sense(self) -> Observation | None:
        """The sample's first half: disturbances, sampled guards, sensors, the observation.

        The observation is the one the law is given by the next :meth:`act`; a
        learning environment hands it to its agent in between. Calling it again
        before :meth:`act` returns the same observation.

        Returns:
            The controller's observation, or None once the run has ended.
        """
        if self._sensed is not None:
            return self._sensed.observation
        q, v = self.state
        machine = self.machine
        n = self.samples
        t = n * self.control_period_s
        if machine.done:
            return None
        if t > machine.t_end_s + 1e-12:
            machine.truncate(t)
            machine.done = True
            return None
        self.plant = self.disturbances.at_sample(t, self.plant, machine.events)
        q, v = machine.at_sample(t, self.plant, q, v)
        if machine.done:
            self._state = (q, v)
            return None
        stance = machine.stance
        theta, dtheta = self.setup.coords[stance].from_generalized(q, v)
        measured = self.sensors.measure(theta, dtheta)
        reference = machine.reference.at(n)
        observation = self.observer.observe(
            t, machine.phase, stance, measured[0], measured[1],
            (reference.theta, reference.dtheta, reference.ddtheta), t - self._t_previous_s,
        )  # fmt: skip
        self._t_previous_s = t
        self._sensed = _Sensed(observation, q, v, theta, dtheta, reference)
        return observation

    def act(self) -> Sample:
        """The sample's second half: law, actuation, the plant step with guards, the log.

        Raises:
            ConfigurationError: No observation is pending (call :meth:`sense` first).
            CommandError: The controller raised, returned a bad Tθ, or its internals()
                raised; the samples before it are logged.
        """
        sensed = self._sensed
        if sensed is None:
            raise ConfigurationError(
                "act() without a pending observation", "call sense() first (step() does both)"
            )
        self._sensed = None
        observation, q, v, reference = sensed.observation, sensed.q, sensed.v, sensed.reference
        machine = self.machine
        n = self.samples
        t = observation.t_s
        stance = observation.stance
        T_theta = self.law.command(observation)
        actuated = self.actuation.actuate(observation, T_theta, q, v)
        self.actuation.track(actuated.feasibility, t, machine.events)
        u = actuated.u
        tau = self.selection.dot(u)
        if self.disturbances.active:
            tau += self.disturbances.torque
        header = [t, PHASE_CODES[machine.phase.value], SIDE_CODES[stance], machine.step_index,
                  self.actuation.status, self.actuation.binding_code]  # fmt: skip
        row = [
            np.array(header), q, v, sensed.theta, sensed.dtheta,
            reference.theta, reference.dtheta, reference.ddtheta, T_theta, u, actuated.u_command,
            machine.feet_down, machine.landmarks.ravel(),  # feet, then hip
            reference.hip_m, reference.foot_m,
        ]  # fmt: skip
        q_next, v_next, forces, moments = self._integrate(n, q, v, tau, row, u)
        self._state = (q_next, v_next)
        self.samples = n + 1
        return Sample(observation, T_theta, actuated.u_command, u, actuated.feasibility,
                      forces, moments, q, v)  # fmt: skip

    # -- the plant step with guards -------------------------------------------------------

    def _integrate(
        self,
        n: int,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        row: list[np.ndarray],
        u: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step sample n's control period; ``row`` is its log row without the contact data.

        Returns:
            (q, v) at the period's end, and the foot forces and moments of its first
            plant step (logged with the sample).
        """
        machine = self.machine
        dt = self.setup.plant_dt_s
        t_sub = n * self.control_period_s
        contact: tuple[np.ndarray, np.ndarray] | None = None
        for _ in range(self.setup.substeps):
            plant = self.plant
            timed = machine.timed(t_sub, dt)
            if timed is not None:  # hit the instant exactly: step to it, reset, step on
                transition, h = timed
                if h > 0.0:
                    q, v = plant.step(q, v, tau, h)
                if contact is None:
                    contact = self._record(n, row, u)
                machine.apply(transition, t_sub + h, plant, q, v)
                if machine.done:
                    return q, v, *contact
                q_next, v_next = self._advance(q, v, tau, dt - h)
                machine.track(plant, q_next)
            else:
                q_next, v_next = plant.step(q, v, tau, dt)
                if contact is None:  # the forces at the sample: the first step's
                    contact = self._record(n, row, u)
                machine.track(plant, q_next)
                for transition in machine.state_edges():
                    guard = machine.guard(transition)
                    if guard(q_next, v_next, machine.landmarks) <= 0.0:
                        h, q_hit, v_hit = self._localise(q, v, tau, dt, guard)
                        q, v = machine.apply(transition, t_sub + h, plant, q_hit, v_hit)
                        q_next, v_next = self._advance(q, v, tau, dt - h)
                        machine.track(plant, q_next)
                        break
            q, v = q_next, v_next
            t_sub += dt
            if machine.after_step(t_sub, self.plant, q, v) is not None:
                return q, v, *contact
        assert contact is not None
        return q, v, *contact

    def _advance(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        if h <= 0.0:
            return q, v
        return self.plant.step(q, v, tau, h)

    def _localise(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float, guard: Callable[..., float]
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """The state guard's crossing inside the step from (q, v), by bisection."""
        plant = self.plant

        def advance(h: float) -> tuple[np.ndarray, np.ndarray]:
            return plant.step(q, v, tau, h)

        def crossing(q_h: np.ndarray, v_h: np.ndarray) -> float:
            return guard(q_h, v_h, plant.landmarks_m(q_h))

        tolerance = self.setup.scenario.simulation.touchdown_time_tolerance_s
        return locate_crossing(advance, crossing, dt, tolerance)

    def _record(
        self, n: int, row: list[np.ndarray], u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Log sample n with the first plant step's contact data; returns (forces, moments)."""
        plant = self.plant
        forces = plant.foot_forces_N()
        moments = plant.foot_moments_Nm() + self.moment_map().dot(u)
        if self.log is not None:
            row += [forces.ravel(), moments, plant.point_forces_N.ravel(), plant.point_status]
            try:
                internals = self.controller.internals()
            except Exception as exc:  # a plug-in may raise anything
                raise CommandError(f"internals() raised {exc!r}", exc) from exc
            self.log.record(n, row, internals)
        return forces, moments

    def moment_map(self) -> np.ndarray:
        """(2 × actuators): the ground moment the virtual ankles of the feet down take, per u."""
        feet_down = self.machine.feet_down
        if self._moment_map[0] is not feet_down:  # kept until the feet down change
            self._moment_map = (feet_down, self._ankle_map * feet_down[:, None])
        return self._moment_map[1]

    # -- construction ---------------------------------------------------------------------

    def _reset_stages(self) -> None:
        """A new plant (the first one built is used once), log and stage states."""
        if not self._plant_is_fresh:
            self.plant = self.setup.make_plant()
        self._plant_is_fresh = False
        self.log = self._new_log()
        self.sensors.reset(self.setup.scenario.seed)
        self.actuation.reset()
        self.disturbances.reset(self.plant)

    def _new_log(self) -> Log | None:
        if not self._keeps_log:
            return None
        model = self.plant.model
        return Log(self.setup.max_log_samples, model.nq, model.nv, len(self.plant.points),
                   self.setup.core)  # fmt: skip

    def _new_machine(self, held: bool) -> PhaseMachine:
        setup = self.setup
        sim = setup.scenario.simulation
        contacts: ContactKind = "held" if setup.plant_type.holds_feet else "sensed"
        references = None
        if not held:
            references = StepReferences(setup.walking_gait, sim, setup.control_period_s,
                                        searches=contacts == "sensed")  # fmt: skip
        return PhaseMachine(
            () if held else None, contacts, references, sim, setup.coords,
            setup.control_period_s, np.inf if held else setup.t_end_s, setup.touchdown_force_N,
            setup.fall_hip_height_m, self.sensors,
        )  # fmt: skip

    def _ankle_height(self) -> float:
        """The stance ankle's height with the sole on the ground z = 0 [m]."""
        nominal = self.setup.nominal
        return -nominal.spec.sole.height_m if nominal.has_soles else 0.0

    def _initial_state(self, stance: str) -> tuple[np.ndarray, np.ndarray]:
        setup = self.setup
        cfg = setup.scenario.simulation
        if setup.initial_state is not None:
            theta, dtheta = setup.initial_state
        else:
            reference = setup.walking_gait.kinematics(np.array([0.0]))
            theta = reference.theta[0]
            zero_start = cfg.initial_velocity == "zero"
            dtheta = np.zeros(5) if zero_start else reference.dtheta[0]
        if any(cfg.initial_offset_rad):  # a perturbed start, whichever start it is
            theta = theta + np.asarray(cfg.initial_offset_rad)
        return setup.coords[stance].to_generalized(theta, dtheta, (0.0, self._ankle_height()))
