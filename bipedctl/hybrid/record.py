"""The record of a run: what ran (robot, plant, gait, controller, scenario, software), how it ended.

Both are frozen dataclasses a :class:`~bipedctl.hybrid.trajectory.Trajectory`
carries (``traj.record``, ``traj.result``) and ``trajectory.npz`` stores as JSON
(:func:`record_from_json`). Everything downstream (metrics, report, figures,
sweeps, the command line) reads their attributes.

A trajectory file written before records existed (format 1) kept the same facts
in one flat ``meta`` dict; :func:`record_from_legacy_meta` reads it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from typing import Any, Literal

from bipedctl.config import from_mapping
from bipedctl.errors import BipedctlError
from bipedctl.gait import GaitParameters
from bipedctl.plant.interface import SolverRecord
from bipedctl.robot.spec import SoleSpec

#: How a run ended (:class:`~bipedctl.hybrid.phase_table.Outcome`'s values).
OutcomeName = Literal["walked", "fell", "truncated", "controller failed", "interrupted"]


class RecordError(BipedctlError):
    """A stored record that does not fit this version's record (a file from another version)."""


@dataclass(frozen=True)
class RobotRecord:
    """The robot of a run.

    Attributes:
        name: The nominal robot's name (what the controller knew).
        source: The scenario's ``robot`` (shipped name or spec path).
        plant_robot: The plant robot's name (perturbed, with payloads) at the run's end.
        soles: Whether the feet are bodies with soles (else points).
        total_mass_kg: The nominal robot's mass [kg].
        contact_points: The plant's contact points, in the order of per-point arrays.
        actuator_names: The actuators, in the order of per-actuator arrays.
        torque_limits_Nm: The motors' limits per actuator [N·m] (None: unlimited).
        joint_limits_rad: Hip, knee and ankle position limits: name → (q index,
            lower [rad], upper [rad]).
        paper_theta_limits_rad: The spec's bounds on θ (lower, upper), if it has them [rad].
        sole: The sole (heel and toe in the foot frame).
    """

    name: str
    source: str
    plant_robot: str
    soles: bool
    total_mass_kg: float
    contact_points: tuple[str, ...]
    actuator_names: tuple[str, ...]
    torque_limits_Nm: tuple[float | None, ...]
    joint_limits_rad: dict[str, tuple[float, float, float]]
    paper_theta_limits_rad: tuple[tuple[float, ...], tuple[float, ...]] | None
    sole: SoleSpec

    @property
    def limits_Nm(self) -> tuple[float, ...]:
        """:attr:`torque_limits_Nm` with inf for an unlimited actuator [N·m]."""
        return tuple(math.inf if x is None else x for x in self.torque_limits_Nm)


@dataclass(frozen=True)
class PlantRecord:
    """The plant of a run.

    Attributes:
        contact_model: The registered plant name (``plant.contact``).
        holds_feet: Whether the phase machine held the feet (bilateral contacts) or the
            contact model decided them (sensed).
        friction_coefficient: The floor's Coulomb μ.
        settings: The plant's own settings (``[plant.settings]``).
        torque_limits_applied: Whether the motors saturated at their limits.
        touchdown_force_N: The foot force sensors' touchdown threshold [N].
        sensing_time_s: How long a sensed contact change must last to count
            (``simulation.touchdown_debounce_s``) [s].
        control_rate_hz: Control rate [Hz].
        plant_dt_s: Plant step [s].
        backend: What stepped the plant: "compiled" (its twin in the C++ core),
            "python" (the reference path: asked for, the core could not be used, or a
            contact model without a twin) or "mujoco" (MuJoCo's engine, on either path).
    """

    contact_model: str
    holds_feet: bool
    friction_coefficient: float
    settings: dict[str, Any]
    torque_limits_applied: bool
    touchdown_force_N: float
    sensing_time_s: float
    control_rate_hz: float
    plant_dt_s: float
    backend: str = "python"


@dataclass(frozen=True)
class GaitRecord:
    """The gait of a run.

    Attributes:
        rule: "as_given" (the scenario's parameters) or "leg_length" (from the legs).
        parameters: The gait's parameters, every derived one resolved.
        initial_velocity: "zero" or "reference" (θ̇(0) = θ̇_d(0)).
        reference_blend_s: How long the first reference blends from the start [s].
        double_support: "timed" or "none" (the legs swap at touchdown).
    """

    rule: str
    parameters: GaitParameters
    initial_velocity: str
    reference_blend_s: float
    double_support: str


@dataclass(frozen=True)
class ControllerRecord:
    """The controller of a run.

    Attributes:
        name: Its registry name (or class name).
        parameters: Its parameters (``Controller.parameters()``).
        actuation: "feasibility layer" or "paper maps": what stood before the motors.
    """

    name: str
    parameters: dict[str, Any]
    actuation: str


