"""The summary of a run as frozen dataclasses: what ``metrics.json`` holds, field by field.

:func:`bipedctl.outputs.metrics.summarize` builds a :class:`Summary`; everything
downstream reads its attributes. ``metrics.json`` is :meth:`Record.to_json` of it,
written as strict JSON, with :data:`FORMAT_VERSION`; ``bipedctl/outputs/metrics.schema.json``
is generated from these classes (:mod:`bipedctl.outputs.schema`). A value that is
undefined for a run (no contact, an unlimited actuator) is None, written as null.

A record also reads like the dict ``metrics.json`` holds (``summary["outcome"]``,
``summary["actuation"]["changed_fraction"]``), the form ``bc.summarize`` returned
before records existed.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, NamedTuple

from bipedctl.config import from_mapping
from bipedctl.errors import BipedctlError
from bipedctl.hybrid.record import OutcomeName
from bipedctl.plant.interface import SolverRecord

#: The ``metrics.json`` format this version writes (1: before ``format_version``).
FORMAT_VERSION = 2


class Bounds(NamedTuple):
    """The range of a number field (``Annotated[int, Bounds(0)]``), stated in the schema."""

    minimum: float
    maximum: float | None = None


#: A count or a duration, never negative.
Count = Annotated[int, Bounds(0)]
Duration = Annotated[float, Bounds(0)]
#: A share of samples.
Fraction = Annotated[float, Bounds(0, 1)]


class Record(Mapping[str, Any]):
    """A frozen dataclass that also reads as its JSON mapping (``record["field"]``)."""

    def to_json(self) -> dict[str, Any]:
        """The record as plain JSON values: dicts, lists, numbers, strings, None."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    def __getitem__(self, key: str) -> Any:
        """The JSON value of field ``key``."""
        if key not in self._names():
            raise KeyError(key)
        return _plain(getattr(self, key))

    def __iter__(self) -> Iterator[str]:
        """The field names, in order."""
        return iter(self._names())

    def __len__(self) -> int:
        """The number of fields."""
        return len(self._names())

    def _names(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self))  # type: ignore[arg-type]


@dataclass(frozen=True)
class BindingUse(Record):
    """How often one constraint of the feasibility layer bound.

    Attributes:
        fraction: Fraction of the samples it bound most.
        first_t_s: When it first did [s].
    """

    fraction: float
    first_t_s: float


@dataclass(frozen=True)
class ActuationSummary(Record):
    """What the feasibility layer did.

    Attributes:
        layer: "feasibility layer" or "paper maps".
        changed_fraction: Fraction of samples whose command was not deliverable and
            was replaced (by the closest deliverable one, or the least-violation one).
        infeasible_fraction: Fraction of samples where no command was deliverable.
        binding: Per constraint that bound: how often and first when, most often first.
    """

    layer: str
    changed_fraction: float
    infeasible_fraction: float
    binding: dict[str, BindingUse]


@dataclass(frozen=True)
class TouchdownSummary(Record):
    """One touchdown.

    Attributes:
        t_s: When [s].
        timing: "early", "on_time", "late" (vs the planned SSP) or "fallback".
        foot_height_m: The landing foot's height above the stance foot [m].
        impulses_Ns: Held contacts: the impact impulse on each foot, {side: [x, z]} [N·s].
    """

    t_s: float
    timing: str
    foot_height_m: float | None
    impulses_Ns: dict[str, tuple[float, ...]] | None


@dataclass(frozen=True)
class Check(Record):
    """One check of the verdict, with the number behind it.

    Attributes:
        name: "tension", "friction", "CoP", "torque" (physics); "unplanned lift-off",
            "slip", "saturation", "CoP margin" (plan).
        group: "physics" or "plan".
        passed: Whether it holds.
        by_construction: It holds because of the plant's model (not a finding).
        value: The number checked (None where nothing was measured).
        limit: What it is checked against.
        unit: The unit of value and limit.
        first_t_s: When it first failed [s] (None if it holds).
        detail: One line: what was found, where and when.
    """

    name: str
    group: Literal["physics", "plan"]
    passed: bool
    by_construction: bool
    value: float | None
    limit: float | None
    unit: str
    first_t_s: float | None
    detail: str


