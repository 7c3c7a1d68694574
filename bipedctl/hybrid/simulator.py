"""The simulator: the closed loop's step repeated until the run walks, falls or runs out of time.

A :class:`Simulator` resolves its scenario once (:class:`~bipedctl.hybrid.setup.RunSetup`),
builds the controller and the :class:`~bipedctl.hybrid.closed_loop.ClosedLoop`,
and each :meth:`Simulator.run` begins the loop at the scenario's start and calls
:meth:`ClosedLoop.step` until the phase machine ends the run; the log becomes a
:class:`~bipedctl.hybrid.trajectory.Trajectory`. A controller that fails and a
Ctrl-C end the run early with the samples so far (:class:`ControllerFailure`,
:class:`RunInterrupted`).

The phase machine is :data:`bipedctl.hybrid.phase_table.TRANSITIONS`; its guards
and resets are :mod:`bipedctl.hybrid.phase_machine`; the stages of a sample are
:mod:`bipedctl.hybrid.stages`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from bipedctl.controllers import Controller, make_controller
from bipedctl.errors import ConfigurationError, ControllerError, ControllerFailure, RunInterrupted
from bipedctl.hybrid import events
from bipedctl.hybrid.closed_loop import ClosedLoop
from bipedctl.hybrid.phase_table import Outcome
from bipedctl.hybrid.record import (
    ControllerRecord,
    GaitRecord,
    PlantRecord,
    RobotRecord,
    RunRecord,
    RunResult,
    json_values,
)
from bipedctl.hybrid.setup import RunSetup
from bipedctl.hybrid.stages import CommandError
from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.interrupts import interruption
from bipedctl.model import Robot
from bipedctl.scenarios import Scenario, load_scenario, scenario_toml
from bipedctl.scenarios.scenario import ActuationConfig, PlantConfig, SimulationConfig

ProgressCallback = Callable[[float, float], None]


class Simulator:
    """Runs one :class:`~bipedctl.scenarios.Scenario`.

    Args:
        scenario: The experiment.
        controller: A controller instance to use instead of the scenario's.
        initial_state: (θ, θ̇) to start from instead of the reference at t = 0.
        progress: Called as ``progress(t_s, t_end_s)`` about every 0.1 s of
            simulated time.
        stretches: Run the samples where nothing can happen in the compiled core
            (:mod:`~bipedctl.hybrid.stretch`; the same run to rounding); False runs
            every sample through the Python stages.

    Attributes:
        setup: The scenario resolved (robots, plant, gait, rates, limits).
        controller: The law.
        loop: The closed loop every run steps.

    Raises:
        ScenarioError: The plant the scenario asks for does not fit the robot (a
            floor under point feet with ankle motors, soles without a ``[foot]``).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        controller: Controller | None = None,
        initial_state: tuple[np.ndarray, np.ndarray] | None = None,
        progress: ProgressCallback | None = None,
        stretches: bool = True,
    ) -> None:
        """Resolve the scenario, plan and check the gait, build the controller and the loop."""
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
        self.setup = RunSetup.from_scenario(scenario, initial_state=initial_state)
        self.scenario = scenario
        self.controller = controller or make_controller(
            scenario.controller.name, **scenario.controller.params
        )
        self.progress = progress
        self.loop = ClosedLoop(self.setup, self.controller, stretches=stretches)

    def run(self) -> Trajectory:
        """Simulate until the requested steps are walked, the robot falls or time runs out.

        The loop begins anew (plant, controller, noise), so every run of one
        Simulator is the same.

        Raises:
            ControllerFailure: The controller raised, or returned a Tθ that is not
                five finite numbers; its ``trajectory`` ends at the last good sample.
            RunInterrupted: KeyboardInterrupt; its ``trajectory`` holds the samples so far.
        """
        loop = self.loop
        wall_start_s = time.perf_counter()
        loop.begin()
        t_end_s = self.setup.t_end_s
        next_progress_s = 0.1
        period_s = loop.control_period_s
        stretch = max(1, round(0.1 / period_s))  # samples; Ctrl-C and progress wait no longer
        try:
            while loop.run_quietly(stretch) or loop.step() is not None:
                t = (loop.samples - 1) * period_s
                if self.progress is not None and t >= next_progress_s:
                    self.progress(t, t_end_s)
                    next_progress_s += 0.1
        except CommandError as exc:
            raise self.controller_failed(exc, time.perf_counter() - wall_start_s) from exc.cause
        except KeyboardInterrupt:
            t = loop.t_s
            reason = f"interrupted ({interruption()}) at t = {t:.4f} s"
            machine = loop.machine
            machine.stop(t, Outcome.INTERRUPTED, events.Interrupted(t, reason))
            raise RunInterrupted(
                f"scenario '{self.scenario.name}': {reason} ({machine.phase.value}, step"
                f" {machine.step_index}); the samples so far are kept, marked incomplete",
                "run it again to completion; or look at the partial run",
                trajectory=self.trajectory(time.perf_counter() - wall_start_s),
            ) from None
        return self.trajectory(time.perf_counter() - wall_start_s)

    def controller_failed(self, exc: CommandError, wall_time_s: float) -> ControllerFailure:
        """The run stopped by the controller's failure ``exc``, as a :class:`ControllerFailure`.

        The phase machine stops with outcome "controller failed"; the error names the
        controller, the time and the phase, and holds the trajectory so far.
        """
        loop, machine = self.loop, self.loop.machine
        t = loop.t_s
        name = self.controller.name or type(self.controller).__name__
        problem = (f"controller '{name}' {exc.what} at t = {t:.4f} s ({machine.phase.value}, step"
                   f" {machine.step_index}, stance {machine.stance})")  # fmt: skip
        machine.stop(t, Outcome.CONTROLLER_FAILED, events.ControllerFailed(t, problem))
        count = 0 if loop.log is None else loop.log.count
        return ControllerFailure(
            problem + f"; the {count} samples before it are kept",
            exc.fix,
            trajectory=self.trajectory(wall_time_s),
        )

    def trajectory(self, wall_time_s: float) -> Trajectory:
        """The run so far as a :class:`Trajectory`."""
        loop = self.loop
        assert loop.log is not None
        columns, internals = loop.log.columns()
        header = columns["header"]
        machine = loop.machine
        plant = loop.plant
        result = RunResult(
            outcome=machine.outcome.value,
            fall_reason=machine.fall_reason,
            steps_completed=machine.step_index,
            sim_time_s=machine.end_time_s
            if machine.end_time_s is not None
            else (float(header[-1, 0]) if len(header) else 0.0),
            wall_time_s=wall_time_s,
            complete=machine.outcome in (Outcome.WALKED, Outcome.FELL, Outcome.TRUNCATED),
            actuation_bindings=tuple(loop.actuation.bindings),
            contact_solver=plant.solver_record(),
        )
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
            actuator_velocity=columns["v"] @ loop.selection,  # φ̇ = Sᵀ v, all samples at once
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
            record=self.record(plant.robot.name, plant.backend),
            result=result,
            internals=internals,
            events=list(machine.events),
        )

    def record(self, plant_robot: str, backend: str) -> RunRecord:
        """What this simulator runs.

        Args:
            plant_robot: The plant robot's name at the end.
            backend: What stepped the plant (:attr:`bipedctl.plant.Plant.backend`).
        """
        setup = self.setup
        scenario, nominal = setup.scenario, setup.nominal
        sim, plant = scenario.simulation, scenario.plant
        limits = nominal.spec.paper_limits
        return RunRecord(
            scenario=scenario.name,
            seed=scenario.seed,
            steps_requested=sim.steps,
            robot=RobotRecord(
                name=nominal.name,
                source=scenario.robot,
                plant_robot=plant_robot,
                soles=nominal.has_soles,
                total_mass_kg=nominal.total_mass_kg,
                contact_points=tuple(point.name for point in self.loop.plant.points),
                actuator_names=tuple(nominal.actuator_names),
                torque_limits_Nm=tuple(
                    float(x) if np.isfinite(x) else None for x in setup.torque_limits_Nm
                ),
                joint_limits_rad=_joint_limits(nominal),
                paper_theta_limits_rad=None
                if limits is None
                else (tuple(limits.theta_lower_rad), tuple(limits.theta_upper_rad)),
                sole=nominal.spec.sole,
            ),
            plant=PlantRecord(
                contact_model=plant.contact,
                holds_feet=setup.plant_type.holds_feet,
                friction_coefficient=plant.friction_coefficient,
                settings=json_values(plant.settings),
                torque_limits_applied=setup.torque_limits_applied,
                touchdown_force_N=setup.touchdown_force_N,
                sensing_time_s=sim.touchdown_debounce_s,
                control_rate_hz=sim.control_rate_hz,
                plant_dt_s=setup.plant_dt_s,
                backend=backend,
            ),
            gait=GaitRecord(
                rule=scenario.gait_rule,
                parameters=setup.walking_gait.parameters.resolved(),
                initial_velocity=sim.initial_velocity,
                reference_blend_s=sim.reference_blend_s,
                double_support=sim.double_support,
            ),
            controller=ControllerRecord(
                name=self.controller.name or type(self.controller).__name__,
                parameters=json_values(self.controller.parameters()),
                actuation="feasibility layer" if setup.feasibility else "paper maps",
            ),
            scenario_toml=scenario_toml(scenario),
            reproduces_paper=scenario.reproduces_paper,
        )


