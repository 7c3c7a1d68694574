"""What a run of a scenario is made of, decided once: robots, plant, gait, rates and limits.

Every rule that makes a scenario coherent lives here, and every way of running
one (:class:`~bipedctl.hybrid.simulator.Simulator`, :func:`~bipedctl.hybrid.closed_loop`,
sweeps, benchmarks, environments) starts from :meth:`RunSetup.from_scenario`:

* the **nominal robot** (what the controller knows) gets the feet the plant walks
  on: soles for ``plant.feet = "sole"``, or ``"auto"`` on a plant that does not
  hold the feet for a robot whose spec has a ``[foot]``; the URDF's own feet
  always; point feet otherwise. A point foot takes an ankle torque only on a plant
  that holds it (``virtual_ankle_torque``): a real floor gives no moment at a point;
* the **plant robot** is the nominal one perturbed (``plant.mass_scale``,
  ``plant.inertia_scale``), never shared with the controller;
* the **plant** is the registered contact model ``plant.contact`` built from the
  ``[plant]`` table (:meth:`~bipedctl.plant.Plant.build`);
* the **gait** is planned on the nominal robot (the scenario's parameters, or the
  leg-length rule) and checked before anything runs;
* the **rates**: the plant step divides the control period; the log is sized for
  the whole run and refused if larger than ``simulation.max_samples``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from types import ModuleType
from typing import Any

import numpy as np

from bipedctl.actuation import FeasibilityLayer, FeasibilitySettings, FootServo
from bipedctl.compiled import core as compiled_core
from bipedctl.errors import ConfigurationError
from bipedctl.gait import PaperGait
from bipedctl.gait.scaling import gait_parameters_for
from bipedctl.model import SIDES, CompiledStanceCoordinates, Robot, StanceCoordinates, load_robot
from bipedctl.plant import Plant, plant_class
from bipedctl.scenarios import Scenario, ScenarioError, check_scenario


@dataclass(frozen=True, eq=False)
class RunSetup:
    """A scenario resolved into the parts of a run.

    Attributes:
        scenario: The experiment.
        nominal: The robot the controller knows, with the plant's feet.
        plant_robot: The robot the plant simulates (the perturbed nominal one).
        plant_type: The registered contact model.
        gait: The planned, checked gait (on the nominal robot); None for a loop held in
            one phase (:func:`~bipedctl.hybrid.simulator.closed_loop` of a robot).
        coords: The nominal robot's stance coordinates per side.
        control_period_s: Control period T_c [s].
        plant_dt_s: Plant step [s], T_c divided by :attr:`substeps`.
        substeps: Plant steps per control period.
        t_end_s: Time limit of the run [s].
        max_log_samples: Control samples the log holds.
        torque_limits_Nm: The motors' limits per actuator (the robot's) [N·m].
        torque_limits_applied: Whether the motors saturate at them.
        touchdown_force_N: A foot force sensor's touchdown threshold [N].
        feasibility: The feasibility layer, or None for the paper's maps.
        foot_servo: The ankle servo holding a swing foot body level (robots with soles).
        initial_state: (θ, θ̇) to start from instead of the reference, or None.
        fall_hip_height_m: Hip height above the stance foot below which the robot fell [m].
        core: The compiled core the run steps on (``simulation.backend = "compiled"``
            and the core usable), or None: the Python path.
    """

    scenario: Scenario
    nominal: Robot
    plant_robot: Robot
    plant_type: type[Plant]
    gait: PaperGait | None
    coords: dict[str, StanceCoordinates]
    control_period_s: float
    plant_dt_s: float
    substeps: int
    t_end_s: float
    max_log_samples: int
    torque_limits_Nm: np.ndarray
    torque_limits_applied: bool
    touchdown_force_N: float
    feasibility: FeasibilityLayer | None
    foot_servo: FootServo | None
    initial_state: tuple[np.ndarray, np.ndarray] | None
    fall_hip_height_m: float
    core: ModuleType | None = None

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        *,
        initial_state: tuple[Any, Any] | None = None,
        nominal: Robot | None = None,
        plant_robot: Robot | None = None,
        plan_gait: bool = True,
    ) -> RunSetup:
        """Resolve ``scenario``; ``nominal`` / ``plant_robot`` replace the robots it names.

        Args:
            scenario: The experiment.
            initial_state: (θ, θ̇) to start from (else ``simulation.initial_theta_rad``
                if set, else the reference at t = 0).
            nominal: The controller's robot instead of ``scenario.robot`` (with its feet).
            plant_robot: The plant's robot instead of the perturbed nominal one.
            plan_gait: Plan and check the gait (False: a loop held in one phase, which
                walks no gait and has no time limit).

        Raises:
            ScenarioError: The plant does not fit the robot, the gait's blend is too
                long, or the run needs more samples than ``simulation.max_samples``.
            ConfigurationError: A bad ``initial_state``.
            GaitInfeasible: The robot cannot follow the gait.
        """
        check_scenario(scenario, f"scenario '{getattr(scenario, 'name', scenario)}'")
        sim, plant = scenario.simulation, scenario.plant
        plant_type = plant_class(plant.contact)
        nominal = nominal or nominal_robot(scenario)
        events = scenario.events
        for link in [e.link for e in events.payloads] + [e.link for e in events.torques]:
            nominal.resolve_link(link)  # an unknown link fails now, not mid-run
        gait = _checked_gait(scenario, nominal) if plan_gait else None
        if initial_state is None and sim.initial_theta_rad is not None:
            initial_state = (sim.initial_theta_rad, sim.initial_dtheta_rad_s)
        control_period_s = scenario.control_period_s
        substeps = round(control_period_s / sim.plant_dt_s)
        t_end_s, max_log_samples = _duration(scenario, gait)
        torque_limits_Nm = nominal.torque_limits_Nm()
        act = scenario.actuation
        leg = nominal.leg("left")
        fall_hip_height_m = (
            0.5 * (leg.thigh_length_m + leg.shank_length_m)
            if sim.fall_hip_height_m is None
            else sim.fall_hip_height_m
        )
        core = compiled_core() if sim.backend == "compiled" else None
        coordinates: dict[str, StanceCoordinates] = (
            {side: StanceCoordinates(nominal, side) for side in SIDES} if core is None
            else {side: CompiledStanceCoordinates(nominal, side, core) for side in SIDES}
        )  # fmt: skip
        return cls(
            scenario=scenario,
            nominal=nominal,
            plant_robot=plant_robot
            or nominal.perturbed(mass_scale=plant.mass_scale, inertia_scale=plant.inertia_scale),
            plant_type=plant_type,
            gait=gait,
            coords=coordinates,
            control_period_s=control_period_s,
            plant_dt_s=control_period_s / substeps,
            substeps=substeps,
            t_end_s=t_end_s,
            max_log_samples=max_log_samples,
            torque_limits_Nm=torque_limits_Nm,
            torque_limits_applied=plant.torque_limits,
            touchdown_force_N=sim.touchdown_force_fraction
            * nominal.total_mass_kg
            * nominal.gravity_mps2,
            feasibility=_feasibility_layer(scenario, nominal) if act.feasibility else None,
            foot_servo=FootServo(nominal, act.foot_servo_hz) if nominal.has_soles else None,
            initial_state=_checked_state(initial_state),
            fall_hip_height_m=fall_hip_height_m,
            core=core,
        )

    @property
    def walking_gait(self) -> PaperGait:
        """The gait (raises for a setup planned without one: a loop held in one phase)."""
        if self.gait is None:
            raise ConfigurationError(
                f"scenario '{self.scenario.name}' was set up without a gait",
                "set it up with plan_gait=True to run the phase table",
            )
        return self.gait

    @property
    def motor_limits_Nm(self) -> np.ndarray | None:
        """The limits the motors saturate at, or None when the scenario applies none."""
        return self.torque_limits_Nm if self.torque_limits_applied else None

    def make_plant(self, robot: Robot | None = None) -> Plant:
        """The scenario's contact model on ``robot`` (default: :attr:`plant_robot`).

        On the compiled core where the contact model has a compiled twin.
        """
        plant = self.plant_type.build(robot or self.plant_robot, self.scenario.plant)
        return plant if self.core is None else plant.with_core(self.core)


def nominal_robot(scenario: Scenario) -> Robot:
    """The robot the controller knows, with the feet the scenario's plant walks on.

    The rules are the module docstring's.

    Raises:
        ScenarioError: The combination is not physical or the robot lacks a [foot].
    """
    plant = scenario.plant
    robot = load_robot(scenario.robot)
    floor = not plant_class(plant.contact).holds_feet
    has_foot = robot.spec.has_foot_bodies
    where = f"scenario '{scenario.name}' on robot '{robot.name}'"
    if plant.virtual_ankle_torque:
        if floor:
            raise ScenarioError(
                f"{where}: plant.virtual_ankle_torque = true with plant.contact ="
                f" '{plant.contact}': a real floor gives no moment at a point foot",
                "keep the virtual-foot assumption on plant.contact = 'ideal', or use a robot"
                " whose spec has a [foot] (docs/model.md)",
            )
        robot = robot.with_virtual_ankles()
    soles = plant.feet == "sole" or (plant.feet == "auto" and floor and has_foot)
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
    if floor and not soles and robot.spec.ankle_actuated:
        raise ScenarioError(
            f"{where}: plant.contact = '{plant.contact}' with point feet, but the robot has"
            " ankle motors (ankle_actuated = true): a point contact cannot take an ankle"
            " torque",
            "give the robot's spec a [foot] table (docs/model.md) so that the plant walks on"
            " soles, or use plant.contact = 'ideal'",
        )
    return robot.with_feet() if soles else robot


def _checked_gait(scenario: Scenario, nominal: Robot) -> PaperGait:
    """The scenario's gait on the nominal robot, checked; its first blend fits its SSP.

    Raises:
        GaitInfeasible: The robot cannot follow the gait.
        ScenarioError: ``simulation.reference_blend_s`` outlasts the first SSP.
    """
    gait = PaperGait(nominal, **given_gait_parameters(scenario, nominal))
    gait.check(nominal)
    blend_s = scenario.simulation.reference_blend_s
    if blend_s > gait.parameters.resolved().ssp_duration_s:
        raise ScenarioError(
            f"scenario '{scenario.name}': simulation.reference_blend_s = {blend_s} s is"
            " longer than the first single support",
            "blend over at most the SSP duration (e.g. 0.1 s)",
        )
    return gait


def _duration(scenario: Scenario, gait: PaperGait | None) -> tuple[float, int]:
    """(time limit [s], control samples the log holds); (inf, 0) without a gait.

    Raises:
        ScenarioError: The log would outgrow ``simulation.max_samples``.
    """
    if gait is None:
        return math.inf, 0
    sim = scenario.simulation
    t_end_s = sim.max_time_s or sim.steps * gait.step_duration_s + 1.0
    samples = int(math.ceil(t_end_s / scenario.control_period_s)) + 1
    if samples > sim.max_samples:
        raise ScenarioError(
            f"scenario '{scenario.name}': {sim.steps} steps of {gait.step_duration_s:g} s"
            f" at {sim.control_rate_hz:g} Hz need {samples:,} control samples, more than"
            f" simulation.max_samples = {sim.max_samples:,} (the log is allocated before the"
            " run starts)",
            "walk fewer steps or lower the control rate; for a longer run raise"
            " simulation.max_samples (about 1.2 kB of memory per sample)",
        )
    return t_end_s, samples


def _feasibility_layer(scenario: Scenario, nominal: Robot) -> FeasibilityLayer:
    """The feasibility layer of ``[actuation]`` on the nominal robot and the floor's μ."""
    act, plant = scenario.actuation, scenario.plant
    limits = nominal.torque_limits_Nm() if plant.torque_limits else np.full(6, np.inf)
    settings = FeasibilitySettings(
        min_normal_force_fraction=act.min_normal_force_fraction,
        friction_fraction=act.friction_fraction,
        cop_margin_m=act.cop_margin_m,
    )
    return FeasibilityLayer(nominal, limits, plant.friction_coefficient, settings)


def given_gait_parameters(scenario: Scenario, robot: Robot) -> dict[str, Any]:
    """The gait parameters the scenario gives for ``robot`` (its own, or the leg-length rule's)."""
    parameters = scenario.gait
    if scenario.gait_rule == "leg_length":
        parameters = gait_parameters_for(robot)
    return {k: v for k, v in asdict(parameters).items() if v is not None}


def _checked_state(state: tuple[Any, Any] | None) -> tuple[np.ndarray, np.ndarray] | None:
    if state is None:
        return None
    theta0, dtheta0 = (np.asarray(x, dtype=float) for x in state)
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
    return theta0, dtheta0