@dataclass(frozen=True)
class Margins(Record):
    """How close the run came to the limits of the floor and the motors.

    Attributes:
        friction_use: max |F_t|/(μ F_n) over loaded feet, impacts included (1: a foot
            slid; > 1 only on a plant that lets the ground exceed μ).
        cop_margin_m: Least distance of a relied-on foot's CoP inside its sole [m]
            (None for point contacts).
        torque_margin_Nm: Least limit − |u| over the motors and samples [N·m] (None
            without finite limits).
        min_normal_force_N: Least load of a foot the phase relies on, outside sensed
            transitions [N].
    """

    friction_use: float | None
    cop_margin_m: float | None
    torque_margin_Nm: float | None
    min_normal_force_N: float | None


@dataclass(frozen=True)
class Summary(Record):
    """The metrics of one run (``metrics.json``).

    Units: errors rad, ISE of errors rad²·s, of torques N²·m²·s, torques N·m,
    forces N, chattering N·m/s, work J, speeds m/s, times s. Per-actuator tuples
    follow :attr:`actuator_names`; per-coordinate tuples are θ1..θ5.

    Attributes:
        format_version: The metrics.json format (:data:`FORMAT_VERSION`).
        scenario: The scenario's name.
        controller: The controller's name.
        robot: The nominal robot's name.
        contact_model: The plant (``plant.contact``).
        friction_coefficient: The floor's Coulomb μ.
        outcome: "walked", "fell", "truncated", "controller failed" or "interrupted".
        complete: Whether the run ran to its end (walked, fell or truncated).
        stop_reason: Why an incomplete run stopped (None for a complete one).
        fell: Whether it fell.
        fall_reason: Why it fell.
        steps_completed: Steps walked.
        sim_time: Simulated time [s].
        wall_time: Wall time of the simulation [s].
        real_time_factor: Simulated time over wall time.
        mean_speed: Hip advance over the run's duration [m/s].
        ise_error: ∫ e² dt per θ_i [rad²·s].
        ise_torque: ∫ Tθ² dt per θ_i [N²·m²·s].
        ise_joint_torque: ∫ u² dt per actuator [N²·m²·s].
        max_abs_error: max |e| per θ_i [rad].
        max_abs_error_ssp: max |e| in single support [rad].
        max_abs_error_dsp: max |e| in double support [rad].
        max_hip_height_error_m: max |hip z − its reference| [m].
        peak_joint_torque: max |u| per actuator [N·m].
        peak_joint_torque_command: max |u asked| per actuator [N·m].
        saturation_fraction: Fraction of samples at the torque limit, per actuator.
        torque_limits_applied: Whether the motors saturated at their limits.
        rms_joint_torque: RMS of u per actuator [N·m].
        peak_torque: max |Tθ| per θ_i [N·m].
        torque_limits: Per actuator [N·m]; null for an unbounded (virtual) ankle.
        chattering: Total variation of u per second, per actuator [N·m/s].
        mechanical_work_J: ∫ Σ |u φ̇| dt [J].
        min_normal_force: Least load of a foot the plan relies on, outside sensed
            transitions [N] (negative: the ground pulled).
        max_friction_ratio: Largest |F_x|/F_z of a loaded foot, impacts included.
        tensile_contact_fraction: Fraction of relied-on foot samples with F_z ≤ 0.
        handover_samples: Samples of a sensed transition under way (a landing not yet
            sensed, the sensing time before a lift-off handover).
        max_slip_distance_m: Longest slide of one slip per foot, touchdowns included [m].
        actuation: What the feasibility layer did.
        contact_solver: The contact solver's record, for a plant that has one.
        joint_limit_violation_rad: Largest excursion beyond its limits per joint [rad].
        paper_limit_violation_rad: Largest excursion beyond the spec's θ bounds [rad].
        zmp_min_margin_m: Least signed ZMP distance inside the support [m].
        zmp_outside_fraction: Fraction of samples with the ZMP outside the support.
        touchdowns: Every touchdown.
        actuator_names: The actuators.
        versions: The software that wrote the file.
        physically_valid: Physics respected and plan held.
        validity_reasons: Why not, one line per failed check (empty when valid).
        physics_respected: Whether the floor and motors could have given these forces
            and torques (by construction on a plant with unilateral Coulomb contacts);
            None in a format-1 file (before the three-part verdict).
        plan_held: Whether the run went as its gait and controller assumed, within the
            stated tolerances (None in a format-1 file).
        margins: How close it came to the floor's and the motors' limits (None in a
            format-1 file).
        checks: Every check of the verdict, with its number (None in a format-1 file).
        verdict: The verdict's line: the outcome first, then physics and plan (None in
            a format-1 file).
    """

    format_version: int
    scenario: str
    controller: str
    robot: str
    contact_model: str
    friction_coefficient: float
    outcome: OutcomeName
    complete: bool
    stop_reason: str | None
    fell: bool
    fall_reason: str | None
    steps_completed: Count
    sim_time: Duration
    wall_time: Duration
    real_time_factor: float | None
    mean_speed: float
    ise_error: tuple[float, ...]
    ise_torque: tuple[float, ...]
    ise_joint_torque: tuple[float, ...]
    max_abs_error: tuple[float, ...]
    max_abs_error_ssp: tuple[float, ...]
    max_abs_error_dsp: tuple[float, ...]
    max_hip_height_error_m: float
    peak_joint_torque: tuple[float, ...]
    peak_joint_torque_command: tuple[float, ...]
    saturation_fraction: tuple[float, ...]
    torque_limits_applied: bool
    rms_joint_torque: tuple[float, ...]
    peak_torque: tuple[float, ...]
    torque_limits: tuple[float | None, ...] | None
    chattering: tuple[float, ...]
    mechanical_work_J: float
    min_normal_force: float | None
    max_friction_ratio: float | None
    tensile_contact_fraction: Fraction
    handover_samples: Count
    max_slip_distance_m: tuple[float, ...]
    actuation: ActuationSummary
    contact_solver: SolverRecord | None
    joint_limit_violation_rad: dict[str, float]
    paper_limit_violation_rad: tuple[float, ...] | None
    zmp_min_margin_m: float | None
    zmp_outside_fraction: float | None
    touchdowns: tuple[TouchdownSummary, ...]
    actuator_names: tuple[str, ...]
    versions: dict[str, str] | None
    physically_valid: bool
    validity_reasons: tuple[str, ...]
    physics_respected: bool | None = None
    plan_held: bool | None = None
    margins: Margins | None = None
    checks: tuple[Check, ...] | None = None
    verdict: str | None = None