@dataclass(frozen=True)
class RunRecord:
    """What ran.

    Attributes:
        scenario: The scenario's name.
        seed: Its seed.
        steps_requested: Steps it asked for.
        robot: The robot.
        plant: The plant.
        gait: The gait.
        controller: The controller.
        scenario_toml: The scenario as run, every key resolved (``bipedctl run`` of it
            repeats the run).
        reproduces_paper: The scenario is the seed paper's experiment
            (``reproduces_paper``): its report compares it with the paper.
        versions: The software the run ran on (Python, bipedctl and its commit, its
            libraries), stamped when the run is written to a folder
            (:func:`bipedctl.outputs.artifacts.write_run`): looking it up costs a git
            call, which a simulation does not pay.
    """

    scenario: str
    seed: int
    steps_requested: int
    robot: RobotRecord
    plant: PlantRecord
    gait: GaitRecord
    controller: ControllerRecord
    scenario_toml: str
    reproduces_paper: bool = False
    versions: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class RunResult:
    """How a run ended.

    Attributes:
        outcome: "walked", "fell", "truncated", "controller failed" or "interrupted".
        fall_reason: Why it fell (None otherwise).
        steps_completed: Steps walked.
        sim_time_s: Simulated time [s].
        wall_time_s: Wall time of the simulation [s].
        complete: Whether the run ran to its end (walked, fell or truncated).
        actuation_bindings: The feasibility layer's constraints that bound, in the
            order of ``Trajectory.actuation_binding``'s codes.
        contact_solver: The contact solver's record (steps, unconverged steps, worst
            residual, tolerance), for a plant that has one.
    """

    outcome: OutcomeName
    fall_reason: str | None
    steps_completed: int
    sim_time_s: float
    wall_time_s: float
    complete: bool
    actuation_bindings: tuple[str, ...]
    contact_solver: SolverRecord | None = None

    @property
    def fell(self) -> bool:
        """Whether the run fell."""
        return self.outcome == "fell"


def json_values(value: Any) -> Any:
    """``value`` with every tuple a list: a free-form table as it reads back from JSON."""
    if isinstance(value, dict):
        return {key: json_values(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_values(item) for item in value]
    return value


def record_to_json(record: RunRecord | RunResult) -> dict[str, Any]:
    """A record as plain JSON values (tuples as lists, inf as None)."""
    return _plain(dataclasses.asdict(record))


def record_from_json(cls: type[Any], data: dict[str, Any]) -> Any:
    """The record ``cls`` of :func:`record_to_json`'s dict.

    Raises:
        RecordError: A field is missing, unknown or of the wrong type.
    """
    return from_mapping(cls, data, "", RecordError, "trajectory record")


def record_from_legacy_meta(meta: dict[str, Any]) -> tuple[RunRecord, RunResult]:
    """The record of a format-1 trajectory's flat ``meta`` dict (bipedctl before records).

    Raises:
        RecordError: A key the flat dict always had is missing.
    """
    try:
        parameters = from_mapping(GaitParameters, meta["gait"], "gait", RecordError)
        limits = meta.get("paper_theta_limits_rad")
        record = RunRecord(
            scenario=meta["scenario"],
            seed=int(meta["seed"]),
            steps_requested=int(meta["steps_requested"]),
            robot=RobotRecord(
                name=meta["robot"],
                source=meta["robot_source"],
                plant_robot=meta["plant_robot"],
                soles=bool(meta["soles"]),
                total_mass_kg=float(meta["total_mass_kg"]),
                contact_points=tuple(meta["contact_points"]),
                actuator_names=tuple(meta["actuator_names"]),
                torque_limits_Nm=tuple(meta["torque_limits_Nm"]),
                joint_limits_rad={k: tuple(v) for k, v in meta["joint_limits_rad"].items()},
                paper_theta_limits_rad=None
                if limits is None
                else (tuple(limits[0]), tuple(limits[1])),
                sole=from_mapping(SoleSpec, meta["sole"], "sole", RecordError),
            ),  # fmt: skip
            plant=PlantRecord(
                contact_model=meta["contact_model"],
                holds_feet=meta["contact_model"] == "ideal",
                friction_coefficient=float(meta["friction_coefficient"]),
                settings={},
                torque_limits_applied=bool(meta["torque_limits_applied"]),
                touchdown_force_N=float(meta["touchdown_force_N"]),
                sensing_time_s=_legacy_simulation_key(meta, "touchdown_debounce_s", 0.003),
                control_rate_hz=float(meta["control_rate_hz"]),
                plant_dt_s=float(meta["plant_dt_s"]),
            ),
            gait=GaitRecord(
                rule=meta["gait_rule"],
                parameters=parameters,
                initial_velocity=meta["initial_velocity"],
                reference_blend_s=float(meta["reference_blend_s"]),
                double_support="timed",
            ),
            controller=ControllerRecord(
                name=meta["controller"],
                parameters=dict(meta["controller_parameters"]),
                actuation=meta["actuation"],
            ),
            scenario_toml=meta["scenario_toml"],
            reproduces_paper=meta["scenario"] in ("paper", "paper-physical")
            or meta["scenario"].startswith("paper on a physical floor"),
        )
        result = RunResult(
            outcome=meta["outcome"],
            fall_reason=meta["fall_reason"],
            steps_completed=int(meta["steps_completed"]),
            sim_time_s=float(meta["sim_time_s"]),
            wall_time_s=float(meta["wall_time_s"]),
            complete=bool(meta["complete"]),
            actuation_bindings=tuple(meta["actuation_bindings"]),
            contact_solver=None
            if meta["contact_solver"] is None
            else from_mapping(SolverRecord, meta["contact_solver"], "contact_solver", RecordError),
        )
    except KeyError as exc:
        raise RecordError(
            f"a format-1 trajectory's meta lacks '{exc.args[0]}'",
            "the file is not a bipedctl trajectory or is damaged: re-run the scenario",
        ) from exc
    return record, result


def _legacy_simulation_key(meta: dict[str, Any], key: str, default: float) -> float:
    """A ``[simulation]`` key of a format-1 run, read from its resolved scenario."""
    table = tomllib.loads(meta["scenario_toml"]).get("simulation", {})
    return float(table.get(key, default))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
