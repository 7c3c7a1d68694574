"""The hybrid simulator: controller at the control rate, plant stepped between samples.

Per control sample (zero-order hold):

1. scheduled events (payload, torque start/end) and the phase machine's sampled
   guards (the frictional plant's sensed touchdown, the touchdown fallback, the
   late-touchdown fall) are applied;
2. the plant state (q, v) is mapped to paper coordinates of the current stance,
   the reference of the current phase is read, and the controller returns Tθ;
3. a Tθ that is not finite stops the run (ControllerFailure); the feasibility
   layer (:mod:`bipedctl.plant.feasibility`) turns it into the closest joint
   torques the feet and motors can deliver, or, with the layer off, the paper's
   maps do (single support: the 5×5 actuator map; double support: the
   minimum-norm allocation with the rear ankle free); a swing foot body is held
   level by its servo, and the motors saturate u at the robot's torque limits;
4. the plant is stepped over the control period (ideal: RK4 substeps with the
   held feet fixed; frictional: contact time steps); the ideal touchdown guard
   (swing-foot height) is localised inside a substep, the DSP end hit at its
   exact time; after an event the rest of the period runs in the new phase with
   the held torque.

The phase machine is :data:`bipedctl.hybrid.phase.TRANSITIONS`: every guard and
reset this module applies is looked up there by name.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any, NamedTuple, NoReturn

import numpy as np

from bipedctl.controllers import Controller, Observation, make_controller
from bipedctl.coordinates import StanceCoordinates
from bipedctl.errors import (
    ConfigurationError,
    ControllerError,
    ControllerFailure,
    RunInterrupted,
)
from bipedctl.gait import PaperGait
from bipedctl.gait.paper_gait import StepKinematics
from bipedctl.gait.polynomials import blend_offset
from bipedctl.gait.scaling import gait_parameters_for
from bipedctl.hybrid import events
from bipedctl.hybrid.closed_loop import ClosedLoop, CommandError
from bipedctl.hybrid.phase import GuardKind, Outcome, Phase, Transition, transitions_from
from bipedctl.hybrid.trajectory import PHASE_CODES, SIDE_CODES, Trajectory
from bipedctl.interrupts import interruption
from bipedctl.plant import BaumgarteGains, FrictionalPlant, FrictionalSettings, IdealPlant, Plant
from bipedctl.plant.actuation import (
    FootServo,
)
from bipedctl.plant.feasibility import FeasibilityLayer, FeasibilitySettings, FeasibilityStatus
from bipedctl.robot import SIDES, Robot, load_robot, other_side
from bipedctl.scenario import Scenario, ScenarioError, check_scenario, scenario_toml

#: A function of (q, v) whose downward zero crossing is the event.
Guard = Callable[[np.ndarray, np.ndarray], float]
ProgressCallback = Callable[[float, float], None]
_SIDE_ROW = {side: row for row, side in enumerate(SIDES)}  # rows of Plant.landmarks_m
_EVENT_EPS_S = 1e-9  # events scheduled at a sample instant fire at that sample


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


class _PhaseReference:
    """The reference of one phase, evaluated once at all its upcoming sample times."""

    def __init__(
        self,
        kinematics: StepKinematics,
        first_sample: int,
        anchor_m: np.ndarray,
        then: StepKinematics | None = None,
    ) -> None:
        """``kinematics`` at the samples from ``first_sample`` on, then ``then``'s."""
        parts = (kinematics,) if then is None else (kinematics, then)
        self.first_sample = first_sample
        self.theta = np.concatenate([k.theta for k in parts])
        self.dtheta = np.concatenate([k.dtheta for k in parts])
        self.ddtheta = np.concatenate([k.ddtheta for k in parts])
        self.hip_m = np.concatenate([k.hip.position_m for k in parts]) + anchor_m
        self.foot_m = np.concatenate([k.foot.position_m for k in parts]) + anchor_m
        self._last = len(self.theta) - 1
        self._zero = np.zeros(5)

    def at(self, sample: int) -> _ReferenceSample:
        """The reference at ``sample``; past the end: the last θ_d and targets, at rest."""
        index = sample - self.first_sample
        if index < 0:
            raise RuntimeError(f"sample {sample} precedes its phase's first sample")  # a bug
        if index > self._last:
            index = self._last
            rates = self._zero, self._zero
        else:
            rates = self.dtheta[index], self.ddtheta[index]
        return _ReferenceSample(self.theta[index], *rates, self.hip_m[index], self.foot_m[index])


class _ReferenceSample(NamedTuple):
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    hip_m: np.ndarray
    foot_m: np.ndarray