class SummaryFileError(BipedctlError):
    """A metrics.json that is missing, not JSON, of a newer format, or not a summary."""


def load_summary(path: str | Path) -> Summary:
    """Read a ``metrics.json`` written by ``bipedctl run`` (any format up to this version's).

    Format 1 (bipedctl before ``format_version``) holds the same fields.

    Raises:
        SummaryFileError: The file is missing or damaged, of a newer format, or its
            fields do not fit.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SummaryFileError(
            f"cannot read the summary '{path}': {exc}",
            "give the metrics.json of a bipedctl run folder",
        ) from exc
    if not isinstance(data, dict):
        raise SummaryFileError(f"'{path}' is not a bipedctl summary (not a JSON object)",
                               "give the metrics.json of a bipedctl run folder")  # fmt: skip
    version = data.get("format_version", 1)
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise SummaryFileError(
            f"'{path}' is a summary of format {version!r}; this bipedctl reads formats 1 to"
            f" {FORMAT_VERSION}",
            "upgrade bipedctl (pip install -U bipedctl), or re-run the scenario here",
        )
    return from_mapping(Summary, {**data, "format_version": version}, "", SummaryFileError,
                        str(path))  # fmt: skip


def _plain(value: Any) -> Any:
    """JSON values of a field: records as dicts, tuples as lists, non-finite floats as None."""
    if isinstance(value, Record):
        return value.to_json()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