def simulate(
    scenario: Scenario,
    *,
    controller: Controller | None = None,
    progress: ProgressCallback | None = None,
) -> Trajectory:
    """Run ``scenario`` and return its :class:`~bipedctl.hybrid.trajectory.Trajectory`."""
    return Simulator(scenario, controller=controller, progress=progress).run()


def closed_loop(
    scenario_or_robot: Scenario | Robot | str,
    controller: Controller | str | None = None,
    *,
    plant_robot: Robot | None = None,
    contact: str = "ideal",
    control_rate_hz: float = 1000.0,
    plant_dt_s: float = 5e-4,
) -> ClosedLoop:
    """A :class:`ClosedLoop` for a scenario (its robots, plant, actuation) or a robot.

    Both are built by the one construction path (:class:`RunSetup`), so the loop is
    the simulator's.

    Args:
        scenario_or_robot: A scenario (name, path or :class:`~bipedctl.scenarios.Scenario`):
            its nominal robot, perturbed plant, contact model, rates, feasibility
            layer and limits. Or a :class:`~bipedctl.model.Robot`: the scenario of
            :func:`robot_scenario` (the paper's maps, no torque limits) on
            ``plant_robot`` (default: the robot itself).
        controller: A controller or its name (default: the scenario's, or "anftsm").
        plant_robot: With a robot: the plant's (a perturbed copy, say).
        contact: With a robot: the contact model ("ideal", "frictional", ...).
        control_rate_hz: With a robot: the control rate [Hz].
        plant_dt_s: With a robot: the plant step [s], a divisor of the control period.
    """
    if isinstance(scenario_or_robot, Robot):
        nominal = scenario_or_robot
        scenario = robot_scenario(nominal, contact, control_rate_hz, plant_dt_s)
        setup = RunSetup.from_scenario(
            scenario, nominal=nominal, plant_robot=plant_robot or nominal, plan_gait=False
        )
    else:
        scenario = (scenario_or_robot if not isinstance(scenario_or_robot, str)
                    else load_scenario(scenario_or_robot))  # fmt: skip
        setup = RunSetup.from_scenario(scenario)
    if isinstance(controller, Controller):
        law = controller
    else:
        name = controller or scenario.controller.name
        params = scenario.controller.params if controller is None else {}
        law = make_controller(name, **params)
    return ClosedLoop(setup, law, log=False)