class Simulator:
    """Runs one :class:`~bipedctl.scenario.Scenario`.

    Args:
        scenario: The experiment.
        controller: A controller instance to use instead of the scenario's.
        initial_state: (θ, θ̇) to start from instead of the reference at t = 0.
        progress: Called as ``progress(t_s, t_end_s)`` about every 0.1 s of
            simulated time.

    Raises:
        ScenarioError: The plant the scenario asks for does not fit the robot (a
            frictional floor under point feet with ankle motors, soles without a
            ``[foot]``).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        controller: Controller | None = None,
        initial_state: tuple[np.ndarray, np.ndarray] | None = None,
        progress: ProgressCallback | None = None,
    ) -> None:
        """Load the robots, plan and check the gait, build the controller."""
        check_scenario(scenario, f"scenario '{getattr(scenario, 'name', scenario)}'")
        if controller is not None and not isinstance(controller, Controller):
            raise ControllerError(
                f"controller={controller!r} is not a Controller instance",
                "pass bc.make_controller(name, **params), or an instance of your Controller"
                " subclass",
            )
        if progress is not None and not callable(progress):
            raise ConfigurationError(
                f"progress={progress!r} is not callable", "pass a function progress(t_s, t_end_s)"
            )
        self.scenario = scenario
        sim, plant = scenario.simulation, scenario.plant
        self.contact_model = plant.contact
        self.nominal = nominal_robot(scenario)
        events = scenario.events
        for link in [e.link for e in events.payloads] + [e.link for e in events.torques]:
            self.nominal.resolve_link(link)  # an unknown link fails now, not mid-run
        self.gait = PaperGait(self.nominal, **_given_gait_parameters(scenario, self.nominal))
        self.gait.check(self.nominal)
        self.controller = controller or make_controller(
            scenario.controller.name, **scenario.controller.params
        )
        if initial_state is None and sim.initial_theta_rad is not None:
            initial_state = (np.array(sim.initial_theta_rad), np.array(sim.initial_dtheta_rad_s))
        if initial_state is not None:
            theta0, dtheta0 = (np.asarray(x, dtype=float) for x in initial_state)
            if theta0.shape != (5,) or dtheta0.shape != (5,):
                raise ConfigurationError(
                    f"initial_state has shapes {theta0.shape} and {dtheta0.shape}",
                    "give (θ, θ̇) as two arrays of 5 numbers (paper coordinates)",
                )
            if not (np.isfinite(theta0).all() and np.isfinite(dtheta0).all()):
                raise ConfigurationError(
                    f"initial_state ({theta0}, {dtheta0}) is not finite",
                    "give finite angles [rad] and rates [rad/s]",
                )
            initial_state = (theta0, dtheta0)
        self.initial_state = initial_state
        self.progress = progress
        self.coords = {side: StanceCoordinates(self.nominal, side) for side in SIDES}
        self.dt_control_s = scenario.control_period_s
        self.substeps = round(self.dt_control_s / sim.plant_dt_s)
        self.dt_plant_s = self.dt_control_s / self.substeps
        self.t_end_s = sim.max_time_s or sim.steps * self.gait.step_duration_s + 1.0
        #: Control samples the log holds (allocated when the run starts).
        self.max_log_samples = int(math.ceil(self.t_end_s / self.dt_control_s)) + 1
        if self.max_log_samples > sim.max_samples:
            raise ScenarioError(
                f"scenario '{scenario.name}': {sim.steps} steps of {self.gait.step_duration_s:g} s"
                f" at {sim.control_rate_hz:g} Hz need {self.max_log_samples:,} control samples,"
                f" more than simulation.max_samples = {sim.max_samples:,} (the log is"
                " allocated before the run starts)",
                "walk fewer steps or lower the control rate; for a longer run raise"
                " simulation.max_samples (about 1.2 kB of memory per sample)",
            )
        self._gains = BaumgarteGains(plant.baumgarte_kp_per_s2, plant.baumgarte_kd_per_s)
        self.plant_robot = self.nominal.perturbed(
            mass_scale=plant.mass_scale, inertia_scale=plant.inertia_scale
        )
        #: The motors' limits: the real robot's, which the controller's model shares.
        self.torque_limits_Nm = self.nominal.torque_limits_Nm()
        self.foot_servo = (
            FootServo(self.nominal, scenario.actuation.foot_servo_hz)
            if self.nominal.has_soles
            else None
        )
        #: A foot force sensor's touchdown threshold [N].
        weight_N = self.nominal.total_mass_kg * self.nominal.gravity_mps2
        self.touchdown_force_N = sim.touchdown_force_fraction * weight_N
        act = scenario.actuation
        self.feasibility = (
            FeasibilityLayer(
                self.nominal,
                self.torque_limits_Nm if plant.torque_limits else np.full(6, np.inf),
                plant.friction_coefficient,
                FeasibilitySettings(
                    min_normal_force_fraction=act.min_normal_force_fraction,
                    friction_fraction=act.friction_fraction,
                    cop_margin_m=act.cop_margin_m,
                ),
            )
            if act.feasibility
            else None
        )
        if sim.reference_blend_s > self.gait.parameters.resolved().ssp_duration_s:
            raise ScenarioError(
                f"scenario '{scenario.name}': simulation.reference_blend_s ="
                f" {sim.reference_blend_s} s is longer than the first single support",
                "blend over at most the SSP duration (e.g. 0.1 s)",
            )

    def make_plant(self, robot: Robot) -> Plant:
        """The scenario's contact model on ``robot``."""
        if self.contact_model == "frictional":
            mu = self.scenario.plant.friction_coefficient
            return FrictionalPlant(robot, FrictionalSettings(friction_coefficient=mu))
        return IdealPlant(robot, self._gains)

    def closed_loop(self, plant: Plant) -> ClosedLoop:
        """The scenario's closed loop on ``plant``: its controller, actuation and limits."""
        limits = self.torque_limits_Nm if self.scenario.plant.torque_limits else None
        return ClosedLoop(
            self.nominal, plant, self.controller, control_period_s=self.dt_control_s,
            plant_dt_s=self.dt_plant_s, feasibility=self.feasibility, torque_limits_Nm=limits,
            foot_servo=self.foot_servo, coords=self.coords,
        )  # fmt: skip

    # -- public --------------------------------------------------------------------

    def run(self) -> Trajectory:
        """Simulate until the requested steps are walked, the robot falls or time runs out.

        The controller is reset first, so every run of one Simulator is the same.
        """
        self.controller.reset()
        return _Run(self).execute()


def simulate(
    scenario: Scenario,
    *,
    controller: Controller | None = None,
    progress: ProgressCallback | None = None,
) -> Trajectory:
    """Run ``scenario`` and return its :class:`~bipedctl.hybrid.trajectory.Trajectory`."""
    return Simulator(scenario, controller=controller, progress=progress).run()


