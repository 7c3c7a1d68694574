"""Scenarios: one experiment as strict TOML mapped to frozen dataclasses.

A scenario names the robot, the plant perturbation, the gait, the controller and
its parameters, the events (payloads, external torques, sensor noise), the
simulation settings and the outputs. Unknown keys are rejected with the dotted
key named; every value is type-checked; the random seed is explicit.
``bc.load_scenario("paper")`` loads a shipped scenario, or give a TOML path.
Every key and its default: ``docs/scenarios.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from bipedctl.config import from_mapping, read_toml
from bipedctl.errors import BipedctlError
from bipedctl.gait import GaitParameters
from bipedctl.plant import DEFAULT_PLANT_DT_S


class ScenarioError(BipedctlError):
    """A scenario file is malformed or names something that does not exist."""


@dataclass(frozen=True)
class PlantConfig:
    """The plant: contact model, feet, motors and true parameters vs the nominal robot.

    Attributes:
        contact: "ideal" (bilateral feet, the paper's assumption, exact) or
            "frictional" (unilateral contact points with Coulomb friction).
        friction_coefficient: Coulomb μ of the floor; the frictional plant's, and the
            bound the ideal plant's forces are judged against.
        feet: "point" (the URDF's point feet), "sole" (the spec's [foot] bodies with
            heel and toe) or "auto" (soles for the frictional plant, point feet for the
            ideal one).
        torque_limits: Clip every joint torque to the robot's limits (off only for
            the paper's replica: the paper states no limits).
        mass_scale: Every body mass is multiplied by this.
        inertia_scale: Every rotational inertia (about the COM) is multiplied by this.
        baumgarte_kp_per_s2: Ideal plant: contact stabilisation position gain [1/s²].
        baumgarte_kd_per_s: Ideal plant: contact stabilisation velocity gain [1/s].
        virtual_ankle_torque: Let a robot without ankle motors (spec
            ``ankle_actuated = false``) take stance-ankle torque: the virtual-foot
            assumption that fully actuated control laws need (docs/robots.md). Ideal
            plant only: a real floor gives no moment at a point.
    """

    contact: Literal["ideal", "frictional"] = "ideal"
    friction_coefficient: float = 0.7
    feet: Literal["auto", "point", "sole"] = "auto"
    torque_limits: bool = True
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    baumgarte_kp_per_s2: float = 400.0
    baumgarte_kd_per_s: float = 40.0
    virtual_ankle_torque: bool = False


@dataclass(frozen=True)
class ActuationConfig:
    """What stands between the controller's Tθ and the motors.

    Attributes:
        feasibility: Pass every command through the feasibility layer
            (:mod:`bipedctl.plant.feasibility`): the torques closest to Tθ that the
            feet and motors can deliver. Off: the paper-literal maps (single
            support's 5×5 map, double support's minimum-norm split with the rear
            ankle free), which ask nothing of the floor.
        min_normal_force_fraction: The layer keeps every foot down loaded with at
            least this fraction of the robot's weight.
        friction_fraction: The layer's friction coefficient as a fraction of the
            floor's μ.
        cop_margin_m: The layer keeps a sole's CoP this far inside heel and toe [m].
        foot_servo_hz: Bandwidth of the ankle servo holding a foot body level in the
            air (:class:`~bipedctl.plant.actuation.FootServo`) [Hz].
    """

    feasibility: bool = True
    min_normal_force_fraction: float = 0.03
    friction_fraction: float = 0.9
    cop_margin_m: float = 0.01
    foot_servo_hz: float = 20.0


@dataclass(frozen=True)
class PayloadEvent:
    """A point mass added to the plant at a time (the controller is not told).

    Attributes:
        t_s: When [s]; applied at the first control sample at or after it.
        link: URDF link carrying it.
        mass_kg: Mass [kg].
        offset_m: Position from the link's COM in the link frame [m].
    """

    t_s: float
    link: str
    mass_kg: float
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TorqueEvent:
    """An external torque about +y on a link, held during [t_s, t_s + duration_s).

    Attributes:
        t_s: Start [s].
        duration_s: Duration [s].
        link: URDF link it acts on.
        torque_Nm: Torque about +y [N·m].
    """

    t_s: float
    duration_s: float
    link: str
    torque_Nm: float


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian noise on the measured θ, θ̇ (standard deviations).

    Attributes:
        theta_rad: σ of the angle noise [rad].
        dtheta_rad_s: σ of the rate noise [rad/s].
    """

    theta_rad: float = 0.0
    dtheta_rad_s: float = 0.0


@dataclass(frozen=True)
class EventsConfig:
    """Plant-side events."""

    payloads: tuple[PayloadEvent, ...] = ()
    torques: tuple[TorqueEvent, ...] = ()
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)


