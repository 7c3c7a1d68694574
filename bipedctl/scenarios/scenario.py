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

from bipedctl.config import from_mapping, mapping_toml, named_file, read_toml, to_mapping
from bipedctl.errors import BipedctlError, ConfigurationError
from bipedctl.gait import GaitParameters
from bipedctl.plant import (
    DEFAULT_FRICTION_COEFFICIENT,
    DEFAULT_PLANT_DT_S,
    PlantError,
    plant_class,
)


class ScenarioError(BipedctlError):
    """A scenario file is malformed or names something that does not exist."""


@dataclass(frozen=True)
class PlantConfig:
    """The plant: contact model, feet, motors and true parameters vs the nominal robot.

    Attributes:
        contact: The contact model, a registered plant name (``bipedctl.plant``):
            "ideal" (bilateral feet, the paper's assumption, exact), "frictional"
            (unilateral contact points with Coulomb friction) or "mujoco" (MuJoCo's
            soft contacts, extra ``bipedctl[mujoco]``).
        friction_coefficient: Coulomb μ of the floor; the contact model's, and the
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
            assumption that fully actuated control laws need (docs/robots.md). Only on
            a plant that holds the feet (ideal): a real floor gives no moment at a point.
        settings: The contact model's own settings (``[plant.settings]``; each plant's
            are listed in docs/simulation.md), checked by the plant.
    """

    contact: str = "ideal"
    friction_coefficient: float = DEFAULT_FRICTION_COEFFICIENT
    feet: Literal["auto", "point", "sole"] = "auto"
    torque_limits: bool = True
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    baumgarte_kp_per_s2: float = 400.0
    baumgarte_kd_per_s: float = 40.0
    virtual_ankle_torque: bool = False
    settings: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ActuationConfig:
    """What stands between the controller's Tθ and the motors.

    Attributes:
        feasibility: Pass every command through the feasibility layer
            (:mod:`bipedctl.actuation.feasibility_layer`): the torques closest to Tθ that the
            feet and motors can deliver. Off: the paper-literal maps (single
            support's 5×5 map, double support's minimum-norm split with the rear
            ankle free), which ask nothing of the floor.
        min_normal_force_fraction: The layer keeps every foot down loaded with at
            least this fraction of the robot's weight.
        friction_fraction: The layer's friction coefficient as a fraction of the
            floor's μ.
        cop_margin_m: The layer keeps a sole's CoP this far inside heel and toe [m].
        foot_servo_hz: Bandwidth of the ankle servo holding a foot body level in the
            air (:class:`~bipedctl.actuation.torque_maps.FootServo`) [Hz].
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
        mass_kg: Mass [kg] (0: none, so that a sweep can draw "no payload").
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
        initial_offset_rad: Added to the start θ(0) (θ_d(0), or ``initial_theta_rad``),
            θ1..θ5 [rad]: an initial-state perturbation.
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
        handover_blend_s: Sensed plants: after an early lift-off (the rear foot unloaded
            before the DSP reference ended, and the legs swapped), the next SSP
            reference blends from the measured state into the planned one over this
            time [s].
        fall_hip_height_m: Hip below this height above the stance foot is a fall [m];
            default half the robot's leg length.
        fall_torso_pitch_rad: |torso pitch| beyond this is a fall [rad].
        max_time_s: Hard stop [s]; default: the planned duration plus 1 s.
        max_samples: Most control samples a run may log; the log is allocated up
            front (about 1.2 kB per sample for the seed robot), so a run longer than
            this is refused before it starts. Raise it for longer runs if the memory
            is there.
        double_support: "timed" (the gait's DSP after every touchdown) or "none": the
            legs swap at the touchdown itself, as in hybrid zero dynamics (ideal plant:
            the impact of the landing foot alone, the rear foot let go at once).
        initial_theta_rad: Start from these paper coordinates instead of the gait
            reference's (with ``initial_dtheta_rad_s``) [rad].
        initial_dtheta_rad_s: Start with these rates (with ``initial_theta_rad``) [rad/s].
        backend: "compiled": the per-sample work that is not the law (plant step,
            kinematics, reduced model, actuation) in C++ (:mod:`bipedctl.compiled`);
            "python": the reference implementation it is tested against (equal to
            1e-10 at every recorded state). Without the compiled core (not built, or
            built against another Pinocchio) "compiled" runs the Python path with a
            warning.
    """

    steps: int = 1
    control_rate_hz: float = 1000.0
    plant_dt_s: float = DEFAULT_PLANT_DT_S
    initial_velocity: Literal["zero", "reference"] = "zero"
    initial_offset_rad: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    reference_blend_s: float = 0.0
    touchdown_tolerance_m: float = 0.005
    touchdown_arm_height_m: float = 0.01
    touchdown_time_tolerance_s: float = 1e-9
    touchdown_force_fraction: float = 0.05
    touchdown_debounce_s: float = 0.003
    touchdown_search_speed_mps: float = 0.05
    late_touchdown_limit_s: float = 0.2
    handover_blend_s: float = 0.05
    fall_hip_height_m: float | None = None
    fall_torso_pitch_rad: float = 1.2
    max_time_s: float | None = None
    max_samples: int = 1_000_000
    double_support: Literal["timed", "none"] = "timed"
    initial_theta_rad: tuple[float, float, float, float, float] | None = None
    initial_dtheta_rad_s: tuple[float, float, float, float, float] | None = None
    backend: Literal["compiled", "python"] = "compiled"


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
        reproduces_paper: The scenario is the seed paper's experiment (sec. 5): its
            report sets the paper's Table 3 and claims beside the run.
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
    reproduces_paper: bool = False
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    events: EventsConfig = field(default_factory=EventsConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    outputs: OutputsConfig = field(default_factory=OutputsConfig)

    @property
    def control_period_s(self) -> float:
        """1 / control rate [s]."""
        return 1.0 / self.simulation.control_rate_hz

    def on_plant(self, contact: str) -> Scenario:
        """A copy on the ``contact`` plant; a real floor comes with real motors.

        A plant that does not hold the feet (a floor: frictional, mujoco) turns the
        torque limits on (a scenario that wants it without them says so in its TOML);
        the ideal plant keeps the scenario's choice. The plant's own settings
        (``[plant.settings]``) are dropped when the plant changes.

        Raises:
            ScenarioError: ``contact`` is not a registered plant.
        """
        try:
            floor = not plant_class(contact).holds_feet
        except PlantError as exc:
            raise ScenarioError(f"scenario '{self.name}': {exc.problem}", exc.fix) from exc
        settings = self.plant.settings if contact == self.plant.contact else {}
        plant = dataclasses.replace(self.plant, contact=contact, settings=settings)
        if floor:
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
        """A copy with top-level fields replaced (e.g. controller=ControllerConfig(...)).

        Raises:
            ScenarioError: A name that is not a top-level field (the message lists
                them), or a value :func:`check_scenario` refuses.
        """
        fields = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise ScenarioError(
                f"Scenario has no field '{unknown[0]}'", f"change one of: {', '.join(fields)}"
            )
        changed = dataclasses.replace(self, **changes)
        check_scenario(changed, f"scenario '{self.name}' with_changes({', '.join(changes)})")
        return changed


def scenario_toml(scenario: Scenario) -> str:
    """The scenario as TOML that :func:`load_scenario` reads back equal (every key written).

    A robot given as a spec path that exists is written as an absolute path, so the
    file reproduces the run from any folder.
    """
    robot_path = Path(scenario.robot)
    if robot_path.suffix in (".toml", ".urdf") and robot_path.is_file():
        scenario = dataclasses.replace(scenario, robot=str(robot_path.resolve()))
    header = (
        f"Scenario '{scenario.name}' as run, every key resolved: `bipedctl run <this file>`"
        " repeats the run bit for bit."
    )
    table = to_mapping(scenario)
    if scenario.gait_rule == "leg_length":
        del table["gait"]  # derived from the robot; load_scenario refuses a [gait] table here
    return mapping_toml(table, header)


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
    path = named_file(name_or_path, shipped_scenarios(), "scenario", ScenarioError)
    data = read_toml(path, ScenarioError)
    scenario = from_mapping(Scenario, data, "", ScenarioError, str(path))
    if scenario.gait_rule == "leg_length" and "gait" in data:  # even [gait] at its defaults
        raise ScenarioError(
            f"{path}: gait_rule = 'leg_length' derives every gait parameter, but the file has"
            " a [gait] table",
            "remove the [gait] table, or use gait_rule = 'as_given'",
        )
    check_scenario(scenario, str(path))
    return scenario


def check_scenario(scenario: Scenario, source: str = "scenario") -> None:
    """Check the values the schema cannot (ranges, ratios); for edited scenarios too.

    Every number is checked against the range in :data:`_RANGES` (and must be
    finite), the plant step must divide the control period, and every event must
    start at t >= 0 and last at least one control period.

    A scenario built in code (``with_changes``, ``dataclasses.replace``) is first
    type-checked like a file: every field is read back through :func:`from_mapping`.

    Raises:
        ScenarioError: Naming the key, its value, the allowed range and the fix.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"{source}: {scenario!r} is not a Scenario",
            "pass bc.load_scenario(name_or_path), or a Scenario built from one",
        )
    from_mapping(Scenario, to_mapping(scenario), "", ScenarioError, source)
    for key, value, within, fix in _numbers(scenario):
        bad_number = isinstance(value, float) and not math.isfinite(value)
        if bad_number or not within(value):
            raise ScenarioError(f"{source}: {key} = {value!r} is out of range", fix)
    try:
        plant_class(scenario.plant.contact).settings_from(scenario.plant)
    except (PlantError, ConfigurationError) as exc:
        raise ScenarioError(f"{source}: {exc.problem}", exc.fix) from exc
    sim = scenario.simulation
    ratio = 1.0 / (sim.control_rate_hz * sim.plant_dt_s)
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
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
    if not scenario.controller.name.strip() or scenario.controller.name.strip(":") == "":
        raise ScenarioError(
            f"{source}: controller.name = {scenario.controller.name!r} names no controller",
            "give a registered name (bipedctl controllers) or 'package.module:Class'",
        )
    period_s = 1.0 / sim.control_rate_hz
    for index, torque in enumerate(scenario.events.torques):
        if not torque.duration_s >= period_s - 1e-12:
            raise ScenarioError(
                f"{source}: events.torques[{index}].duration_s = {torque.duration_s} s is shorter"
                f" than the control period {period_s:g} s (torques start and stop at samples)",
                "give a duration of at least one control period, or raise control_rate_hz",
            )
    if (sim.initial_theta_rad is None) != (sim.initial_dtheta_rad_s is None):
        raise ScenarioError(
            f"{source}: simulation.initial_theta_rad and initial_dtheta_rad_s go together,"
            " but only one is given",
            "give both (five angles [rad] and five rates [rad/s]) or neither",
        )
    if scenario.outputs.animation_rate_hz > sim.control_rate_hz:
        raise ScenarioError(
            f"{source}: outputs.animation_rate_hz = {scenario.outputs.animation_rate_hz} Hz is"
            f" above the control rate {sim.control_rate_hz} Hz (frames would repeat samples)",
            "give at most the control rate; 30 Hz plays smoothly",
        )


#: Largest seed numpy's generators take (a 64-bit unsigned integer).
_MAX_SEED = 2**64 - 1


def _numbers(scenario: Scenario) -> list[tuple[str, Any, Any, str]]:
    """(key, value, within range, fix) for every number of a scenario."""
    plant, act, sim = scenario.plant, scenario.actuation, scenario.simulation
    noise, out = scenario.events.sensor_noise, scenario.outputs
    positive, non_negative = (lambda x: x > 0), (lambda x: x >= 0)
    rows: list[tuple[str, Any, Any, str]] = [
        ("seed", scenario.seed, lambda x: 0 <= x <= _MAX_SEED,
         "give a whole number in [0, 2**64 - 1], e.g. 0"),
        ("plant.friction_coefficient", plant.friction_coefficient, non_negative,
         "give the floor's Coulomb coefficient, e.g. 0.7 (rubber on concrete 0.6-0.9)"),
        ("plant.mass_scale", plant.mass_scale, positive, "give a factor > 0, e.g. 1.2 for +20 %"),
        ("plant.inertia_scale", plant.inertia_scale, positive,
         "give a factor > 0, e.g. 1.2 for +20 %"),
        ("plant.baumgarte_kp_per_s2", plant.baumgarte_kp_per_s2, non_negative,
         "give a gain >= 0 in 1/s², e.g. 400"),
        ("plant.baumgarte_kd_per_s", plant.baumgarte_kd_per_s, non_negative,
         "give a gain >= 0 in 1/s, e.g. 40"),
        ("actuation.min_normal_force_fraction", act.min_normal_force_fraction,
         lambda x: 0 <= x < 1, "give a fraction of the robot's weight in [0, 1), e.g. 0.03"),
        ("actuation.friction_fraction", act.friction_fraction, lambda x: 0 < x <= 1,
         "give a fraction of the floor's μ in (0, 1], e.g. 0.9"),
        ("actuation.cop_margin_m", act.cop_margin_m, non_negative,
         "give a distance in metres >= 0, e.g. 0.01"),
        ("actuation.foot_servo_hz", act.foot_servo_hz, positive,
         "give a bandwidth in Hz > 0, e.g. 20"),
        ("events.sensor_noise.theta_rad", noise.theta_rad, non_negative,
         "give a standard deviation >= 0 in rad, e.g. 0.001 (0: no noise)"),
        ("events.sensor_noise.dtheta_rad_s", noise.dtheta_rad_s, non_negative,
         "give a standard deviation >= 0 in rad/s, e.g. 0.01 (0: no noise)"),
        ("simulation.steps", sim.steps, lambda x: x >= 1, "walk at least 1 step"),
        ("simulation.control_rate_hz", sim.control_rate_hz, positive,
         "give a rate in Hz > 0, e.g. 1000"),
        ("simulation.plant_dt_s", sim.plant_dt_s, positive,
         "give a step in seconds > 0 that divides the control period, e.g. 0.0005"),
        ("simulation.max_samples", sim.max_samples, lambda x: x >= 1,
         "give the largest number of control samples to log, e.g. 1000000"),
        ("simulation.reference_blend_s", sim.reference_blend_s, non_negative,
         "give 0 (the paper's start) or a blend time in seconds, within the first SSP"),
        ("simulation.touchdown_tolerance_m", sim.touchdown_tolerance_m, non_negative,
         "give a height in metres >= 0, e.g. 0.005"),
        ("simulation.touchdown_arm_height_m", sim.touchdown_arm_height_m, non_negative,
         "give a height in metres >= 0, e.g. 0.01"),
        ("simulation.touchdown_time_tolerance_s", sim.touchdown_time_tolerance_s, positive,
         "give a time in seconds > 0, e.g. 1e-9"),
        ("simulation.touchdown_force_fraction", sim.touchdown_force_fraction,
         lambda x: 0 < x < 1, "give a fraction of the robot's weight in (0, 1), e.g. 0.05"),
        ("simulation.touchdown_debounce_s", sim.touchdown_debounce_s, non_negative,
         "give a time in seconds >= 0, e.g. 0.003"),
        ("simulation.touchdown_search_speed_mps", sim.touchdown_search_speed_mps, positive,
         "give a descent speed in m/s, e.g. 0.05"),
        ("simulation.late_touchdown_limit_s", sim.late_touchdown_limit_s, non_negative,
         "give a time in seconds >= 0, e.g. 0.2"),
        ("simulation.handover_blend_s", sim.handover_blend_s, positive,
         "give a blend time in seconds > 0, e.g. 0.05"),
        ("simulation.fall_torso_pitch_rad", sim.fall_torso_pitch_rad,
         lambda x: 0 < x <= math.pi, "give an angle in (0, π] rad, e.g. 1.2"),
        ("outputs.animation_rate_hz", out.animation_rate_hz, positive,
         "give a frame rate in Hz > 0, e.g. 30"),
    ]  # fmt: skip
    optional = [
        ("simulation.fall_hip_height_m", sim.fall_hip_height_m, non_negative,
         "give a height in metres >= 0, or leave it out (half the leg length)"),
        ("simulation.max_time_s", sim.max_time_s, positive,
         "give a time in seconds > 0, or leave it out (the planned duration + 1 s)"),
    ]  # fmt: skip
    rows += [row for row in optional if row[1] is not None]
    offsets = enumerate(sim.initial_offset_rad)
    rows += [(f"simulation.initial_offset_rad[{i}]", x, lambda x: abs(x) <= math.pi,
              "give an angle offset in [-π, π] rad") for i, x in offsets]  # fmt: skip
    for index, payload in enumerate(scenario.events.payloads):
        key = f"events.payloads[{index}]"
        rows += [
            (f"{key}.t_s", payload.t_s, non_negative, "give a time in seconds >= 0"),
            (
                f"{key}.mass_kg",
                payload.mass_kg,
                non_negative,
                "give a mass in kg >= 0 (0: no payload)",
            ),
        ]
        rows += [(f"{key}.offset_m[{i}]", x, lambda x: True, "give a finite offset in metres")
                 for i, x in enumerate(payload.offset_m)]  # fmt: skip
    for index, torque in enumerate(scenario.events.torques):
        key = f"events.torques[{index}]"
        rows += [
            (f"{key}.t_s", torque.t_s, non_negative, "give a start time in seconds >= 0"),
            (f"{key}.duration_s", torque.duration_s, positive,
             "give a finite duration in seconds (a torque held to the end: the run's length)"),
            (f"{key}.torque_Nm", torque.torque_Nm, lambda x: True, "give a finite torque in N·m"),
        ]  # fmt: skip
    return rows