def nominal_robot(scenario: Scenario) -> Robot:
    """The robot the controller knows, with the feet the scenario's plant walks on.

    Point feet (the URDF's) unless the plant uses soles: ``feet = "sole"``, or
    ``"auto"`` on the frictional plant for a robot whose spec has a ``[foot]``
    (``robot.with_feet()``). A point foot can take an ankle torque only on the
    ideal plant: a real floor gives no moment at a point.

    Raises:
        ScenarioError: The combination is not physical or the robot lacks a [foot].
    """
    plant = scenario.plant
    robot = load_robot(scenario.robot)
    frictional = plant.contact == "frictional"
    has_foot = robot.spec.has_foot_bodies
    where = f"scenario '{scenario.name}' on robot '{robot.name}'"
    if plant.virtual_ankle_torque:
        if frictional:
            raise ScenarioError(
                f"{where}: plant.virtual_ankle_torque = true with plant.contact = 'frictional':"
                " a real floor gives no moment at a point foot",
                "keep the virtual-foot assumption on plant.contact = 'ideal', or use a robot"
                " whose spec has a [foot] (docs/model.md)",
            )
        robot = robot.with_virtual_ankles()
    soles = plant.feet == "sole" or (plant.feet == "auto" and frictional and has_foot)
    if soles and not has_foot:
        raise ScenarioError(
            f"{where}: plant.feet = 'sole' but the robot's spec has no [foot] table",
            "add a [foot] table (mass_kg, inertia_kgm2, com_m) to the spec (docs/model.md),"
            " or set plant.feet = 'point'",
        )
    if robot.spec.urdf_ankles and plant.feet == "point":
        raise ScenarioError(
            f"{where}: plant.feet = 'point', but the robot's feet are bodies of its URDF"
            " (legs.*.ankle_joint)",
            "set plant.feet = 'auto' or 'sole'",
        )
    soles = soles or robot.spec.urdf_ankles
    if frictional and not soles and robot.spec.ankle_actuated:
        raise ScenarioError(
            f"{where}: plant.contact = 'frictional' with point feet, but the robot has ankle"
            " motors (ankle_actuated = true): a point contact cannot take an ankle torque",
            "give the robot's spec a [foot] table (docs/model.md) so that the frictional"
            " plant walks on soles, or use plant.contact = 'ideal'",
        )
    return robot.with_feet() if soles else robot


def _feet_mask(sides: tuple[str, ...]) -> np.ndarray:
    """(left, right) booleans of the feet the phase has on the ground."""
    return np.array([side in sides for side in SIDES])


def _joint_limits(robot: Robot) -> dict[str, list[float]]:
    """{joint: [q index, lower, upper]} of the hips, knees and ankles [rad]."""
    model = robot.model
    limits = {}
    for name in robot.limited_joints():
        index = model.joints[model.getJointId(name)].idx_q
        lower, upper = model.lowerPositionLimit[index], model.upperPositionLimit[index]
        limits[name] = [float(index), float(lower), float(upper)]
    return limits


def _given_gait_parameters(scenario: Scenario, robot: Robot) -> dict[str, Any]:
    parameters = scenario.gait
    if scenario.gait_rule == "leg_length":
        parameters = gait_parameters_for(robot)
    return {k: v for k, v in asdict(parameters).items() if v is not None}