@dataclass(frozen=True)
class ControllerConfig:
    """Controller by registry name (or ``module:Class``) and its parameters."""

    name: str = "anftsm"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SimulationConfig:
    """Rates, tolerances and the start of the run.

    Attributes:
        steps: Steps to walk (one step = SSP + impact + DSP).
        control_rate_hz: Controller rate; its output is held between samples [Hz].
        plant_dt_s: RK4 step of the plant [s]; a divisor of the control period.
        initial_velocity: "zero" (the paper: θ̇(0) = 0) or "reference" (θ̇(0) = θ̇_d(0)).
        reference_blend_s: 0: the paper's reference from t = 0 (with θ̇(0) = 0 the run
            starts with a velocity error). > 0: the first SSP's reference starts at
            the initial state and blends into the planned one over this time (a
            quintic offset with zero rate and acceleration at its end) [s].
        touchdown_tolerance_m: At the end of the SSP reference a swing foot this close
            to the ground counts as touched down (the design touchdown is tangential) [m].
        touchdown_arm_height_m: The touchdown guard arms once the swing foot has been
            this high (so the lift-off at step start is not a touchdown) [m].
        touchdown_time_tolerance_s: Touchdown time localisation tolerance [s].
        touchdown_force_fraction: Frictional plant: a swing foot whose normal force
            exceeds this fraction of the robot's weight has touched down (sensed at
            control samples, as a foot force sensor would), at every sample of the last
            ``touchdown_debounce_s``.
        touchdown_debounce_s: Frictional plant: how long the swing foot's force must
            stay above the threshold to count as a touchdown [s].
        touchdown_search_speed_mps: Frictional plant: past the SSP reference's end
            without touchdown, the swing foot keeps descending at this speed until it
            feels the ground (the hip held) [m/s].
        late_touchdown_limit_s: SSP may overrun its reference this long before the
            run is declared fallen (no touchdown) [s].
        fall_hip_height_m: Hip below this height above the stance foot is a fall [m];
            default half the robot's leg length.
        fall_torso_pitch_rad: |torso pitch| beyond this is a fall [rad].
        max_time_s: Hard stop [s]; default: the planned duration plus 1 s.
    """

    steps: int = 1
    control_rate_hz: float = 1000.0
    plant_dt_s: float = DEFAULT_PLANT_DT_S
    initial_velocity: Literal["zero", "reference"] = "zero"
    reference_blend_s: float = 0.0
    touchdown_tolerance_m: float = 0.005
    touchdown_arm_height_m: float = 0.01
    touchdown_time_tolerance_s: float = 1e-9
    touchdown_force_fraction: float = 0.05
    touchdown_debounce_s: float = 0.003
    touchdown_search_speed_mps: float = 0.05
    late_touchdown_limit_s: float = 0.2
    fall_hip_height_m: float | None = None
    fall_torso_pitch_rad: float = 1.2
    max_time_s: float | None = None


@dataclass(frozen=True)
class OutputsConfig:
    """What ``bipedctl run`` writes besides metrics.json, trajectory.npz and report.md.

    Attributes:
        figures: Write figures/*.png.
        animation: Write animation.html (Meshcat replay).
        animation_rate_hz: Frame rate the animation is decimated to [Hz].
        physical_floor: For a run on the ideal plant, also run
            :meth:`Scenario.on_physical_floor` and report the two side by side
            (``report.md``, ``physical/``).
    """

    figures: bool = True
    animation: bool = True
    animation_rate_hz: float = 30.0
    physical_floor: bool = True