def robot_scenario(
    robot: Robot, contact: str = "ideal", control_rate_hz: float = 1000.0, plant_dt_s: float = 5e-4
) -> Scenario:
    """The scenario of a bare robot's closed loop: the paper's maps, no torque limits.

    The robot is named by its spec file (``scenario.robot``); the loop is given the
    Robot itself, so a perturbed or payload copy runs as it is.
    """
    source = robot.spec.source
    scenario = Scenario(
        name=f"closed loop of {robot.name}",
        seed=0,
        robot=str(source) if source is not None else robot.spec.name,
        plant=PlantConfig(contact=contact, torque_limits=False),
        actuation=ActuationConfig(feasibility=False),
        simulation=SimulationConfig(control_rate_hz=control_rate_hz, plant_dt_s=plant_dt_s),
    )
    return replace(scenario, outputs=replace(scenario.outputs, physical_floor=False))


def _joint_limits(robot: Robot) -> dict[str, tuple[float, float, float]]:
    """{joint: (q index, lower, upper)} of the hips, knees and ankles [rad]."""
    model = robot.model
    limits = {}
    for name in robot.limited_joints():
        index = model.joints[model.getJointId(name)].idx_q
        lower, upper = model.lowerPositionLimit[index], model.upperPositionLimit[index]
        limits[name] = (float(index), float(lower), float(upper))
    return limits