class _Run:
    """The mutable state of one run (kept out of :class:`Simulator` so runs repeat)."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        scenario = sim.scenario
        self.cfg = scenario.simulation
        self.gait = sim.gait
        self.params = sim.gait.parameters.resolved()
        #: The closed-loop sample (observe, command, actuate) on this run's plant.
        self.loop = sim.closed_loop(sim.make_plant(sim.plant_robot))
        self.pending_payloads = sorted(scenario.events.payloads, key=lambda e: e.t_s)
        self.plant_robot: Robot = sim.plant_robot
        self.torque_links = [(e, self.plant.link_torque(e.link, e.torque_Nm))
                             for e in scenario.events.torques]  # fmt: skip
        self.active_torques: set[int] = set()
        self.external_torque = np.zeros(self.plant.model.nv)
        self.noise = scenario.events.sensor_noise
        self.rng = np.random.default_rng(scenario.seed)  # per run: every run repeats
        self.events: list[events.Event] = []
        self.selection = sim.coords["left"].actuator_selection
        self.limits = sim.torque_limits_Nm if scenario.plant.torque_limits else None
        names = sim.nominal.actuator_names
        #: Point feet whose ankle torque the ground takes (the virtual ankle): while
        #: they are down it is their ground moment, ground_moments = this map · u.
        self.point_ankle_map = np.zeros((2, len(names)))
        for row, side in enumerate(SIDES):
            if not sim.nominal.leg(side).has_sole:
                self.point_ankle_map[row, names.index(f"{side}_ankle")] = 1.0
        #: The frictional plant's touchdown is sensed (a foot force sensor); the ideal
        #: plant's is its state guard, and its free swing foot carries no force.
        self.senses_forces = sim.contact_model == "frictional"
        self.log = _Log(
            sim.max_log_samples, self.plant.model.nq, self.plant.model.nv, len(self.plant.points)
        )
        self.fall_reason: str | None = None
        self.outcome = Outcome.FELL
        leg = sim.nominal.leg("left")
        self.fall_hip_height_m = (
            0.5 * (leg.thigh_length_m + leg.shank_length_m)
            if self.cfg.fall_hip_height_m is None
            else self.cfg.fall_hip_height_m
        )
        self.done = False
        self.quiet_until_s = -math.inf  # see _next_scheduled_event_s
        self.reference: _PhaseReference  # set by _start_ssp and _start_dsp
        #: The phase machine for this plant: transitions by (phase, kind), guards and
        #: resets by the names TRANSITIONS gives them.
        self.machine: dict[tuple[Phase, GuardKind], tuple[Transition, ...]] = {
            (phase, kind): transitions_from(phase, kind, sim.contact_model)
            for phase in (Phase.SSP, Phase.DSP)
            for kind in ("state", "timed", "sampled", "step")
        }
        self.guards: dict[str, Callable[..., float]] = {
            "swing_foot_height_m": self._swing_height,
            "swing_foot_force_margin_N": self._swing_force_margin,
            "late_foot_height_margin_m": self._late_height_margin,
            "dsp_time_remaining_s": self._dsp_time_remaining,
            "touchdown_overrun_margin_s": self._touchdown_overrun_margin,
            "fall_margin": self._fall_margin,
        }
        #: Foot forces of the last plant step: what a foot force sensor reads [N].
        self.sensed_forces_N = np.zeros((2, 2))
        #: The swing foot's sensed normal force at the last few samples (the debounce).
        window = max(1, round(self.cfg.touchdown_debounce_s / sim.dt_control_s))
        self.force_window = np.zeros(window)
        #: The feasibility layer's FeasibilityStatus at the current sample, and the code
        #: of the constraint that bound (-1: none) in binding_codes.
        self.actuation_status = FeasibilityStatus.EXACT
        self.actuation_binding = -1
        self.binding_codes: dict[str | None, int] = {None: -1}

    @property
    def plant(self) -> Plant:
        """The plant (a payload swaps it for one with the heavier robot)."""
        return self.loop.plant

    @plant.setter
    def plant(self, plant: Plant) -> None:
        self.loop.plant = plant

    # -- setup ---------------------------------------------------------------------

    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        sim = self.sim
        stance = self.params.first_stance
        reference = self.gait.kinematics(np.array([0.0]))
        if sim.initial_state is not None:
            theta, dtheta = (np.asarray(x, dtype=float) for x in sim.initial_state)
        else:
            theta = reference.theta[0]
            zero_start = self.cfg.initial_velocity == "zero"
            dtheta = np.zeros(5) if zero_start else reference.dtheta[0]
        if any(self.cfg.initial_offset_rad):  # a perturbed start, whichever start it is
            theta = theta + np.asarray(self.cfg.initial_offset_rad)
        # The stance sole on the ground z = 0: a foot body's ankle is above its sole.
        ankle_height = -sim.nominal.spec.sole.height_m if sim.nominal.has_soles else 0.0
        return sim.coords[stance].to_generalized(theta, dtheta, (0.0, ankle_height))

    # -- main loop -----------------------------------------------------------------

    def execute(self) -> Trajectory:
        """Run the loop; a Ctrl-C or a failing controller raises with the samples so far.

        Raises:
            ControllerFailure: The controller raised, or returned a Tθ that is not
                five finite numbers; its ``trajectory`` ends at the last good sample.
            RunInterrupted: KeyboardInterrupt; its ``trajectory`` holds the samples so far.
        """
        self.wall_start_s = time.perf_counter()
        self.t_now_s = 0.0
        try:
            return self._loop()
        except KeyboardInterrupt:
            self.outcome = Outcome.INTERRUPTED
            self.end_time_s = self.t_now_s
            reason = f"interrupted ({interruption()}) at t = {self.t_now_s:.4f} s"
            self.events.append(events.Interrupted(self.t_now_s, reason))
            raise RunInterrupted(
                f"scenario '{self.sim.scenario.name}': {reason} ({self.phase.value}, step"
                f" {self.step_index}); the samples so far are kept, marked incomplete",
                "run it again to completion; or look at the partial run",
                trajectory=self._trajectory(time.perf_counter() - self.wall_start_s),
            ) from None

    def _loop(self) -> Trajectory:
        sim = self.sim
        q, v = self.initial()
        self.stance: str = self.params.first_stance
        self.swing = other_side(self.stance)
        self.phase = Phase.SSP
        self.step_index = 0
        self.plant.hold(q, [self.stance])
        self._set_feet_down((self.stance,))
        self.stance_anchor = self.plant.foot_state(q, v, self.stance)[0]
        self.stance_anchor_z = float(self.stance_anchor[1])
        self.armed = False
        self.landmarks = self.plant.landmarks_m(q)  # feet and hip of q, for the guard and log
        self._start_ssp(0.0, 0, start=sim.coords[self.stance].from_generalized(q, v))
        n = 0
        t_previous_s = 0.0  # the first sample's dt_s is 0
        next_progress = 0.1
        while not self.done:
            t = self.t_now_s = n * sim.dt_control_s
            if t > sim.t_end_s + 1e-12:
                self._truncate(t)
                break
            q, v = self._sample_events(n, t, q, v)
            if self.done:
                break
            theta, dtheta = sim.coords[self.stance].from_generalized(q, v)
            measured = self._measure(theta, dtheta)
            reference = self.reference.at(n)
            observation = self.loop.observe(
                t, self.phase, self.stance, measured[0], measured[1],
                (reference.theta, reference.dtheta, reference.ddtheta), t - t_previous_s,
            )  # fmt: skip
            t_previous_s = t
            T_theta, u_command, u = self._actuate(observation, q, v)
            self.u_applied = u
            tau = self.loop.generalized_force(u)
            if self.active_torques:
                tau += self.external_torque
            header = [t, PHASE_CODES[self.phase.value], SIDE_CODES[self.stance], self.step_index,
                      self.actuation_status, self.actuation_binding]  # fmt: skip
            row = [
                np.array(header), q, v, theta, dtheta,
                reference.theta, reference.dtheta, reference.ddtheta, T_theta, u, u_command,
                self.feet_down, self.landmarks.ravel(),  # feet, then hip
                reference.hip_m, reference.foot_m,
            ]  # fmt: skip
            q, v = self._integrate(n, q, v, tau, row)
            n += 1
            if sim.progress is not None and t >= next_progress:
                sim.progress(t, sim.t_end_s)
                next_progress += 0.1
        return self._trajectory(time.perf_counter() - self.wall_start_s)

    def _measure(self, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        noise = self.noise
        if noise.theta_rad == 0.0 and noise.dtheta_rad_s == 0.0:
            return theta, dtheta
        return (
            theta + self.rng.normal(0.0, noise.theta_rad, 5),
            dtheta + self.rng.normal(0.0, noise.dtheta_rad_s, 5),
        )

    def _actuate(
        self, observation: Observation, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Tθ, u_command, u) of the closed loop; a bad command stops the run."""
        loop = self.loop
        try:
            T_theta = loop.command(observation)
            u_command, u, result = loop.actuate(observation, T_theta, q, v)
        except CommandError as exc:
            self._controller_failed(observation.t_s, exc.what, exc.cause, exc.fix)
        if result is not None:
            infeasible = result.status == FeasibilityStatus.INFEASIBLE
            if infeasible and self.actuation_status != FeasibilityStatus.INFEASIBLE:
                # the first sample of an infeasible stretch
                self.events.append(events.ActuationInfeasible(
                    observation.t_s, result.binding, result.violation))  # fmt: skip
            self.actuation_status = result.status
            self.actuation_binding = self.binding_codes.setdefault(
                result.binding, len(self.binding_codes) - 1
            )
        return T_theta, u_command, u

    def _controller_failed(
        self, t: float, what: str, cause: BaseException | None = None, fix: str | None = None
    ) -> NoReturn:
        """Stop the run: a :class:`ControllerFailure` naming the controller, time and phase."""
        name = self.sim.controller.name or type(self.sim.controller).__name__
        self.outcome = Outcome.CONTROLLER_FAILED
        self.end_time_s = t
        problem = (f"controller '{name}' {what} at t = {t:.4f} s ({self.phase.value}, step"
                   f" {self.step_index}, stance {self.stance})")  # fmt: skip
        self.events.append(events.ControllerFailed(t, problem))
        raise ControllerFailure(
            problem + f"; the {self.log.count} samples before it are kept",
            fix
            or "fix the controller's compute() (check_controller exercises it on the contract's"
            " states)",
            trajectory=self._trajectory(time.perf_counter() - self.wall_start_s),
        ) from cause

    def _update_external_torque(self) -> None:
        """Sum of the active external torques' generalized forces (changes only at events)."""
        tau = np.zeros(self.plant.model.nv)
        for index in self.active_torques:
            tau += self.torque_links[index][1]
        self.external_torque = tau

    # -- events at samples ---------------------------------------------------------

    def _sample_events(
        self, n: int, t: float, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Scheduled events, then the phase machine's sampled guards."""
        if t >= self.quiet_until_s:  # nothing scheduled can fire before then (most samples)
            self._scheduled_events(t)
        if self.senses_forces:  # the swing foot's force sensor, one reading per sample
            window = self.force_window
            window[:-1] = window[1:]
            window[-1] = self.sensed_forces_N[_SIDE_ROW[self.swing], 1]
        for transition in self.machine[(self.phase, "sampled")]:
            if self.guards[transition.guard](t, q, v) <= 0.0:
                return self._apply(transition, t, q, v)
        return q, v

    def _scheduled_events(self, t: float) -> None:
        eps = _EVENT_EPS_S
        while self.pending_payloads and self.pending_payloads[0].t_s <= t + eps:
            event = self.pending_payloads.pop(0)
            if event.mass_kg == 0.0:  # a sweep's "no payload" draw
                continue
            self.plant_robot = self.plant_robot.with_payload(
                link=event.link, mass=event.mass_kg, offset=event.offset_m
            )
            self.plant = self.plant.with_robot(self.plant_robot)
            self.torque_links = [(e, self.plant.link_torque(e.link, e.torque_Nm))
                                 for e, _ in self.torque_links]  # fmt: skip
            self.events.append(events.Payload(t, event.link, event.mass_kg, event.t_s))
            self._update_external_torque()
        for index, (torque, _) in enumerate(self.torque_links):
            active = torque.t_s - eps <= t < torque.t_s + torque.duration_s - eps
            if active and index not in self.active_torques:
                self.active_torques.add(index)
                self.events.append(events.TorqueStart(t, torque.link, torque.torque_Nm))
            elif not active and index in self.active_torques:
                self.active_torques.discard(index)
                self.events.append(events.TorqueEnd(t, torque.link))
            else:
                continue
            self._update_external_torque()
        self.quiet_until_s = self._next_scheduled_event_s(t)

    def _next_scheduled_event_s(self, t: float) -> float:
        """A time before which :meth:`_scheduled_events` cannot change anything (after t)."""
        eps = _EVENT_EPS_S
        times = [math.inf]
        if self.pending_payloads:
            times.append(self.pending_payloads[0].t_s - eps)
        for index, (torque, _) in enumerate(self.torque_links):
            end = torque.t_s + torque.duration_s - eps
            if index in self.active_torques:
                times.append(end)
            elif t < end:  # starts later
                times.append(torque.t_s - eps)
        return min(times) - eps

    def _apply(
        self, transition: Transition, t: float, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Enter the target phase of ``transition`` at time t and apply its reset."""
        self.phase = transition.target
        if transition.reset == "touchdown":
            fallback = transition.guard == "late_foot_height_margin_m"
            return self._touchdown(t, q, v, "fallback" if fallback else None, transition.guard)
        if transition.reset == "swap":
            self._swap(t, q, v)
            return q, v
        if transition.reset == "fall":
            self._fall(t, self._fall_reason(t, q, v, transition.guard))
            return q, v
        raise RuntimeError(f"no reset named {transition.reset!r}")  # pragma: no cover - a bug

    # -- guards (TRANSITIONS names them) ---------------------------------------------

    def _swing_height(
        self, q: np.ndarray, v: np.ndarray, landmarks: np.ndarray | None = None
    ) -> float:
        """Swing-foot height above the stance foot [m] (ideal touchdown, once armed).

        From ``landmarks`` (:meth:`Plant.landmarks_m` of q) when the caller has them.
        """
        if landmarks is not None:
            return float(landmarks[_SIDE_ROW[self.swing], 1]) - self.stance_anchor_z
        return self.plant.foot_height_m(q, self.swing) - self.stance_anchor_z

    def _swing_height_now(self) -> float:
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
        return self.sim.touchdown_force_N - float(self.force_window.min())

    def _late_height_margin(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """≤ 0 once the SSP reference has ended with the armed swing foot within tolerance."""
        if not self.armed:
            return math.inf
        ended = self.params.ssp_duration_s - _EVENT_EPS_S - (t - self.phase_start_s)
        return max(ended, self._swing_height_now() - self.cfg.touchdown_tolerance_m)

    def _dsp_time_remaining(self, t: float) -> float:
        """DSP reference time left at t [s]."""
        return self.phase_start_s + self.params.dsp_duration_s - t

    def _touchdown_overrun_margin(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """Time left before an SSP without touchdown is a fall [s]."""
        overrun = t - self.phase_start_s - self.params.ssp_duration_s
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
                f" ended (swing foot {self._swing_height_now() * 1e3:.1f} mm up)"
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
        unloaded = self.sensed_forces_N[_SIDE_ROW[self.swing], 1] < self.sim.touchdown_force_N
        self.armed = bool(self._swing_height_now() >= self.cfg.touchdown_arm_height_m and unloaded)

    # -- integration with guards ---------------------------------------------------

    def _integrate(
        self, n: int, q: np.ndarray, v: np.ndarray, tau: np.ndarray, row: list[np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Step sample n's control period; ``row`` is its log row without the contact data."""
        sim = self.sim
        dt = sim.dt_plant_s
        t_sub = n * sim.dt_control_s
        logged = False
        for _ in range(sim.substeps):
            plant = self.plant
            timed = self._timed_transition(t_sub, dt)
            if timed is not None:  # hit the instant exactly: step to it, reset, step on
                transition, h = timed
                if h > 0.0:
                    q, v = plant.step(q, v, tau, h)
                if not logged:
                    self._log_sample(n, row)
                    logged = True
                self._apply(transition, t_sub + h, q, v)
                if self.done:
                    return q, v
                plant = self.plant
                q_next, v_next = self._advance(q, v, tau, dt - h)
                self.landmarks = plant.landmarks_m(q_next)
            else:
                q_next, v_next = plant.step(q, v, tau, dt)
                if not logged:  # the forces at the sample: the first stage's, or the first step's
                    self._log_sample(n, row)
                    logged = True
                self.landmarks = plant.landmarks_m(q_next)
                for transition in self.machine[(self.phase, "state")]:
                    guard = self.guards[transition.guard]
                    if self.armed and guard(q_next, v_next, self.landmarks) <= 0.0:
                        h, q_hit, v_hit = self._localise(q, v, tau, dt, guard)
                        q, v = self._apply(transition, t_sub + h, q_hit, v_hit)
                        q_next, v_next = self._advance(q, v, tau, dt - h)
                        self.landmarks = plant.landmarks_m(q_next)
                        break
            q, v = q_next, v_next
            t_sub += dt
            if self.senses_forces:
                self.sensed_forces_N = self.plant.foot_forces_N()
            if self.phase is Phase.SSP and not self.armed:
                self._arm()
            for transition in self.machine[(self.phase, "step")]:
                if self.guards[transition.guard](q, v) <= 0.0:
                    self._apply(transition, t_sub, q, v)
                    return q, v
        return q, v

    def _timed_transition(self, t: float, dt: float) -> tuple[Transition, float] | None:
        """The timed transition due within (t, t + dt] and its time h after t, if any.

        h within a hair (1e-9 dt) of 0 or dt is snapped to it: a plant step of 1e-17 s
        is rounding, not physics (and on the frictional plant its φ/dt term is huge).
        """
        for transition in self.machine[(self.phase, "timed")]:
            remaining = self.guards[transition.guard](t)
            if remaining <= dt + 1e-12:
                h = min(max(remaining, 0.0), dt)
                snap = 1e-9 * dt
                return transition, 0.0 if h < snap else dt if dt - h < snap else h
        return None

    def _advance(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        if h <= 0.0:
            return q, v
        return self.plant.step(q, v, tau, h)

    def _localise(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
        guard: Callable[[np.ndarray, np.ndarray], float],
    ) -> tuple[float, np.ndarray, np.ndarray]:
        def advance(h: float) -> tuple[np.ndarray, np.ndarray]:
            return self.plant.step(q, v, tau, h)

        return locate_crossing(advance, guard, dt, self.cfg.touchdown_time_tolerance_s)

    # -- resets --------------------------------------------------------------------

    def _touchdown(
        self, t: float, q: np.ndarray, v: np.ndarray, timing: str | None, guard: str
    ) -> tuple[np.ndarray, np.ndarray]:
        swing = self.swing
        position, velocity = self.plant.foot_state(q, v, swing)
        kinetic_before = self.plant.energy(q, v)[0]
        # Without double support the rear foot is let go at the impact: only the
        # landing foot takes part in it (the ideal plant; the frictional one decides).
        no_dsp = self.cfg.double_support == "none"
        v_plus, impulses = self.plant.touch_down(q, v, (swing,) if no_dsp else SIDES)
        time_in_phase = t - self.phase_start_s
        if timing is None:
            late = time_in_phase - self.params.ssp_duration_s
            window = self.sim.dt_control_s
            timing = "early" if late < -window else "late" if late > window else "on_time"
        self._set_feet_down(SIDES)
        self.front_anchor = position
        ideal = self.sim.contact_model == "ideal"
        self.events.append(events.Touchdown(
            t, step=self.step_index, side=swing, timing=timing, guard=guard,
            time_in_ssp_s=time_in_phase, foot_height_m=float(position[1] - self.stance_anchor[1]),
            foot_velocity_mps=velocity.tolist(), kinetic_energy_before_J=kinetic_before,
            kinetic_energy_after_J=self.plant.energy(q, v_plus)[0],
            impulses_Ns={side: impulses[i].tolist() for i, side in enumerate(SIDES)} if ideal
            else None,
            sensed_normal_force_N=None if ideal
            else float(self.sensed_forces_N[_SIDE_ROW[swing], 1]),
        ))  # fmt: skip
        self.armed = False  # a foot lands once per step
        self.touchdown_time_in_ssp_s = time_in_phase
        if no_dsp:
            self.phase = Phase.SSP
            self._swap(t, q, v_plus)
            return q, v_plus
        # The first sample at or after the touchdown: the next one for a crossing inside
        # a step, this one for a sampled guard (which fires at a sample instant).
        self._start_dsp(t, self._first_sample_at(t))
        return q, v_plus

    def _swap(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        new_stance = other_side(self.stance)
        self.plant.lift(self.stance)
        self._set_feet_down((new_stance,))
        theta_before, dtheta_before = self.sim.coords[self.stance].from_generalized(q, v)
        theta_after, dtheta_after = self.sim.coords[new_stance].from_generalized(q, v)
        self.events.append(events.Swap(
            t, step=self.step_index, new_stance=new_stance, theta_before=theta_before.tolist(),
            dtheta_before=dtheta_before.tolist(), theta_after=theta_after.tolist(),
            dtheta_after=dtheta_after.tolist(),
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
        self.force_window[:] = 0.0
        self._start_ssp(t, self._first_sample_at(t))

    def _first_sample_at(self, t: float) -> int:
        """Index of the first control sample at or after t."""
        return int(math.ceil(t / self.sim.dt_control_s - 1e-9))

    def _set_feet_down(self, sides: tuple[str, ...]) -> None:
        """The feet the phase has on the ground, and the virtual-ankle moments they take."""
        self.feet_down = _feet_mask(sides)
        self.ground_moment_map = self.point_ankle_map * self.feet_down[:, None]

    def _fall(self, t: float, reason: str) -> None:
        self.fall_reason = reason
        self.outcome = Outcome.FELL
        self.end_time_s = t
        self.events.append(events.Fallen(t, reason))
        self.done = True

    def _truncate(self, t: float) -> None:
        self.outcome = Outcome.TRUNCATED
        reason = (f"time limit {self.sim.t_end_s:.3f} s reached after {self.step_index} of"
                  f" {self.cfg.steps} steps")  # fmt: skip
        self.events.append(events.Truncated(t, reason))
        self.end_time_s = t

    def _start_ssp(
        self,
        t: float,
        first_sample: int,
        start: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """The SSP reference from t; from the initial (θ, θ̇) ``start``, blended in if set."""
        self.phase_start_s = t
        duration = self.params.ssp_duration_s
        span, search = duration, None
        if self.senses_forces:  # past the reference's end the swing foot seeks the ground
            extra = int(math.ceil(self.cfg.late_touchdown_limit_s / self.sim.dt_control_s))
            span += extra * self.sim.dt_control_s
        times = self._sample_times(first_sample, span) - t
        if self.senses_forces:
            search = self.gait.touchdown_search(times[times >= duration] - duration,
                                                self.cfg.touchdown_search_speed_mps)  # fmt: skip
            times = times[times < duration]
        times = np.clip(times, 0.0, duration * (1 - 1e-12))
        kinematics = self.gait.kinematics(times)
        self.reference = _PhaseReference(kinematics, first_sample, self.stance_anchor, search)
        blend = self.cfg.reference_blend_s
        if start is not None and blend > 0.0:
            reference = self.reference
            offset = start[0] - reference.theta[0], start[1] - reference.dtheta[0]
            since = (first_sample + np.arange(len(reference.theta))) * self.sim.dt_control_s - t
            delta = blend_offset(*offset, blend, since)
            reference.theta = reference.theta + delta[0]
            reference.dtheta = reference.dtheta + delta[1]
            reference.ddtheta = reference.ddtheta + delta[2]

    def _start_dsp(self, t: float, first_sample: int) -> None:
        self.phase_start_s = t
        p = self.params
        times = self._sample_times(first_sample, p.dsp_duration_s) - t
        times = p.ssp_duration_s + np.clip(times, 0.0, p.dsp_duration_s)
        front_x = float(self.front_anchor[0] - self.stance_anchor[0])
        kinematics = self.gait.kinematics(
            times, front_foot_x_m=front_x, touchdown_time_s=self.touchdown_time_in_ssp_s
        )
        self.reference = _PhaseReference(kinematics, first_sample, self.stance_anchor)

    def _sample_times(self, first_sample: int, duration_s: float) -> np.ndarray:
        count = int(math.ceil(duration_s / self.sim.dt_control_s)) + 2
        return (first_sample + np.arange(count)) * self.sim.dt_control_s

    # -- logging -------------------------------------------------------------------

    def _log_sample(self, n: int, row: list[np.ndarray]) -> None:
        """Write sample n: ``row`` holds the :class:`_Log` fields up to the contact data."""
        plant = self.plant
        moments = plant.foot_moments_Nm() + self.ground_moment_map.dot(self.u_applied)
        row += [plant.foot_forces_N().ravel(), moments, plant.point_forces_N.ravel(),
                plant.point_status]  # fmt: skip
        try:
            internals = self.sim.controller.internals()
        except Exception as exc:  # a plug-in may raise anything
            self._controller_failed(self.t_now_s, f"internals() raised {exc!r}", exc)
        self.log.record(n, row, internals)

    def _contact_solver_record(self) -> dict[str, float] | None:
        """The frictional contact solver's steps, unconverged steps and worst residual."""
        if not isinstance(self.plant, FrictionalPlant):
            return None
        contacts = self.plant.contacts
        return {"steps": contacts.steps, "unconverged_steps": contacts.unconverged_steps,
                "worst_residual": contacts.worst_residual,
                "tolerance_Ns": contacts.settings.tolerance_Ns}  # fmt: skip

    def _trajectory(self, wall_time_s: float) -> Trajectory:
        sim = self.sim
        columns, internals = self.log.columns()
        header = columns["header"]
        scenario = sim.scenario
        meta = {
            "scenario": scenario.name,
            "robot": sim.nominal.name,
            "robot_source": scenario.robot,
            "plant_robot": self.plant_robot.name,
            "contact_model": sim.contact_model,
            "friction_coefficient": scenario.plant.friction_coefficient,
            "soles": sim.nominal.has_soles,
            "contact_points": [point.name for point in self.plant.points],
            "actuator_names": list(sim.nominal.actuator_names),
            "torque_limits_Nm": sim.torque_limits_Nm.tolist(),
            "torque_limits_applied": self.limits is not None,
            "touchdown_force_N": sim.touchdown_force_N,
            "contact_solver": self._contact_solver_record(),
            "actuation": "feasibility layer" if sim.feasibility else "paper maps",
            "actuation_bindings": [name for name in self.binding_codes if name is not None],
            "initial_velocity": scenario.simulation.initial_velocity,
            "reference_blend_s": scenario.simulation.reference_blend_s,
            "controller": sim.controller.name or type(sim.controller).__name__,
            "controller_parameters": sim.controller.parameters(),
            "control_rate_hz": scenario.simulation.control_rate_hz,
            "plant_dt_s": sim.dt_plant_s,
            "steps_requested": scenario.simulation.steps,
            "steps_completed": self.step_index,
            "outcome": self.outcome.value,
            "fell": self.outcome is Outcome.FELL,
            "fall_reason": self.fall_reason,
            "sim_time_s": getattr(self, "end_time_s", float(header[-1, 0]) if len(header) else 0.0),
            "wall_time_s": wall_time_s,
            "seed": scenario.seed,
            "gait": asdict(self.params),
            "gait_rule": scenario.gait_rule,
            "sole": asdict(sim.nominal.spec.sole),
            "joint_limits_rad": _joint_limits(sim.nominal),
            "paper_theta_limits_rad": None
            if sim.nominal.spec.paper_limits is None
            else [
                list(sim.nominal.spec.paper_limits.theta_lower_rad),
                list(sim.nominal.spec.paper_limits.theta_upper_rad),
            ],  # fmt: skip
            "total_mass_kg": sim.nominal.total_mass_kg,
            "complete": self.outcome in (Outcome.WALKED, Outcome.FELL, Outcome.TRUNCATED),
            "scenario_toml": scenario_toml(scenario),
        }
        return Trajectory(
            t_s=header[:, 0].copy(),
            q=columns["q"],
            v=columns["v"],
            theta=columns["theta"],
            dtheta=columns["dtheta"],
            theta_d=columns["theta_d"],
            dtheta_d=columns["dtheta_d"],
            ddtheta_d=columns["ddtheta_d"],
            T_theta=columns["T_theta"],
            u=columns["u"],
            u_command=columns["u_command"],
            actuator_velocity=columns["v"] @ self.selection,  # φ̇ = Sᵀ v, all samples at once
            contact_forces_N=columns["forces"],
            contact_moments_Nm=columns["moments"],
            contact_point_forces_N=columns["point_forces"],
            contact_point_status=columns["point_status"].astype(np.int8),
            in_contact=columns["in_contact"] > 0.5,
            feet_position_m=columns["feet"],
            hip_position_m=columns["hip"],
            hip_reference_m=columns["hip_ref"],
            swing_foot_reference_m=columns["foot_ref"],
            phase=header[:, 1].astype(np.int8),
            stance=header[:, 2].astype(np.int8),
            step=header[:, 3].astype(np.int32),
            actuation_status=header[:, 4].astype(np.int8),
            actuation_binding=header[:, 5].astype(np.int16),
            internals=internals,
            events=self.events,
            meta=meta,
        )


class _Log:
    """Preallocated log: one packed float row per sample, one ``record`` call each.

    Writing one concatenated row costs a fraction of writing twenty arrays; the
    columns are unpacked once at the end (:meth:`columns`).
    """

    def __init__(self, n_max: int, nq: int, nv: int, points: int) -> None:
        self.n_max = n_max
        self.count = 0
        self.fields: list[tuple[str, tuple[int, ...]]] = [
            ("header", (6,)), ("q", (nq,)), ("v", (nv,)), ("theta", (5,)), ("dtheta", (5,)),
            ("theta_d", (5,)), ("dtheta_d", (5,)), ("ddtheta_d", (5,)), ("T_theta", (5,)),
            ("u", (6,)), ("u_command", (6,)), ("in_contact", (2,)), ("feet", (2, 2)),
            ("hip", (2,)), ("hip_ref", (2,)), ("foot_ref", (2,)), ("forces", (2, 2)),
            ("moments", (2,)), ("point_forces", (points, 2)), ("point_status", (points,)),
        ]  # fmt: skip
        self.internal_fields: list[tuple[str, tuple[int, ...]]] = []
        self.rows: np.ndarray | None = None

    def record(self, n: int, values: list[np.ndarray], internals: dict[str, np.ndarray]) -> None:
        """Write sample n: ``values`` in :attr:`fields` order, then the controller internals."""
        parts = values + [value.ravel() for value in internals.values()]
        if self.rows is None:  # the internals' keys and shapes are fixed from the first sample
            self.internal_fields = [(name, np.shape(value)) for name, value in internals.items()]
            width = sum(int(np.prod(shape)) for _, shape in self.fields + self.internal_fields)
            self.rows = np.zeros((self.n_max, width))
        np.concatenate(parts, out=self.rows[n])
        self.count = n + 1

    def columns(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The recorded samples unpacked: (logged fields, controller internals)."""
        rows = np.zeros((0, 0)) if self.rows is None else self.rows[: self.count]
        unpacked: list[dict[str, np.ndarray]] = [{}, {}]
        start = 0
        for target, fields in ((0, self.fields), (1, self.internal_fields)):
            for name, shape in fields:
                size = int(np.prod(shape))
                block = rows[:, start : start + size] if len(rows) else np.zeros((0, size))
                unpacked[target][name] = block.reshape(len(block), *shape).copy()
                start += size
        return unpacked[0], unpacked[1]