@dataclass(frozen=True)
class Scenario:
    """One experiment.

    Attributes:
        name: Short name.
        description: One line.
        seed: Seed of every random draw (sensor noise).
        robot: Robot name or spec path (``bc.load_robot``).
        plant: Contact model, feet, torque limits, perturbation.
        actuation: The feasibility layer and the foot servo.
        gait: Gait parameters (:class:`~bipedctl.gait.GaitParameters`).
        gait_rule: "as_given" uses ``gait``; "leg_length" derives every gait
            parameter from the robot's legs (:mod:`bipedctl.gait.scaling`) and
            requires ``[gait]`` to be absent.
        controller: Controller and parameters.
        events: Payloads, torques, noise.
        simulation: Rates and tolerances.
        outputs: Files to write.
    """

    name: str
    seed: int
    description: str = ""
    robot: str = "five_link"
    plant: PlantConfig = field(default_factory=PlantConfig)
    actuation: ActuationConfig = field(default_factory=ActuationConfig)
    gait: GaitParameters = field(default_factory=GaitParameters)
    gait_rule: Literal["as_given", "leg_length"] = "as_given"
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    events: EventsConfig = field(default_factory=EventsConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    outputs: OutputsConfig = field(default_factory=OutputsConfig)

    @property
    def control_period_s(self) -> float:
        """1 / control rate [s]."""
        return 1.0 / self.simulation.control_rate_hz

    def on_plant(self, contact: Literal["ideal", "frictional"]) -> Scenario:
        """A copy on the ``contact`` plant; a real floor comes with real motors.

        The frictional plant turns the torque limits on (a scenario that wants it
        without them says so in its TOML); the ideal plant keeps the scenario's choice.
        """
        plant = dataclasses.replace(self.plant, contact=contact)
        if contact == "frictional":
            plant = dataclasses.replace(plant, torque_limits=True)
        return dataclasses.replace(self, plant=plant)

    def on_physical_floor(self) -> Scenario:
        """The same experiment on a real floor: the frictional plant, motors, the feasibility layer.

        Torque limits and the feasibility layer on; a start from rest
        (``initial_velocity = "zero"``) becomes a start already walking
        (``"reference"``): from rest with the COM behind the stance heel, as the paper's
        posture has it, lifting the rear foot can only topple the robot backwards.
        """
        simulation = self.simulation
        if simulation.initial_velocity == "zero":
            simulation = dataclasses.replace(simulation, initial_velocity="reference")
        actuation = dataclasses.replace(self.actuation, feasibility=True)
        moved = self.on_plant("frictional")
        return dataclasses.replace(
            moved, name=f"{self.name} on a physical floor", actuation=actuation,
            simulation=simulation,
            description=f"{self.description} (on a physical floor: soles, friction, motors)",
        )  # fmt: skip

    def with_changes(self, **changes: Any) -> Scenario:
        """A copy with top-level fields replaced (e.g. controller=ControllerConfig(...))."""
        return dataclasses.replace(self, **changes)


def shipped_scenarios() -> dict[str, Path]:
    """``{name: path}`` of the scenarios shipped with bipedctl."""
    folder = Path(str(resources.files("bipedctl.scenarios")))
    return {path.stem: path for path in sorted(folder.glob("*.toml"))}


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name, or a scenario TOML file.

    Raises:
        ScenarioError: Unknown name or missing file, malformed TOML, unknown key,
            wrong type or an inconsistent value; the message names the key.
    """
    shipped = shipped_scenarios()
    text = str(name_or_path)
    if text in shipped:
        path = shipped[text]
    else:
        path = Path(text)
        if not path.is_file():
            raise ScenarioError(
                f"'{text}' is neither a shipped scenario nor a file",
                f"use one of: {', '.join(shipped)}, or the path of a scenario TOML",
            )
    scenario = from_mapping(Scenario, read_toml(path, ScenarioError), "", ScenarioError, str(path))
    check_scenario(scenario, str(path))
    return scenario


def check_scenario(scenario: Scenario, source: str = "scenario") -> None:
    """Check the values the schema cannot (ranges, ratios); for edited scenarios too.

    Raises:
        ScenarioError: Naming the key and the fix.
    """
    sim = scenario.simulation
    ratio = 1.0 / (sim.control_rate_hz * sim.plant_dt_s)
    if sim.steps < 1:
        raise ScenarioError(f"{source}: simulation.steps = {sim.steps}", "walk at least 1 step")
    if sim.control_rate_hz <= 0 or sim.plant_dt_s <= 0 or abs(ratio - round(ratio)) > 1e-9:
        raise ScenarioError(
            f"{source}: simulation.plant_dt_s = {sim.plant_dt_s} s does not divide the control"
            f" period 1/{sim.control_rate_hz} s",
            "choose plant_dt_s = (1 / control_rate_hz) / n for a whole n >= 1",
        )
    if scenario.gait_rule == "leg_length" and scenario.gait != GaitParameters():
        raise ScenarioError(
            f"{source}: gait_rule = 'leg_length' derives every gait parameter, but [gait] sets"
            " some",
            "remove the [gait] table, or use gait_rule = 'as_given'",
        )
    act = scenario.actuation
    ranges = [  # (key, value, within range, fix)
        ("plant.friction_coefficient", scenario.plant.friction_coefficient,
         lambda x: x >= 0, "give the floor's Coulomb coefficient, e.g. 0.7 (rubber on concrete"
         " 0.6-0.9)"),
        ("actuation.min_normal_force_fraction", act.min_normal_force_fraction,
         lambda x: 0 <= x < 1, "give a fraction of the robot's weight in [0, 1), e.g. 0.03"),
        ("actuation.friction_fraction", act.friction_fraction, lambda x: 0 < x <= 1,
         "give a fraction of the floor's μ in (0, 1], e.g. 0.9"),
        ("actuation.cop_margin_m", act.cop_margin_m, lambda x: x >= 0,
         "give a distance in metres >= 0, e.g. 0.01"),
        ("actuation.foot_servo_hz", act.foot_servo_hz, lambda x: x > 0,
         "give a bandwidth in Hz > 0, e.g. 20"),
        ("simulation.reference_blend_s", sim.reference_blend_s, lambda x: x >= 0,
         "give 0 (the paper's start) or a blend time in seconds, within the first SSP"),
        ("simulation.touchdown_search_speed_mps", sim.touchdown_search_speed_mps,
         lambda x: x > 0, "give a descent speed in m/s, e.g. 0.05"),
        ("simulation.touchdown_debounce_s", sim.touchdown_debounce_s, lambda x: x >= 0,
         "give a time in seconds >= 0, e.g. 0.003"),
        ("simulation.touchdown_force_fraction", sim.touchdown_force_fraction,
         lambda x: 0 < x < 1, "give a fraction of the robot's weight in (0, 1), e.g. 0.05"),
    ]  # fmt: skip
    for key, value, within, fix in ranges:
        if not (math.isfinite(value) and within(value)):
            raise ScenarioError(f"{source}: {key} = {value} is out of range", fix)
    period_s = 1.0 / sim.control_rate_hz
    for index, torque in enumerate(scenario.events.torques):
        if not torque.duration_s >= period_s - 1e-12:
            raise ScenarioError(
                f"{source}: events.torques[{index}].duration_s = {torque.duration_s} s is shorter"
                f" than the control period {period_s:g} s (torques start and stop at samples)",
                "give a duration of at least one control period, or raise control_rate_hz",
            )
    for index, payload in enumerate(scenario.events.payloads):
        if payload.mass_kg <= 0:
            raise ScenarioError(
                f"{source}: events.payloads[{index}].mass_kg = {payload.mass_kg}",
                "give a positive mass in kg",
            )
